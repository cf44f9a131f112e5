"""The tracker's mask and one-lookup paths give what the NumPy set routines and the
cell-by-cell clutter lookup they replaced gave (bit for bit)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from anytimefusion.method import tracking
from anytimefusion.method.tracking import tracker


def test_without_is_setdiff1d() -> None:
    rng = np.random.default_rng(1)
    for n in (0, 1, 5, 40):
        index = np.arange(n, dtype=np.int64)
        for _ in range(20):
            drop = rng.choice(n, size=rng.integers(0, n + 1), replace=False) if n else index
            keep = rng.random(n) < 0.7
            assert np.array_equal(tracker._without(index, drop), np.setdiff1d(index, drop))
            got = tracker._without(index, drop, keep)
            want = np.setdiff1d(index[keep], drop)
            assert got.dtype == want.dtype and np.array_equal(got, want)


def _density_cell_by_cell(
    state: tracker.TrackerState, xy_m: np.ndarray, params: tracker.TrackerParams
) -> np.ndarray:
    lam0, cell = params.clutter_density_per_m2, params.clutter_map_cell_m
    ij = np.floor(xy_m / cell).astype(np.int64)
    counts = np.zeros(xy_m.shape[0])
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            k = tracker._cell_keys(ij[:, 0] + di, ij[:, 1] + dj)
            pos = np.minimum(np.searchsorted(state.clutter_keys, k), state.clutter_keys.size - 1)
            counts += np.where(state.clutter_keys[pos] == k, state.clutter_counts[pos], 0.0)
    area = 9.0 * cell * cell
    prior = params.clutter_map_prior_scans
    lam = (lam0 * area * prior + counts) / (area * (prior + state.clutter_exposure_scans))
    return np.maximum(lam, lam0 * params.clutter_map_floor)


def test_clutter_density_is_the_cell_by_cell_sum() -> None:
    params = tracking.VESSEL_TRACKER
    assert params.clutter_map_cell_m > 0 and params.clutter_density_per_m2 > 0
    rng = np.random.default_rng(2)
    state = tracking.initial_state(params)
    for _ in range(30):  # a map built as the tracker builds it, plots clustered
        plots = rng.normal(0.0, 3 * params.clutter_map_cell_m, size=(rng.integers(0, 30), 2))
        keys, counts, exposure = tracker.update_clutter_map(state, plots, params)
        state = tracker.TrackerState(
            votes=state.votes,
            clutter_keys=keys,
            clutter_counts=counts,
            clutter_exposure_scans=exposure,
        )
        xy = rng.normal(0.0, 3 * params.clutter_map_cell_m, size=(rng.integers(1, 12), 2))
        got = tracker.clutter_density(state, xy, params)
        assert np.array_equal(got, _density_cell_by_cell(state, xy, params))


# ----------------------------------------------------------------------------- per-scan costs
# The references below are the tracker's earlier code, kept to show that the cheaper code that
# replaced it gives the same arrays and values, bit for bit.
def _popcount_loop(x: np.ndarray) -> np.ndarray:
    out = np.zeros_like(x)
    y = x.copy()
    while (y > 0).any():
        out += y & 1
        y >>= 1
    return out


def test_popcount_is_the_bit_loop() -> None:
    rng = np.random.default_rng(4)
    x = np.concatenate([np.arange(300), rng.integers(0, 1 << 62, size=300)]).astype(np.int64)
    got = tracker._popcount(x)
    assert got.dtype == np.int64 and np.array_equal(got, _popcount_loop(x))


def _clutter_map_unique(state, plots_xy_m, params):
    keep = 1.0 - 1.0 / max(params.clutter_map_memory_scans, 1.0)
    ij = np.floor(plots_xy_m / params.clutter_map_cell_m).astype(np.int64).reshape(-1, 2)
    keys = np.concatenate([state.clutter_keys, tracker._cell_keys(ij[:, 0], ij[:, 1])])
    counts = np.concatenate([state.clutter_counts * keep, np.ones(ij.shape[0])])
    uniq, inv = np.unique(keys, return_inverse=True)
    summed = np.bincount(inv.reshape(-1), weights=counts, minlength=uniq.size)
    alive = summed >= 0.01
    return uniq[alive].astype(np.int64), summed[alive].astype(np.float64)


def test_clutter_map_update_is_the_unique_inverse_sum() -> None:
    params = tracking.VESSEL_TRACKER
    rng = np.random.default_rng(5)
    state = tracking.initial_state(params)
    for k in range(60):
        plots = rng.normal(0.0, 4 * params.clutter_map_cell_m, size=(rng.integers(0, 25), 2))
        if k % 7 == 3:  # a restored state may hold keys unsorted and repeated
            perm = rng.permutation(state.clutter_keys.size)
            state = tracker.TrackerState(
                votes=state.votes,
                clutter_keys=np.concatenate([state.clutter_keys[perm], state.clutter_keys[:2]]),
                clutter_counts=np.concatenate(
                    [state.clutter_counts[perm], state.clutter_counts[:2]]
                ),
                clutter_exposure_scans=state.clutter_exposure_scans,
            )
        keys, counts, exposure = tracker.update_clutter_map(state, plots, params)
        want_keys, want_counts = _clutter_map_unique(state, plots, params)
        assert keys.dtype == np.int64 and counts.dtype == np.float64
        assert np.array_equal(keys, want_keys) and np.array_equal(counts, want_counts)
        state = tracker.TrackerState(
            votes=state.votes,
            clutter_keys=keys,
            clutter_counts=counts,
            clutter_exposure_scans=exposure,
        )


def _measurements_before(detections, nav, params):
    n = len(detections)
    kind = np.array([tracker.KIND_CODE.get(d.kind, 0) for d in detections], dtype=np.int64)
    xy = np.array([[d.x_m, d.y_m] for d in detections], dtype=np.float64).reshape(n, 2)
    rel_az = np.array([d.azimuth_deg for d in detections], dtype=np.float64)
    class_id = np.array([d.class_id for d in detections], dtype=np.int64)
    finite = np.isfinite(xy).all(axis=1)
    camera = kind == tracker.KIND_CODE["camera_only"]
    bearing_only = camera & (~finite | (params.camera_only_mode == "bearing"))
    dx, dy = xy[:, 0] - nav.x_m, xy[:, 1] - nav.y_m
    range_m = np.hypot(dx, dy)
    brg = np.where(finite, np.arctan2(dx, dy), np.radians(nav.heading_deg + rel_az))
    pos = ~bearing_only
    radar_sb = np.radians(params.radar_azimuth_sigma_deg)
    cam_sb = np.radians(params.camera_azimuth_sigma_deg)
    sigma_r = np.where(
        camera,
        np.maximum(params.camera_range_sigma_frac * range_m, params.camera_range_sigma_min_m),
        params.radar_range_sigma_m,
    )
    fused_sb = min(cam_sb, radar_sb) if params.fused_position == "camera_azimuth" else radar_sb
    sigma_b = np.where(
        kind == tracker.KIND_CODE["radar_only"],
        radar_sb,
        np.where(kind == tracker.KIND_CODE["fused"], fused_sb, min(cam_sb, radar_sb)),
    )
    rb, sb = brg[pos], sigma_b[pos]
    u = np.stack([np.sin(rb), np.cos(rb)], axis=-1)
    t = np.stack([np.cos(rb), -np.sin(rb)], axis=-1)
    var_r, var_t = sigma_r[pos] ** 2, (range_m[pos] * sb) ** 2
    cov = (
        var_r[:, None, None] * u[:, :, None] * u[:, None, :]
        + var_t[:, None, None] * t[:, :, None] * t[:, None, :]
    )
    idx = np.arange(n, dtype=np.int64)
    return {
        "pos_index": idx[pos],
        "pos_xy_m": xy[pos],
        "pos_cov_m2": cov,
        "pos_kind": kind[pos],
        "brg_index": idx[bearing_only],
        "brg_rad": brg[bearing_only],
        "brg_sigma_rad": np.full(int(bearing_only.sum()), cam_sb),
        "class_id": class_id,
        "kind": kind,
    }


def _random_detections(rng, n, nan_cameras):
    from track_world import det

    out = []
    for _ in range(n):
        kind = str(rng.choice(["fused", "radar_only", "camera_only"]))
        x, y = rng.normal(0.0, 800.0, size=2)
        d = det(x, y, kind, int(rng.integers(-1, 6)))
        if kind == "camera_only" and nan_cameras and rng.random() < 0.5:
            d = d._replace(x_m=float("nan"), y_m=float("nan"))
        out.append(d)
    return out


def test_measurements_are_as_before() -> None:
    from anytimefusion.method.frames import NavSample

    rng = np.random.default_rng(6)
    nav = NavSample(stamp_ns=0, x_m=120.0, y_m=-40.0, heading_deg=33.0)
    for mode in ("polar", "bearing"):
        for fused_position in ("camera_azimuth", "radar"):
            params = tracking.TrackerParams(camera_only_mode=mode, fused_position=fused_position)
            for k in range(40):
                dets = _random_detections(rng, int(rng.integers(0, 15)), nan_cameras=k % 2 == 1)
                got = tracker.measurements(dets, nav, params)
                for name, want in _measurements_before(dets, nav, params).items():
                    have = getattr(got, name)
                    assert have.dtype == want.dtype and have.shape == want.shape, name
                    assert np.array_equal(have, want, equal_nan=True), name


def _report_before(state, nav, params):
    x = state.states.copy()
    speed = np.hypot(x[:, 2], x[:, 3])
    if params.reference_ahead_m:
        ahead = params.reference_ahead_m * np.minimum(speed, 1.0) / np.maximum(speed, 1e-9)
        x[:, :2] += x[:, 2:] * ahead[:, None]
    rel = x[:, :2] - np.array([nav.x_m, nav.y_m])
    cog = np.radians(nav.cog_deg)
    own_v = nav.sog_mps * np.array([np.sin(cog), np.cos(cog)])
    cpa, tcpa = tracking.cpa_tcpa(rel, x[:, 2:] - own_v)
    course = tracker.bearing_deg(x[:, 2], x[:, 3])
    rng = np.hypot(rel[:, 0], rel[:, 1])
    brg = tracker.bearing_deg(rel[:, 0], rel[:, 1])
    sigma = tracker._position_sigma(state.covs)
    has_vote = state.votes.sum(axis=1) > 0
    cls = np.where(has_vote, state.votes.argmax(axis=1), tracker.UNKNOWN_CLASS)
    out = []
    for i in np.argsort(state.ids):
        if state.dormant[i]:
            continue
        status: Literal["tentative", "confirmed", "coasting"]
        if state.confirmed[i]:
            status = "confirmed" if state.sensors[i] > 0 else "coasting"
            if state.max_disp_m[i] < params.report_min_displacement_m:
                continue
        else:
            if not params.report_tentative:
                continue
            status = "tentative"
        out.append(
            tracker.Track(
                track_id=int(state.ids[i]),
                status=status,
                sensors=tracker.SENSORS_FROM_CODE[int(state.sensors[i])],
                class_id=int(cls[i]),
                x_m=float(x[i, 0]),
                y_m=float(x[i, 1]),
                course_deg=float(course[i]),
                speed_mps=float(speed[i]),
                range_m=float(rng[i]),
                bearing_deg=float(brg[i]),
                cpa_m=float(cpa[i]),
                tcpa_s=float(tcpa[i]),
                position_sigma_m=float(sigma[i]),
                hits=int(state.hits[i]),
                age_scans=int(state.age[i]),
                stamp_ns=int(state.stamp_ns),
            )
        )
    return tuple(out)


def test_report_and_select_are_as_before() -> None:
    from track_world import NAV, SCAN_NS

    rng = np.random.default_rng(7)
    variants = [
        tracking.TrackerParams(),
        tracking.VESSEL_TRACKER,
        tracking.TrackerParams(
            report_tentative=False,
            report_min_displacement_m=20.0,
            reference_ahead_m=5.0,
            dormant_scans=4,
            dormant_reacquire=True,
            clutter_density_per_m2=1e-4,
        ),
    ]
    targets = rng.uniform(-1500.0, 1500.0, size=(8, 2))
    speeds = rng.normal(0.0, 4.0, size=(8, 2))
    for params in variants:
        state = tracking.initial_state(params)
        for k in range(40):
            pos = targets + speeds * 2.0 * k
            seen = rng.random(len(pos)) < 0.8
            dets = [
                tracker.FusedObject("radar_only", 0.0, 0.0, float(x), float(y), 1.0, 0.0, 2)
                for x, y in pos[seen]
            ]
            dets += _random_detections(rng, int(rng.integers(0, 4)), nan_cameras=False)
            state, tracks = tracking.step(state, dets, NAV, k * SCAN_NS, params)
            assert tracks == _report_before(state, NAV, params)
            keep = rng.random(state.n_tracks) < 0.7
            sub = state.select(keep)
            for name in tracker._TRACK_FIELDS:
                assert np.array_equal(getattr(sub, name), getattr(state, name)[keep])
            assert state.select(np.ones(state.n_tracks, dtype=bool)) is state
