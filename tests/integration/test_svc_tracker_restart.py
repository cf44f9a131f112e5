"""Track IDs survive a fusion restart: the tracker state goes through the store
(``<root>/state/fusion/tracker``) and a new fusion process continues from it."""

from __future__ import annotations

from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.messages import TracksMsg, keys
from anytimefusion.runtime.pubsub import decode_sample
from svc_helpers import Launcher, make_recording

pytestmark = pytest.mark.integration


def _tracks(samples: list[zenoh.Sample], instance: str) -> list[TracksMsg]:
    out = []
    for s in samples:
        msg = decode_sample(s, TracksMsg)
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

    def held_confirmed(msgs: list[TracksMsg]) -> set[int]:
        """Tracks confirmed in each of the last 3 scans. The state goes to the store after
        each scan's tracks (a plain put the store writes when it gets it), so the stored state
        may be a scan or two older than the last tracks seen here: a track confirmed only in
        the newest scan can be restored tentative (the test failed so under load)."""
        last = msgs[-3:]
        return set.intersection(*(_confirmed(m) for m in last)) if len(last) == 3 else set()

    def confirmed_before(samples: list[zenoh.Sample]) -> bool:
        return bool(held_confirmed(_tracks(samples, "fusion-a")[4:]))

    tracks.wait(confirmed_before, 60, "tracks confirmed for 3 scans from the first fusion")
    first.kill()  # the state of the scans before is in the store (a put every scan)
    before = _tracks(list(tracks.samples), "fusion-a")
    # a scan may have come between the wait and the kill
    ids_before = held_confirmed(before) or held_confirmed(before[:-1])
    assert ids_before
    second = launcher.start("fusion", instance="fusion-b", env=env)
    after = tracks.wait(lambda s: len(_tracks(s, "fusion-b")) >= 2, 60, "the new fusion's tracks")
    new = _tracks(after, "fusion-b")
    ids_after = {t.track_id for m in new[:2] for t in m.tracks}
    # still confirmed under the same ID: "confirmed" when a sensor saw it in that scan,
    # "coasting" when not (scans went by while fusion was down: the object may be missed in
    # the first scans after); a track that lost its confirmation would be "tentative"
    held = {t.track_id for m in new[:2] for t in m.tracks if t.status in ("confirmed", "coasting")}
    kept = ids_before & held
    assert kept, (ids_before, [(t.track_id, t.status) for m in new[:2] for t in m.tracks])
    assert "tracker restored" in second.log()  # not IDs that happen to restart alike
    # no ID of the old tracks is given to a new one: numbering continues
    next_before = max(t.track_id for m in before for t in m.tracks)
    fresh = ids_after - {t.track_id for m in before for t in m.tracks}
    assert all(i > next_before for i in fresh), (fresh, next_before)
