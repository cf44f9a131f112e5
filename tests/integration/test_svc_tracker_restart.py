"""Track IDs survive a fusion restart: the tracker state goes through the store
(``<root>/state/fusion/tracker``) and a new fusion process continues from it.

The replay is paused (SIGSTOP) around the restart: fusion is killed once the store holds the
state of its last scan, and the new process gets frames however long it takes to start."""

from __future__ import annotations

import signal
from pathlib import Path

import msgpack
import pytest
import zenoh
from anytimefusion.io.messages import TracksMsg, keys
from anytimefusion.runtime.pubsub import decode_sample, get_samples
from svc_helpers import Launcher, make_recording, wait_until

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


def _stored_stamp(client: zenoh.Session, root: str) -> int | None:
    for s in get_samples(client, keys.tracker_state(root), 5.0):
        return int(msgpack.unpackb(s.payload.to_bytes(), raw=False)["stamp_ns"])
    return None


def test_kill_9_fusion_restart_keeps_confirmed_track_ids(
    launcher: Launcher,
    client: zenoh.Session,
    root: str,
    tmp_path: Path,
    tmp_path_factory: pytest.TempPathFactory,
    watch,
) -> None:
    # 40 scans of set1: fusion alone (no calibration) has confirmed tracks well before the
    # end, and a few scans are left for the new fusion
    recording = make_recording(tmp_path_factory.mktemp("rec") / "set1-40", "set1", 40)
    tracks = watch(keys.tracks(root))
    env = {"AF_FUSION_STATE_EVERY": "1", "AF_FUSION_STATE_MAX_AGE_SCANS": "100"}
    launcher.start("store", env={"AF_STORE_DB": str(tmp_path / "s.sqlite")})
    first = launcher.start("fusion", instance="fusion-a", env=env)
    ingest = launcher.start("ingest", "--recording", str(recording), "--speed", "8", wait=False)

    def confirmed_now(samples: list[zenoh.Sample]) -> bool:
        msgs = _tracks(samples, "fusion-a")
        return bool(msgs and _confirmed(msgs[-1]))

    tracks.wait(confirmed_now, 90, "a confirmed track from the first fusion")
    ingest.popen.send_signal(signal.SIGSTOP)

    def stored_last() -> bool:
        last = _tracks(list(tracks.samples), "fusion-a")[-1]
        return _stored_stamp(client, root) == last.stamp_ns

    # the state is a plain put after each scan's tracks: wait for the store to have the last
    wait_until(stored_last, 60, "the store to hold the state of fusion's last scan", step=0.1)
    first.kill()
    stored = _stored_stamp(client, root)
    before = _tracks(list(tracks.samples), "fusion-a")
    ids_before = _confirmed(next(m for m in before if m.stamp_ns == stored))
    assert ids_before
    second = launcher.start("fusion", instance="fusion-b", env=env, timeout=60)
    ingest.popen.send_signal(signal.SIGCONT)
    after = tracks.wait(lambda s: len(_tracks(s, "fusion-b")) >= 2, 90, "the new fusion's tracks")
    new = _tracks(after, "fusion-b")
    ids_after = {t.track_id for m in new[:2] for t in m.tracks}
    # still confirmed under the same ID: "confirmed" when a sensor saw it in that scan,
    # "coasting" when not (a frame in flight at the kill is lost: the object may be missed in
    # the first scans after); a track that lost its confirmation would be "tentative"
    held = {t.track_id for m in new[:2] for t in m.tracks if t.status in ("confirmed", "coasting")}
    kept = ids_before & held
    assert kept, (ids_before, [(t.track_id, t.status) for m in new[:2] for t in m.tracks])
    assert "tracker restored" in second.log()  # not IDs that happen to restart alike
    # no ID of the old tracks is given to a new one: numbering continues
    next_before = max(t.track_id for m in before for t in m.tracks)
    fresh = ids_after - {t.track_id for m in before for t in m.tracks}
    assert all(i > next_before for i in fresh), (fresh, next_before)
