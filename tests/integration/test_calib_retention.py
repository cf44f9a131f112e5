"""The store's retention over a simulated month and more: rows and file size stay bounded,
and every version that was active at the turn of an hour (of a day, past the hourly span)
is still there. Rows go in through the database layer with synthetic timestamps."""

from __future__ import annotations

import os
from pathlib import Path

from services.store.db import Retention, StoreDb, ntp64_from_ns, ntp64_of

DAY_NS = 86_400 * 10**9
STEP_NS = 300 * 10**9  # one version per key every 5 minutes
T0_NS = 1_800_000_000 * 10**9
KEYS = ("r/calib/left/ipm", "r/calib/left/state", "r/calib/right/ipm")
PAYLOAD = bytes(range(256)) * 8  # 2 KiB
FP = "0123456789abcdef"


def _size(path: Path) -> int:
    return sum(os.path.getsize(p) for p in path.parent.glob(path.name + "*"))


def _run(db: StoreDb, days: int, retention: Retention, path: Path) -> list[tuple[int, int]]:
    """Insert ``days`` of versions, pruning once a simulated day; ``(rows, bytes)`` after
    each day's prune."""
    out = []
    per_day = DAY_NS // STEP_NS
    for day in range(days):
        for i in range(per_day):
            t = T0_NS + (day * per_day + i) * STEP_NS
            for n, key in enumerate(KEYS):
                ts = f"{ntp64_from_ns(t + n)}/01"
                v = day * per_day + i
                db.insert(key, ts, PAYLOAD, fingerprint=FP, msg_version=v, msg_stamp_ns=t)
        db.prune(T0_NS + (day + 1) * per_day * STEP_NS, retention)
        out.append((db.count(), _size(path)))
    return out


def test_a_month_and_more_stays_bounded(tmp_path: Path) -> None:
    path = tmp_path / "store.sqlite"
    retention = Retention()  # every version of the last day, hourly to 30 days, then daily
    db = StoreDb(path, synchronous="OFF")
    try:
        days = 36
        sizes = _run(db, days, retention, path)
        now_ns = T0_NS + days * DAY_NS
        # per key: a day of 5-minute versions, an hourly one for 29 days, a daily one beyond
        bound = len(KEYS) * (DAY_NS // STEP_NS + 29 * 24 + (days - 30) + 2)
        rows, size = sizes[-1]
        assert rows <= bound, (rows, bound)
        # bounded on disk: after the first month the file grows by the daily rows alone
        month_rows, month_size = sizes[30]
        assert rows - month_rows <= len(KEYS) * (days - 31 + 1)
        assert size <= month_size * 1.05 + 64 * 1024, (size, month_size)
        unpruned = len(KEYS) * days * (DAY_NS // STEP_NS) * len(PAYLOAD)
        assert size < unpruned / 4
        for key in KEYS:
            history = db.history(key)
            stamps = [h.stamp_ns for h in history]
            # the newest version is always kept; each hour of days 2..29 keeps its last one
            assert history[-1].stamp_ns >= now_ns - STEP_NS
            for hours_ago in range(25, 29 * 24):
                end = now_ns - hours_ago * 3600 * 10**9
                active = db.latest(key, ntp64_of(f"{ntp64_from_ns(end - 1)}/01"))
                assert active is not None and end - active.stamp_ns <= STEP_NS + 10**6
            assert stamps == sorted(stamps)
        print(f"rows={rows} (bound {bound}) bytes={size} unpruned≈{unpruned}")
    finally:
        db.close()


def test_the_newest_version_of_each_fingerprint_is_kept(tmp_path: Path) -> None:
    db = StoreDb(tmp_path / "s.sqlite", synchronous="OFF")
    try:
        old = f"{ntp64_from_ns(T0_NS)}/01"
        db.insert("r/calib/left/state", old, b"other camera", fingerprint="f" * 16, msg_version=9)
        for i in range(10):
            ts = f"{ntp64_from_ns(T0_NS + 90 * DAY_NS + i * STEP_NS)}/01"
            db.insert("r/calib/left/state", ts, b"this camera", fingerprint=FP, msg_version=i)
        db.prune(T0_NS + 200 * DAY_NS, Retention())
        assert db.latest("r/calib/left/state", fingerprint="f" * 16) is not None
        assert db.count() == 2  # one per fingerprint: each its day's last
    finally:
        db.close()
