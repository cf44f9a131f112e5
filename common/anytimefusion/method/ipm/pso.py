"""Particle swarm optimisation (global-best topology) over a box, for a batched objective.

The objective takes the whole swarm ``(P, D)`` and returns ``(P,)`` costs, so each iteration
is one vectorised evaluation. Velocities are clamped to a fraction of the box; a particle that
leaves the box is put back on its face and loses that velocity component. Stop rule: the global
best has not improved by more than ``stall_tol`` for ``stall_iters`` iterations (after at least
``min_iter``), or ``max_iter`` iterations.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from anytimefusion.errors import InvalidInput
from anytimefusion.method.frames import FloatArray

Objective = Callable[[FloatArray], FloatArray]


@dataclass(frozen=True)
class PsoResult:
    """Best position ``x`` ``(D,)``, its cost, iterations run, objective evaluations (particles)
    and whether the stall rule (rather than ``max_iter``) stopped it."""

    x: FloatArray
    cost: float
    iterations: int
    evaluations: int
    stalled: bool


def pso_minimise(
    objective: Objective,
    lower: npt.ArrayLike,
    upper: npt.ArrayLike,
    rng: np.random.Generator,
    *,
    swarm_size: int,
    max_iter: int,
    inertia: float = 0.72,
    cognitive: float = 1.49,
    social: float = 1.49,
    stall_iters: int = 10,
    stall_tol: float = 0.0,
    min_iter: int = 0,
    seeds: npt.ArrayLike | None = None,
    max_velocity_fraction: float = 0.25,
) -> PsoResult:
    """Minimise ``objective`` (``(P, D) -> (P,)``, any ``P``) over the box ``[lower, upper]``
    (Eq. 7); ``rng`` is the only source of randomness.

    ``inertia``, ``cognitive``, ``social`` weight the velocity update (Clerc-Kennedy
    constriction values by default). The run stops after ``max_iter`` iterations, or after
    ``stall_iters`` iterations without a global-best improvement above ``stall_tol`` but not
    before ``min_iter`` (a swarm started on a plateau needs a few to find the basin). ``seeds``
    ``(S, D)`` replace the first ``S`` random particles (e.g. the last estimate).
    """
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    if lo.shape != hi.shape or lo.ndim != 1 or np.any(hi < lo):
        raise InvalidInput("PSO bounds must be (D,) with lower <= upper")
    if swarm_size < 1:
        raise InvalidInput("swarm_size must be positive")
    dim = lo.size
    span = hi - lo
    x = lo + rng.random((swarm_size, dim)) * span
    if seeds is not None:
        s = np.atleast_2d(np.asarray(seeds, dtype=np.float64))[:swarm_size]
        x[: s.shape[0]] = np.clip(s, lo, hi)
    v_max = max_velocity_fraction * span
    v = (rng.random((swarm_size, dim)) * 2.0 - 1.0) * 0.5 * v_max
    f = np.asarray(objective(x), dtype=np.float64)
    evaluations = swarm_size
    p_best, p_cost = x.copy(), f.copy()
    g = int(np.argmin(p_cost))
    g_best, g_cost = p_best[g].copy(), float(p_cost[g])
    stall = 0
    iterations = 0
    stalled = False
    for _ in range(max_iter):
        iterations += 1
        r1 = rng.random((swarm_size, dim))
        r2 = rng.random((swarm_size, dim))
        v = inertia * v + cognitive * r1 * (p_best - x) + social * r2 * (g_best - x)
        v = np.minimum(np.maximum(v, -v_max), v_max)
        x = x + v
        out = (x < lo) | (x > hi)
        x = np.minimum(np.maximum(x, lo), hi)
        v[out] = 0.0
        f = np.asarray(objective(x), dtype=np.float64)
        evaluations += swarm_size
        better = f < p_cost
        p_best[better] = x[better]
        p_cost[better] = f[better]
        g = int(np.argmin(p_cost))
        if g_cost - p_cost[g] > stall_tol:
            stall = 0
        else:
            stall += 1
        if p_cost[g] < g_cost:
            g_best, g_cost = p_best[g].copy(), float(p_cost[g])
        if stall >= stall_iters and iterations >= min_iter:
            stalled = True
            break
    return PsoResult(g_best, g_cost, iterations, evaluations, stalled)
