"""The tracker's compiled scan step (``track_step`` in ``_kernels.c``) against its NumPy code.

Each run goes through :func:`tracking.step` twice, with the kernels and with
``_native.kernels`` set to ``None``, and every state after every scan is compared: counts,
flags, ids, histories and clutter-map keys exactly, floats to 1e-9 relative (the NumPy code's
matrix products are einsum and BLAS, whose order of summation is the library's, so the two
agree to rounding, not bit for bit), and the reported tracks likewise.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

import numpy as np
import pytest
from anytimefusion import sim
from anytimefusion.errors import InvalidInput
from anytimefusion.method import calibration, tracking
from anytimefusion.method.frames import FusedObject, NavSample
from anytimefusion.method.fusion import FusionParams, _native, fuse
from anytimefusion.method.tracking import TrackerParams, TrackerState, initial_state, step
from anytimefusion.method.tracking.tracker import _step_compiled
from track_world import det

KERNELS = _native.kernels
needs_kernels = pytest.mark.skipif(KERNELS is None, reason="compiled kernels not built")

Scan = tuple[list[FusedObject], NavSample, int]

PARAM_SETS: list[TrackerParams] = [
    TrackerParams(),
    tracking.VESSEL_TRACKER,
    TrackerParams(
        **tracking.tracker.VESSEL_TRACKER_KW,
        init_exclusion_m=60.0,
        report_min_displacement_m=15.0,
        report_min_speed_sigmas=2.0,
        dormant_scans=3,
        reference_ahead_m=5.0,
        clutter_map_floor=0.2,
    ),
    TrackerParams(
        confirm_m=1,
        confirm_n=3,
        fused_position="radar",
        clutter_density_per_m2=3e-5,
        coasting_last=True,
        initiate_kinds=("camera_only", "radar_only"),
    ),
]


def _scenario(seed: int, n_scans: int = 40) -> list[Scan]:
    """Ships crossing past a moving ownship, with clutter, missed plots, split returns and
    camera-only objects; all three kinds of detection, class ids in and out of range."""
    rng = np.random.default_rng(seed)
    n_ships = int(rng.integers(1, 7))
    pos = rng.uniform(-800, 800, (n_ships, 2))
    vel = rng.uniform(-6, 6, (n_ships, 2))
    own = np.zeros(2)
    scans: list[Scan] = []
    for k in range(n_scans):
        dt = 2.0 + (rng.uniform(-0.3, 0.3) if k % 5 == 4 else 0.0)
        stamp_ns = (scans[-1][2] + int(dt * 1e9)) if scans else 0
        own = own + np.array([0.0, 3.0]) * dt
        pos = pos + vel * dt
        nav = NavSample(stamp_ns=stamp_ns, x_m=own[0], y_m=own[1], heading_deg=0.0, sog_mps=3.0)
        dets = []
        for p in pos:
            if rng.random() < 0.12:
                continue  # missed
            kind = rng.choice(["fused", "radar_only", "camera_only"], p=[0.5, 0.35, 0.15])
            noise = rng.normal(0, 6.0 if kind != "camera_only" else 25.0, 2)
            dets.append(det(*(p + noise), kind, int(rng.integers(-1, 7)), nav=nav))
            if rng.random() < 0.1:  # a split return beside it
                dets.append(det(*(p + noise + rng.normal(0, 8, 2)), "radar_only", nav=nav))
        for _ in range(int(rng.poisson(4))):  # clutter, some of it at a fixed spot (a quay)
            c = own + rng.uniform(-900, 900, 2) if rng.random() < 0.6 else np.array([300, 450])
            dets.append(det(*(c + rng.normal(0, 5, 2)), "radar_only", nav=nav))
        order = rng.permutation(len(dets))
        scans.append(([dets[i] for i in order], nav, stamp_ns))
    return scans


def _run(
    scans: list[Scan], params: TrackerParams, compiled: bool, monkeypatch: pytest.MonkeyPatch
) -> list[tuple[TrackerState, tuple[Any, ...]]]:
    monkeypatch.setattr(_native, "kernels", KERNELS if compiled else None)
    state, out = initial_state(params), []
    for dets, nav, stamp_ns in scans:
        state, tracks = step(state, dets, nav, stamp_ns, params)
        out.append((state, tracks))
    monkeypatch.setattr(_native, "kernels", KERNELS)
    return out


def _close(a: Any, b: Any, what: str) -> None:
    if isinstance(a, float) or (isinstance(a, np.ndarray) and a.dtype.kind == "f"):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9, err_msg=what)
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and np.array_equal(a, b), what
    else:
        assert a == b, what


def _same_runs(scans: list[Scan], params: TrackerParams, mp: pytest.MonkeyPatch) -> int:
    fast, slow = _run(scans, params, True, mp), _run(scans, params, False, mp)
    reported = 0
    for k, ((sf, tf), (ss, ts)) in enumerate(zip(fast, slow, strict=True)):
        for f in dataclasses.fields(TrackerState):
            a, b = getattr(sf, f.name), getattr(ss, f.name)
            if isinstance(a, np.ndarray):
                assert a.shape == b.shape, (k, f.name)
            _close(a, b, f"scan {k} {f.name}")
        assert len(tf) == len(ts), k
        for x, y in zip(tf, ts, strict=True):
            for f in dataclasses.fields(x):
                _close(getattr(x, f.name), getattr(y, f.name), f"scan {k} track {f.name}")
        reported += len(tf)
    return reported


@needs_kernels
@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("p", range(len(PARAM_SETS)))
def test_compiled_step_agrees_with_numpy(
    seed: int, p: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert _same_runs(_scenario(seed), PARAM_SETS[p], monkeypatch) > 0


@needs_kernels
def test_compiled_step_agrees_on_simulated_stage4_objects(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Stage IV's objects on frames of set1 and set2, with the vessel's settings."""
    for preset in ("set1", "set2"):
        simulation = sim.Simulation(sim.load_preset(preset))
        models = {c.name: calibration.naive_model(c) for c in simulation.sensors.cameras}
        scans: list[Scan] = []
        for frame, _truth in itertools.islice(simulation.frames(), 30):
            objects = fuse(frame, simulation.sensors, models, {}, FusionParams()).objects
            scans.append((list(objects), frame.nav, frame.stamp_ns))
        assert _same_runs(scans, tracking.VESSEL_TRACKER, monkeypatch) > 0


