"""``step_all`` runs Stage I once per frame and gives what ``step`` per camera gives."""

from __future__ import annotations

import json

import pytest
from anytimefusion.method import calibration
from anytimefusion.method.calibration import stage2

from benchmarks.workloads import as_buoy_frame, fusion_scene


def test_step_all_runs_stage1_once_and_matches_step_per_camera(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    sc = fusion_scene(60, 20, seed=5)
    params = calibration.CalibrationParams()
    per_cam = {c.name: calibration.initial_state(c, params) for c in sc.sensors.cameras}
    together = dict(per_cam)
    calls = [0]
    real = stage2.select_calibration_targets

    def counted(*args, **kwargs):  # type: ignore[no-untyped-def]
        calls[0] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(stage2, "select_calibration_targets", counted)
    n_frames = 12
    for k in range(n_frames):
        frame = as_buoy_frame(sc.frame, k)
        calls[0] = 0
        together, models = calibration.step_all(together, frame, sc.chart, sc.sensors, params)
        assert calls[0] == 1
        for name, st in list(per_cam.items()):
            per_cam[name], model = calibration.step(st, frame, sc.chart, sc.sensors, params)
            assert (model is None) == (name not in models)
            if model is not None:
                assert model == models[name]
    for name, st in per_cam.items():
        assert json.dumps(st.to_dict(), sort_keys=True) == json.dumps(
            together[name].to_dict(), sort_keys=True
        )
    assert any(s.coeffs for s in together.values())  # the fit ran


def test_no_stage1_when_no_camera_sees_a_buoy(monkeypatch: pytest.MonkeyPatch) -> None:
    sc = fusion_scene(30, 10, seed=6)  # boxes are ships: nothing to calibrate on
    # (buoy-only Stage I: with radar-camera pairs, Stage I names the radar buoys to leave out)
    params = calibration.CalibrationParams(pair_targets=False)
    states = {c.name: calibration.initial_state(c, params) for c in sc.sensors.cameras}

    def fail(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("Stage I ran")

    monkeypatch.setattr(stage2, "select_calibration_targets", fail)
    new, models = calibration.step_all(states, sc.frame, sc.chart, sc.sensors, params)
    assert not models and set(new) == set(states)
