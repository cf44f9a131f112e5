"""Hot swap: kill -9 the active calibration mid-run; a standby takes over from the store."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import zenoh
from anytimefusion.io.messages import AzimuthModelMsg, CalibStateMsg, FusedObjectsMsg, keys
from anytimefusion.io.recording import open_recording
from anytimefusion.method import calibration
from anytimefusion.method.calibration import CalibrationParams, CalibrationState
from anytimefusion.runtime.pubsub import decode_sample, fetch
from svc_helpers import Launcher, decode_status

pytestmark = pytest.mark.integration

SPEED = 4.0


def _uninterrupted(rec_dir: Path) -> dict[str, CalibrationState]:
    rec = open_recording(rec_dir)
    p = CalibrationParams()
    states = {c.name: calibration.initial_state(c, p) for c in rec.sensors.cameras}
    for frame in rec:
        states, _ = calibration.step_all(states, frame, rec.chart, rec.sensors, p)
    return states


def test_hot_swap_keeps_fusion_going_and_resumes_state(
    launcher: Launcher,
    client: zenoh.Session,
    root: str,
    tmp_path: Path,
    short_recording: Path,
    watch,
) -> None:
    rec = open_recording(short_recording)
    n = len(rec)
    fused = watch(keys.fusion_objects(root))
    status = watch(keys.status(root, "calibration"))
    launcher.start("store", env={"AF_STORE_DB": str(tmp_path / "s.sqlite")})
    active = launcher.start("calibration", instance="calib-a")
    standby = launcher.start("calibration", instance="calib-b")
    launcher.start("fusion")
    launcher.start("ingest", "--recording", str(short_recording), "--speed", str(SPEED), wait=False)

    fused.wait_count(n // 2, 60)
    before = [decode_status(s) for s in status.samples if decode_status(s).instance == "calib-a"]
    samples_before = max(int(m.counters.get("samples", 0)) for m in before)
    active.kill()
    t_kill = time.monotonic()

    def b_active(samples: list[zenoh.Sample]) -> bool:
        return any(
            (m := decode_status(s)).instance == "calib-b" and m.state == "running" for s in samples
        )

    status.wait(b_active, 60, "the standby to take over")
    takeover_s = time.monotonic() - t_kill
    replacement = launcher.start("calibration", instance="calib-c")  # the new standby
    fused.wait_count(n, 60)

    # fusion went on through the swap: every frame fused, in order (that it needs no
    # calibration process at all is test_compose_run's hot swap)
    msgs = [decode_sample(s, FusedObjectsMsg) for s in fused.samples]
    assert [m.frame_index for m in msgs] == list(range(n))

    # the new instance resumed (sample count continues) and lost no frame
    b = [m for m in map(decode_status, status.samples) if m.instance == "calib-b"]
    resumed = max(int(m.counters.get("resumed_samples", 0)) for m in b)
    assert resumed >= samples_before
    want = _uninterrupted(short_recording)
    status.wait(
        lambda ss: any(
            (m := decode_status(s)).instance == "calib-b" and m.counters.get("last_seq") == n - 1
            for s in ss
        ),
        30,
        "calibration to finish",
    )
    stored = fetch(client, keys.calib_state_all(root), CalibStateMsg)
    for cam, st in want.items():
        got = stored[keys.calib_state(root, cam)]
        assert got.samples == st.n_matches, cam
        assert CalibrationState.from_dict(got.state).to_dict() == st.to_dict(), cam
    models = fetch(client, keys.calib_azimuth_all(root), AzimuthModelMsg)
    u = np.linspace(0, 960, 97)
    for cam, st in want.items():
        m = calibration.model_from_state(st, CalibrationParams())
        key = keys.calib_azimuth(root, cam)
        if m is None:
            assert key not in models
            continue
        from anytimefusion.io.messages import convert

        got_model = convert.azimuth_model_from_msg(models[key])
        assert np.max(np.abs(got_model.azimuth_deg(u) - m.azimuth_deg(u))) <= 0.05
    assert replacement.popen.poll() is None and standby.popen.poll() is None
    print(f"takeover {takeover_s:.2f} s, resumed {resumed}")
