"""The store: persisted puts, history selectors, and kill -9 at random moments."""

from __future__ import annotations

import random
import threading
import time
from pathlib import Path

import msgpack
import pytest
import zenoh
from anytimefusion.io.messages import keys
from anytimefusion.runtime.durable import durable_put
from anytimefusion.runtime.pubsub import get_samples
from svc_helpers import Launcher, wait_until
from svc_payloads import azimuth_payload

pytestmark = pytest.mark.integration

KILLS = 5  # each lands at a random moment of a burst of acknowledged puts


def _payload(cam: str, n: int) -> bytes:
    return azimuth_payload(cam, n)


def _history(client: zenoh.Session, selector: str) -> list[tuple[str, bytes, dict]]:
    out = []
    for s in get_samples(client, selector, timeout_s=5.0):
        att = msgpack.unpackb(s.attachment.to_bytes()) if s.attachment else {}
        out.append((str(s.key_expr), s.payload.to_bytes(), att))
    return out


def test_store_persists_serves_history_and_restarts(
    launcher: Launcher, client: zenoh.Session, root: str, tmp_path: Path
) -> None:
    db = tmp_path / "store.sqlite"
    store = launcher.start("store", env={"AF_STORE_DB": str(db)})
    key = keys.calib_azimuth(root, "cam0")
    versions = [durable_put(client, key, _payload("cam0", i)) for i in range(3)]
    assert versions == [1, 2, 3]

    latest = _history(client, key)
    assert [p for _, p, _ in latest] == [_payload("cam0", 2)]
    everything = _history(client, f"{key}?history=all")
    assert [a["version"] for _, _, a in everything] == [1, 2, 3]
    assert [p for _, p, _ in _history(client, f"{key}?version=2")] == [_payload("cam0", 1)]
    assert len(_history(client, f"{key}?_time=[..now()]")) == 3
    assert _history(client, f"{key}?_time=[now(-1h)..now(-30m)]") == []
    assert _history(client, f"{keys.calib_all(root)}") == latest

    # no publisher alive: a restarted store serves what it persisted
    store.kill()
    launcher.start("store", env={"AF_STORE_DB": str(db)})
    assert [p for _, p, _ in _history(client, key)] == [_payload("cam0", 2)]


def test_store_kill9_loses_no_acknowledged_version(
    launcher: Launcher, client: zenoh.Session, root: str, tmp_path: Path
) -> None:
    db = tmp_path / "store.sqlite"
    env = {"AF_STORE_DB": str(db)}
    store = launcher.start("store", env=env)
    cams = ["cam0", "cam1"]
    acked: dict[str, list[tuple[int, bytes]]] = {c: [] for c in cams}
    lock = threading.Lock()
    stop = threading.Event()
    attempts = [0]

    def publish() -> None:
        n = 0
        while not stop.is_set():
            cam = cams[n % 2]
            body = _payload(cam, n)
            attempts[0] += 1
            if durable_put(client, keys.calib_azimuth(root, cam), body, timeout_s=0.5):
                with lock:
                    acked[cam].append((n, body))
            n += 1

    def n_acked() -> int:
        with lock:
            return sum(len(v) for v in acked.values())

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    rng = random.Random(7)
    kills = 0
    try:
        for _ in range(KILLS):
            target = n_acked() + rng.randint(1, 8)
            wait_until(lambda t=target: n_acked() >= t, 30.0, "acks before a kill")  # type: ignore[misc]
            time.sleep(rng.uniform(0.0, 0.02))  # land anywhere inside a put burst
            store.kill()
            kills += 1
            store = launcher.start("store", env=env)
        target = n_acked() + 5
        wait_until(lambda: n_acked() >= target, 30.0, "acks after the last restart")
    finally:
        stop.set()
        thread.join(5)
    last = attempts[0] + 1  # a version after every one tried
    final = {c: _payload(c, last) for c in cams}
    for cam in cams:
        assert durable_put(client, keys.calib_azimuth(root, cam), final[cam])
        acked[cam].append((last, final[cam]))
    assert kills == KILLS
    for cam in cams:
        key = keys.calib_azimuth(root, cam)
        stored = {p for _, p, _ in _history(client, f"{key}?history=all")}
        lost = [n for n, body in acked[cam] if body not in stored]
        assert lost == [], f"{cam}: acknowledged versions lost: {lost}"
        latest = _history(client, key)
        assert [p for _, p, _ in latest] == [acked[cam][-1][1]]
    print(f"kills={kills} acked={n_acked()} attempts={attempts[0]}")
