"""Track IDs survive a fusion restart: the tracker state goes through the store
(``<root>/state/fusion/tracker``) and a new fusion process continues from it."""

from __future__ import annotations

from pathlib import Path

import pytest
import zenoh
from anytimefusion import bus
from anytimefusion.messages import TracksMsg, keys
from svc_helpers import Launcher, make_recording

pytestmark = pytest.mark.integration


def _tracks(samples: list[zenoh.Sample], instance: str) -> list[TracksMsg]:
    out = []
    for s in samples:
        msg = bus.decode_sample(s, TracksMsg)
        if msg.source.endswith("/" + instance):
            out.append(msg)
    return out


def _confirmed(msg: TracksMsg) -> set[int]:
    return {t.track_id for t in msg.tracks if t.status == "confirmed"}


def test_kill_9_fusion_restart_keeps_confirmed_track_ids(
    launcher: Launcher,
    client: zenoh.Session,
    root: str,
    tmp_path: Path,
    tmp_path_factory: pytest.TempPathFactory,
    watch,
) -> None:
    # 60 scans: the first 20 of set1 hold no track confirmed early enough to kill fusion after
    recording = make_recording(tmp_path_factory.mktemp("rec") / "set1-60", "set1", 60)
    tracks = watch(keys.tracks(root))
    env = {"AF_FUSION_STATE_EVERY": "1", "AF_FUSION_STATE_MAX_AGE_SCANS": "100"}
    launcher.start("store", env={"AF_STORE_DB": str(tmp_path / "s.sqlite")})
    first = launcher.start("fusion", instance="fusion-a", env=env)
    launcher.start("ingest", "--recording", str(recording), "--speed", "4", wait=False)

    def confirmed_before(samples: list[zenoh.Sample]) -> bool:
        return any(_confirmed(m) for m in _tracks(samples, "fusion-a")[4:])

    tracks.wait(confirmed_before, 60, "confirmed tracks from the first fusion")
    first.kill()  # the state of the scans before is in the store (a put every scan)
    before = _tracks(list(tracks.samples), "fusion-a")
    ids_before = _confirmed(before[-1]) or set().union(*(_confirmed(m) for m in before[-3:]))
    assert ids_before
    second = launcher.start("fusion", instance="fusion-b", env=env)
    after = tracks.wait(lambda s: len(_tracks(s, "fusion-b")) >= 2, 60, "the new fusion's tracks")
    new = _tracks(after, "fusion-b")
    ids_after = {t.track_id for m in new[:2] for t in m.tracks}
    kept = ids_before & {t.track_id for m in new[:2] for t in m.tracks if t.status == "confirmed"}
    assert kept, (ids_before, ids_after)
    assert "tracker restored" in second.log()  # not IDs that happen to restart alike
    # no ID of the old tracks is given to a new one: numbering continues
    next_before = max(t.track_id for m in before for t in m.tracks)
    fresh = ids_after - {t.track_id for m in before for t in m.tracks}
    assert all(i > next_before for i in fresh), (fresh, next_before)
