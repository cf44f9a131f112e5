"""The benchmark's NumPy baseline for Stage IV: the same result as ``fuse``, with the kernels
back in place afterwards (also when the call fails)."""

from __future__ import annotations

import pytest
from anytimefusion.bench.stages import fuse_numpy
from anytimefusion.bench.workloads import fusion_scene
from anytimefusion.method.fusion import FusionParams, _native, fuse


def test_fuse_numpy_is_fuse_and_restores_the_kernels() -> None:
    s = fusion_scene(50, 20, 1)
    args = (s.frame, s.sensors, s.azimuth_models, s.ipm_params, FusionParams())
    before = _native.kernels
    got = fuse_numpy(*args)
    assert _native.kernels is before
    want = fuse(*args)
    assert repr((got.objects, got.pairs)) == repr((want.objects, want.pairs))
    with pytest.raises(TypeError):
        fuse_numpy(s.frame)  # missing arguments
    assert _native.kernels is before