@needs_kernels
def test_the_compiled_step_is_the_one_that_runs() -> None:
    """With the kernels there, ``step`` takes the compiled path for the vessel's case (an
    assertion that the comparisons above compare two different paths)."""
    scans = _scenario(3, 5)
    state = initial_state(tracking.VESSEL_TRACKER)
    for dets, nav, stamp_ns in scans:
        new = _step_compiled(state, dets, nav, stamp_ns, 2.0, tracking.VESSEL_TRACKER)
        assert new is not None
        state, _ = step(state, dets, nav, stamp_ns, tracking.VESSEL_TRACKER)


@needs_kernels
def test_cases_the_kernel_leaves_to_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    """Bearing-only cameras, dormant reacquisition, bad detections: the NumPy code runs (and
    raises its own errors), with the same results either way."""
    nav = NavSample(stamp_ns=0, x_m=0.0, y_m=0.0, heading_deg=0.0)
    no_range = FusedObject("camera_only", np.nan, np.nan, np.nan, np.nan, np.nan, 20.0, 1)
    state = initial_state()
    assert _step_compiled(state, [no_range], nav, 0, 0.0, TrackerParams()) is None
    bearing = TrackerParams(camera_only_mode="bearing")
    assert _step_compiled(state, [det(10, 300, "camera_only")], nav, 0, 0.0, bearing) is None
    reacquire = TrackerParams(dormant_scans=3, dormant_reacquire=True)
    assert _step_compiled(state, [det(10, 300)], nav, 0, 0.0, reacquire) is None
    bad = FusedObject("radar_only", np.nan, 0.0, np.nan, 0.0, 1.0, 0.0, 1)
    with pytest.raises(InvalidInput, match="non-finite position"):
        step(state, [bad], nav, 0, TrackerParams())
    odd = det(10, 300)._replace(kind="sonar")  # type: ignore[arg-type]
    with pytest.raises(InvalidInput, match="unknown detection kind"):
        step(state, [odd], nav, 0, TrackerParams())
    for params in (bearing, reacquire):
        scans = [
            ([det(10 + 3 * k, 300, "fused"), det(-200, 500 - 2 * k, "camera_only")], nav, k * 10**9)
            for k in range(12)
        ]
        assert _same_runs(scans, params, monkeypatch) > 0


@needs_kernels
def test_the_input_state_is_not_changed() -> None:
    scans = _scenario(5, 12)
    state = initial_state(tracking.VESSEL_TRACKER)
    for dets, nav, stamp_ns in scans:
        before = {f.name: np.copy(getattr(state, f.name)) for f in dataclasses.fields(state)}
        new, _ = step(state, dets, nav, stamp_ns, tracking.VESSEL_TRACKER)
        for name, value in before.items():
            assert np.array_equal(getattr(state, name), value), name
        state = new
    assert state.n_tracks > 0


