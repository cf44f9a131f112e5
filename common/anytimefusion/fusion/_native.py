"""Stage IV's compiled kernels (``_kernels.c``), or ``None`` where they were not built.

``setup.py`` builds them with the package when a C compiler is there; without one the package
installs all the same and :mod:`anytimefusion.fusion.polar` / :mod:`~anytimefusion.fusion.rays`
run their NumPy code instead. Both give the same results bit for bit
(``tests/unit/fusion/test_kernels.py``). ``AF_KERNELS=numpy`` in the environment turns the
kernels off (to compare the two, or to rule the kernels out).

The callers look up :data:`kernels` at every call, so a test can set it to ``None``.
"""

from __future__ import annotations

import os
from types import ModuleType


def _load() -> ModuleType | None:
    if os.environ.get("AF_KERNELS", "").strip().lower() == "numpy":
        return None
    try:
        from anytimefusion.fusion import _kernels  # type: ignore[attr-defined]
    except ImportError:
        return None
    return _kernels


kernels: ModuleType | None = _load()


def describe() -> str:
    """Which Stage IV inner loops run: for benchmark reports and ``health``."""
    if kernels is not None:
        return "compiled kernels"
    if os.environ.get("AF_KERNELS", "").strip().lower() == "numpy":
        return "NumPy (AF_KERNELS=numpy)"
    return "NumPy (compiled kernels not built)"
