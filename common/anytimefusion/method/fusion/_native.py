"""Stage IV's compiled kernels (``_kernels.c``), or ``None`` where they were not built.

``setup.py`` builds them with the package when a C compiler is there; without one the package
installs all the same and :mod:`anytimefusion.method.fusion.polar` /
:mod:`~anytimefusion.method.fusion.rays`
run their NumPy code instead. Both give the same results bit for bit
(``tests/unit/fusion/test_kernels.py``). The same module holds the tracker's scan step
(:func:`anytimefusion.method.tracking.tracker.step` uses it where it can), which agrees with its
NumPy
code to rounding (``tests/unit/tracking/test_tracker_kernel.py``). ``AF_KERNELS=numpy`` in the
environment turns the kernels off (to compare the two, or to rule the kernels out).

The callers look up :data:`kernels` at every call, so a test can set it to ``None``.
"""

from __future__ import annotations

import os
from types import ModuleType

#: the ``KERNELS_VERSION`` of ``_kernels.c`` this code calls
VERSION = 9


def _load() -> tuple[ModuleType | None, str]:
    if os.environ.get("AF_KERNELS", "").strip().lower() == "numpy":
        return None, "NumPy (AF_KERNELS=numpy)"
    try:
        from anytimefusion.method.fusion import _kernels  # type: ignore[attr-defined]
    except ImportError:
        return None, "NumPy (compiled kernels not built)"
    built = getattr(_kernels, "VERSION", 0)
    if built != VERSION:  # an old build beside newer code: rebuild (make install)
        return None, f"NumPy (compiled kernels are version {built}, not {VERSION}: rebuild)"
    return _kernels, "compiled kernels"


kernels, _described = _load()


def describe() -> str:
    """Which Stage IV inner loops run: for benchmark reports and ``health``."""
    return "compiled kernels" if kernels is not None else _described
