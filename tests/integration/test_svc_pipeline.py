"""The whole pipeline as processes over a real router."""

from __future__ import annotations

from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.messages import FusedObjectsMsg, keys
from anytimefusion.runtime.pubsub import decode_sample
from svc_helpers import Launcher

pytestmark = [pytest.mark.integration, pytest.mark.slow]  # covered by test_svc_accuracy


def test_pipeline_produces_fused_objects_for_every_frame(
    launcher: Launcher,
    client: zenoh.Session,
    root: str,
    tmp_path: Path,
    short_recording: Path,
    watch,
) -> None:
    fused = watch(keys.fusion_objects(root))
    launcher.start("store", env={"AF_STORE_DB": str(tmp_path / "s.sqlite")})
    # a pipelined replay: fusion the one lockstep stage, ingest two frames ahead of it;
    # calibration and ipm take the latest frame
    for name in ("calibration", "ipm"):
        launcher.start(name)
    launcher.start("fusion", "--lockstep", "fusion")
    ingest = launcher.start(
        "ingest",
        "--recording",
        str(short_recording),
        "--speed",
        "max",
        "--lockstep",
        "fusion",
        "--max-in-flight",
        "2",
        wait=False,
    )
    fused.wait_count(20, 120)
    assert ingest.popen.wait(30) == 0
    idx = [decode_sample(s, FusedObjectsMsg).frame_index for s in fused.samples]
    assert idx == list(range(20))
