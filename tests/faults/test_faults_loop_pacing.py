"""A recording replayed in a loop keeps its pace in every pass: the second pass takes as long
as the recording at that speed, and the wrap pauses about a frame interval (a pass that went
out at full speed would overrun the consumers' rings, which drop most of it).

Only lower bounds on time: a loaded machine can make the replay slower, never faster."""

from __future__ import annotations

from pathlib import Path

import pytest
from anytimefusion.io.messages import keys
from anytimefusion.io.recording import open_recording
from svc_helpers import Launcher

pytestmark = pytest.mark.integration


def test_looped_recording_keeps_its_pace(
    launcher: Launcher, short_recording: Path, root: str, watch
) -> None:
    speed = 20.0
    rec = open_recording(short_recording)
    n = len(rec)
    recorded_s = (rec.frame(n - 1).stamp_ns - rec.frame(0).stamp_ns) / 1e9
    pass_s = recorded_s / speed
    interval_s = pass_s / (n - 1)
    frames = watch(keys.frame(root))
    launcher.start("ingest", "--recording", str(short_recording), "--loop", "--speed", str(speed))
    samples = frames.wait_count(2 * n + 1, 90)  # two passes and the first frame of a third
    t = [s.timestamp.get_time_as_ntp64().as_secs_f64() for s in samples]
    second_pass = t[2 * n - 1] - t[n]
    wrap = t[n] - t[n - 1]
    print(f"looped replay at {speed:.0f}x: second pass {second_pass:.2f} s, wrap {wrap:.3f} s")
    assert second_pass >= 0.9 * pass_s, (second_pass, pass_s)
    assert wrap >= 0.5 * interval_s, (wrap, interval_s)
