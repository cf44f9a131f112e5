"""A recording replayed in a loop keeps its pace in every pass (the long fault campaign replays
set1 in a loop; before this was fixed, every pass after the first went out at full speed and
the consumers' rings dropped most of it)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from anytimefusion.io.messages import keys
from svc_helpers import Launcher

pytestmark = pytest.mark.integration


def test_looped_recording_keeps_its_pace(
    launcher: Launcher, short_recording: Path, root: str, watch
) -> None:
    speed = 10.0  # set1 frames are 1 s apart: 10 frames a second, a pass of 20 in 2 s
    frames = watch(keys.frame(root))
    launcher.start("ingest", "--recording", str(short_recording), "--loop", "--speed", str(speed))
    frames.wait_count(1, 30)
    t0 = time.monotonic()
    time.sleep(4.0)  # two passes
    n = len(frames.samples) - 1
    rate = n / (time.monotonic() - t0)
    print(f"looped replay at {speed:.0f}x: {n} frames in 4 s ({rate:.1f}/s)")
    # paced: about 10 a second (a scan period's pause at each wrap), never a whole pass at once
    assert 22 <= n <= 50, n
