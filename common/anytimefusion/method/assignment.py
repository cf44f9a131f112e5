"""``linear_sum_assignment`` (SciPy's, the same C function) without importing ``scipy.optimize``.

Why: ``import scipy.optimize`` runs the package ``__init__``, which pulls in ``scipy.linalg``,
``scipy.sparse``, ``scipy.spatial``, ``scipy.special`` and more: about 50 MB of resident memory
beyond NumPy in every process that imports it (measured on the development machine, SciPy 1.17),
while Stage I, Stage IV, the tracker and the track metrics only need the Hungarian solver.
Every service paid that, against the 150 MB per service of the performance issue. The solver
is the C extension ``scipy/optimize/_lsap``; loading that file directly costs well under 1 MB
(it imports only SciPy's small top-level package).

The extension is registered in ``sys.modules`` under its real name, ``scipy.optimize._lsap``,
so a later ``import scipy.optimize`` (``least_squares`` in the lens refit, tests, baselines)
reuses the same module instead of loading it a second time. If anything about the direct load
fails (SciPy not laid out as expected, no such file, another SciPy version's layout), this
falls back to ``from scipy.optimize import linear_sum_assignment``: same function, only the
memory is not saved.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["linear_sum_assignment", "loaded_directly"]

_NAME = "scipy.optimize._lsap"

IndexPair = tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]


def _load_direct() -> Callable[..., Any]:
    """The ``linear_sum_assignment`` of the ``_lsap`` extension, loaded without the package."""
    present = sys.modules.get(_NAME)
    if present is not None:
        return present.linear_sum_assignment
    spec = importlib.util.find_spec("scipy")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("scipy not found")
    for folder in spec.submodule_search_locations:
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            path = Path(folder) / "optimize" / f"_lsap{suffix}"
            if not path.is_file():
                continue
            ext_spec = importlib.util.spec_from_file_location(_NAME, path)
            if ext_spec is None or ext_spec.loader is None:
                continue
            module = importlib.util.module_from_spec(ext_spec)
            sys.modules[_NAME] = module
            try:
                ext_spec.loader.exec_module(module)
                solver = module.linear_sum_assignment
            except BaseException:
                sys.modules.pop(_NAME, None)
                raise
            return solver
    raise ImportError("scipy/optimize/_lsap extension not found")


def _load() -> tuple[Callable[..., Any], bool]:
    try:
        return _load_direct(), True
    except Exception:  # any layout problem: the ordinary import (same function, more memory)
        from scipy.optimize import linear_sum_assignment as solver

        return solver, False


_solver, loaded_directly = _load()


def linear_sum_assignment(cost_matrix: npt.ArrayLike, maximize: bool = False) -> IndexPair:
    """Solve the rectangular linear sum assignment problem: ``scipy.optimize``'s contract.

    Parameters
    ----------
    cost_matrix : array_like, 2-D
        Cost of assigning row ``i`` to column ``j``; ``inf`` forbids a pair (a ``ValueError``
        if no complete assignment of the smaller side is feasible).
    maximize : bool
        Maximise the total instead of minimising it.

    Returns
    -------
    row_ind, col_ind : ndarray of intp
        The assigned pairs, ``row_ind`` sorted; ``cost_matrix[row_ind, col_ind].sum()`` is optimal.
    """
    return _solver(cost_matrix, maximize)
