"""The pipeline over the bus gives the offline pipeline's accuracy."""

from __future__ import annotations

from pathlib import Path

import pytest
import zenoh
from anytimefusion.evaluation import metrics as evaluation
from anytimefusion.evaluation import pipeline
from anytimefusion.io.messages import FusedObjectsMsg, keys
from anytimefusion.io.recording import open_recording, read_truth
from anytimefusion.runtime.pubsub import decode_sample
from svc_helpers import Launcher

pytestmark = pytest.mark.integration


def _pairs(msg: FusedObjectsMsg) -> list[tuple[str, int, int, float]]:
    return [
        (r.camera, r.object_id, o.radar_id, o.score)
        for o in msg.objects
        if o.kind == "fused" and o.radar_id is not None
        for r in o.camera_refs
    ]


def _key(objects, wire: bool) -> list:  # type: ignore[no-untyped-def,type-arg]
    def refs(o):  # type: ignore[no-untyped-def]
        return tuple((r.camera, r.object_id) for r in o.camera_refs) if wire else o.camera_refs

    return sorted(
        (o.kind, o.radar_id, tuple(refs(o)), round(o.x_m, 3), round(o.y_m, 3)) for o in objects
    )


def test_bus_accuracy_equals_offline(
    launcher: Launcher, client: zenoh.Session, root: str, tmp_path: Path, watch
) -> None:
    """20 frames of set3, where boxes stand on the headland's skyline in the first frames:
    Stage IV reads the camera label image below each box on the bus as offline."""
    from svc_helpers import make_recording

    rec_dir = make_recording(tmp_path / "set3", "set3", 20)
    _compare(launcher, client, root, tmp_path, rec_dir, watch)


@pytest.mark.slow
def test_bus_accuracy_equals_offline_full_set1(
    launcher: Launcher, client: zenoh.Session, root: str, tmp_path: Path, watch
) -> None:
    import os

    from svc_helpers import make_recording

    cached = os.environ.get("AF_TEST_SET1")
    rec_dir = Path(cached) if cached else make_recording(tmp_path / "set1", "set1", 10_000)
    _compare(launcher, client, root, tmp_path, rec_dir, watch)


def _compare(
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
    launcher.start("store", env={"AF_STORE_DB": str(tmp_path / "s.sqlite")})
    lockstep = ("--lockstep", "calibration,ipm,fusion")
    for name in ("calibration", "ipm", "fusion"):
        launcher.start(name, *lockstep)
    ingest = launcher.start(
        "ingest",
        "--recording",
        str(short_recording),
        "--speed",
        "max",
        *lockstep,
        wait=False,
    )
    fused.wait_count(n, 60 + n)
    assert ingest.popen.wait(30) == 0
    by_index = {
        m.frame_index: m for m in (decode_sample(s, FusedObjectsMsg) for s in fused.samples)
    }
    assert sorted(by_index) == list(range(n))

    truth = read_truth(short_recording)
    assert truth is not None
    bus_counts = evaluation.count_run([_pairs(by_index[i]) for i in range(n)], truth)
    mode = pipeline.Mode()
    offline = pipeline.run_offline(rec, modes=(mode,))
    off_counts = evaluation.count_run([fr.results[mode.name].pairs for fr in offline.frames], truth)
    print(f"bus {bus_counts.to_dict()}\noffline {off_counts.to_dict()}")
    diff = [
        fr.index
        for fr in offline.frames
        if _key(fr.results[mode.name].objects, False) != _key(by_index[fr.index].objects, True)
    ]
    print(f"frames differing: {diff[:20]} ({len(diff)})")
    assert bus_counts.gt_pairs == off_counts.gt_pairs
    assert abs(bus_counts.successes - off_counts.successes) <= 0.005 * off_counts.gt_pairs
    assert bus_counts == off_counts  # lockstep: identical, frame for frame
    # and not only the counts: every frame's objects are the offline ones
    for fr in offline.frames:
        want = sorted(
            (o.kind, o.radar_id, tuple(o.camera_refs), round(o.x_m, 3), round(o.y_m, 3))
            for o in fr.results[mode.name].objects
        )
        got = sorted(
            (
                o.kind,
                o.radar_id,
                tuple((r.camera, r.object_id) for r in o.camera_refs),
                round(o.x_m, 3),
                round(o.y_m, 3),
            )
            for o in by_index[fr.index].objects
        )
        assert got == want, f"frame {fr.index} differs"