@needs_kernels
def test_a_restored_state_steps_on_the_same(monkeypatch: pytest.MonkeyPatch) -> None:
    """A state from ``from_dict`` (hot swap: lists back to arrays) goes through the kernel."""
    scans = _scenario(7, 20)
    params = tracking.VESSEL_TRACKER
    state = initial_state(params)
    for dets, nav, stamp_ns in scans[:10]:
        state, _ = step(state, dets, nav, stamp_ns, params)
    restored = TrackerState.from_dict(state.to_dict())
    for dets, nav, stamp_ns in scans[10:]:
        assert _step_compiled(restored, dets, nav, stamp_ns, 2.0, params) is not None
        state, a = step(state, dets, nav, stamp_ns, params)
        restored, b = step(restored, dets, nav, stamp_ns, params)
        assert a == b


@needs_kernels
@pytest.mark.parametrize("shape", [(1, 1), (3, 3), (4, 9), (7, 12), (20, 20), (5, 60)])
def test_lsap_matches_scipy(shape: tuple[int, int]) -> None:
    from scipy.optimize import linear_sum_assignment

    assert KERNELS is not None
    rng = np.random.default_rng(shape[0] * 100 + shape[1])
    for trial in range(30):
        cost = rng.uniform(-5, 20, shape)
        if trial % 3 == 0:
            cost = np.round(cost)  # ties
        col4row = np.empty(shape[0], np.int64)
        KERNELS.lsap(cost.ravel(), shape[0], shape[1], col4row)
        assert np.unique(col4row).size == shape[0] and col4row.min() >= 0
        r, c = linear_sum_assignment(cost)
        ours = cost[np.arange(shape[0]), col4row].sum()
        assert ours == pytest.approx(cost[r, c].sum(), abs=1e-9)
        if trial % 3:
            assert np.array_equal(col4row, c)


@needs_kernels
def test_track_step_refuses_bad_arguments() -> None:
    """Lengths that do not match, wrong dtypes and read-only outputs raise, before anything
    is read or written."""
    from anytimefusion.method.tracking.tracker import _kernel_params

    assert KERNELS is not None
    prm = _kernel_params(TrackerParams())

    def args(t: int = 2, d: int = 3, k: int = 1, **bad: Any) -> list[Any]:
        f, i, b = np.zeros, (lambda n: np.zeros(n, np.int64)), (lambda n: np.zeros(n, bool))
        cap, kc = t + d, k + d
        a: dict[str, Any] = dict(
            prm=prm, nav=f(2), xy=f(2 * d), kind=i(d) + 2, cls=i(d), ids=i(t), states=f(4 * t),
            covs=f(16 * t) + 1, hits=i(t), misses=i(t), age=i(t), history=i(t), conf=b(t),
            dorm=b(t), disp=f(t), score=f(t), origin=f(2 * t), votes=f(5 * t), keys=i(k),
            counts=f(k), dt=1.0, exp=0.0, next_id=1, o_ids=i(cap), o_states=f(4 * cap),
            o_covs=f(16 * cap), o_hits=i(cap), o_misses=i(cap), o_age=i(cap),
            o_history=i(cap), o_conf=b(cap), o_sensors=i(cap), o_votes=f(5 * cap),
            o_origin=f(2 * cap), o_disp=f(cap), o_score=f(cap), o_dorm=b(cap),
            o_keys=i(kc), o_counts=f(kc),
        )  # fmt: skip
        a.update(bad)
        return list(a.values())

    status, *_ = KERNELS.track_step(*args())
    assert status == 0
    for name, value in [
        ("xy", np.zeros(5)),
        ("covs", np.zeros(31)),
        ("votes", np.zeros(9)),
        ("counts", np.zeros(2)),
        ("o_states", np.zeros(19)),
        ("o_keys", np.zeros(3, np.int64)),
        ("prm", prm[:-1].copy()),
        ("prm", np.where(np.arange(prm.size) == 18, 0.0, prm)),  # n_classes 0
    ]:
        with pytest.raises(ValueError):
            KERNELS.track_step(*args(**{name: value}))
    for name, value in [
        ("states", np.zeros(8, np.float32)),
        ("kind", np.zeros(3)),
        ("conf", np.zeros(2, np.int64)),
        ("o_ids", np.zeros(5, np.int64)[::-1]),
    ]:
        with pytest.raises(TypeError):
            KERNELS.track_step(*args(**{name: value}))
    frozen = np.zeros(5, np.int64)
    frozen.setflags(write=False)
    with pytest.raises(TypeError):
        KERNELS.track_step(*args(o_ids=frozen))
    with pytest.raises(TypeError):
        KERNELS.track_step(*args()[:-1])
