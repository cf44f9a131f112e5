"""The whole pipeline as processes over a real router."""

from __future__ import annotations

from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.messages import FusedObjectsMsg, keys
from anytimefusion.runtime import bus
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
    # ingest's max keeps 2 frames in flight (``max_in_flight``): in a ring of 1 the second
    # overwrote the first when both came before fusion's loop took it (frame 0, ~1 run in 4)
    for name in ("calibration", "ipm"):
        launcher.start(name)
    launcher.start("fusion", env={"AF_FUSION_FRAME_DEPTH": "2"})
    ingest = launcher.start(
        "ingest",
        "--recording",
        str(short_recording),
        "--speed",
        "max",
        "--wait-for",
        "fusion,calibration,ipm",
        wait=False,
    )
    fused.wait_count(20, 120)
    assert ingest.popen.wait(30) == 0
    idx = [bus.decode_sample(s, FusedObjectsMsg).frame_index for s in fused.samples]
    assert idx == list(range(20))
