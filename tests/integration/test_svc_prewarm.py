"""Fusion's warm-up pass before each paced frame: it runs, and it changes nothing that goes out.

The same recording goes through fusion twice at a paced speed, once with the warm-up pass and
once without (each run under a key root of its own); the fused objects and the tracks must be
the same, and the status must count the passes of the first run and none of the second.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.messages import FusedObjectsMsg, TracksMsg, convert, keys
from anytimefusion.runtime import bus
from svc_helpers import KeyWatch, Launcher, decode_status

pytestmark = pytest.mark.integration

FRAMES = 20


def _run(
    launcher: Launcher, client: zenoh.Session, root: str, recording: Path, prewarm: bool
) -> tuple[list[object], list[object], dict[str, int]]:
    """Fused objects and tracks of every frame (by frame), and fusion's last counters."""
    launcher.root = root
    objects = KeyWatch(client, keys.fusion_objects(root))
    tracks = KeyWatch(client, keys.tracks(root))
    status = KeyWatch(client, keys.status(root, "fusion"))
    try:
        launcher.start("store", env={"AF_STORE_DB": str(launcher.tmp / f"{root[-4:]}.sqlite")})
        fusion = launcher.start("fusion", env={"AF_FUSION_PREWARM": str(prewarm).lower()})
        # 10x the recorded pace: a frame every 200 ms (set1 scans every 2 s), a paced stream
        # whose gaps stay within FramePace's 10 % (20 ms) even with the suite's other tests
        # on the same cores (at 100 ms, 2 passes in 11 foreseeable frames were seen then)
        ingest = launcher.start(
            "ingest", "--recording", str(recording), "--speed", "10", wait=False
        )
        objects.wait_count(FRAMES, 60)
        tracks.wait_count(FRAMES, 10)
        assert ingest.popen.wait(30) == 0
        fusion.terminate()
        status.wait(lambda s: decode_status(s[-1]).state == "stopping", 10, "last status")
        counters = dict(decode_status(status.samples[-1]).counters)
    finally:
        for w in (objects, tracks, status):
            w.close()
    fused = [
        convert.fused_objects_from_msg(bus.decode_sample(s, FusedObjectsMsg))
        for s in objects.samples
    ]
    tracked = [convert.tracks_from_msg(bus.decode_sample(s, TracksMsg)) for s in tracks.samples]
    return fused, tracked, counters


def test_the_warm_up_pass_runs_and_changes_no_output(
    launcher: Launcher, client: zenoh.Session, root: str, short_recording: Path
) -> None:
    warm = _run(launcher, client, f"{root}/warm", short_recording, prewarm=True)
    cold = _run(launcher, client, f"{root}/cold", short_recording, prewarm=False)
    assert len(warm[0]) == len(cold[0]) == FRAMES
    assert warm[0] == cold[0]  # the fused objects, frame by frame
    assert warm[1] == cold[1]  # the tracks (ids, states, covariances)
    # the pace needs 9 frames to foresee the 10th: passes for most of the 11 after that
    assert warm[2].get("prewarm_passes", 0) + warm[2].get("prewarm_stopped", 0) >= 3
    assert warm[2].get("prewarm_errors", 0) == 0
    assert "prewarm_passes" not in cold[2]
