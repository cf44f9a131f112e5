"""The store's SQLite database: every version of every key, with its Zenoh timestamp.

WAL journal with ``synchronous=FULL``: a row is on disk (and survives power loss) once
:meth:`StoreDb.insert` returns, which is when the store acknowledges it.
"""

from __future__ import annotations

import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path

_SCHEMA = """
CREATE TABLE IF NOT EXISTS versions (
    key         TEXT    NOT NULL,
    version     INTEGER NOT NULL,
    ntp64       INTEGER NOT NULL,
    ts          TEXT    NOT NULL,
    stamp_ns    INTEGER NOT NULL,
    received_ns INTEGER NOT NULL,
    encoding    TEXT    NOT NULL DEFAULT '',
    payload     BLOB    NOT NULL,
    PRIMARY KEY (key, version),
    UNIQUE (key, ts)
);
CREATE INDEX IF NOT EXISTS versions_by_time ON versions (key, ntp64);
"""


#: the largest NTP64 an SQLite integer holds: an open upper bound
MAX_NTP64 = (1 << 63) - 1


@dataclass(frozen=True)
class Row:
    key: str
    version: int
    ntp64: int
    ts: str
    stamp_ns: int
    payload: bytes
    encoding: str


def ntp64_of(ts: str) -> int:
    """The 64-bit NTP time of a Zenoh timestamp string ``"<ntp64>/<id>"``."""
    head = ts.split("/", 1)[0]
    value = int(head)
    if value < 0 or value >= 1 << 64:
        raise ValueError(f"timestamp out of range: {ts!r}")
    return value


def ns_of_ntp64(ntp64: int) -> int:
    """NTP64 (32.32 fixed point seconds) to nanoseconds since the epoch."""
    return (ntp64 >> 32) * 1_000_000_000 + (((ntp64 & 0xFFFFFFFF) * 1_000_000_000) >> 32)


class StoreDb:
    """Versions per key; ``insert`` is idempotent on ``(key, timestamp)``."""

    def __init__(self, path: Path | str) -> None:
        path = Path(path)
        if str(path) != ":memory:":
            path.parent.mkdir(parents=True, exist_ok=True)
        self._conn = sqlite3.connect(str(path), isolation_level=None, check_same_thread=False)
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA synchronous=FULL")
        self._conn.executescript(_SCHEMA)

    def close(self) -> None:
        self._conn.close()

    def insert(self, key: str, ts: str, payload: bytes, encoding: str = "") -> tuple[int, bool]:
        """Persist one version; returns ``(version, new)``. Committed when it returns."""
        ntp64 = ntp64_of(ts)
        cur = self._conn.cursor()
        cur.execute("BEGIN IMMEDIATE")
        try:
            row = cur.execute(
                "SELECT version FROM versions WHERE key = ? AND ts = ?", (key, ts)
            ).fetchone()
            if row is not None:
                cur.execute("COMMIT")
                return int(row[0]), False
            (last,) = cur.execute(
                "SELECT COALESCE(MAX(version), 0) FROM versions WHERE key = ?", (key,)
            ).fetchone()
            version = int(last) + 1
            cur.execute(
                "INSERT INTO versions (key, version, ntp64, ts, stamp_ns, received_ns, encoding,"
                " payload) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (key, version, ntp64, ts, ns_of_ntp64(ntp64), time.time_ns(), encoding, payload),
            )
            cur.execute("COMMIT")
        except BaseException:
            cur.execute("ROLLBACK")
            raise
        return version, True

    def keys(self) -> list[str]:
        return [r[0] for r in self._conn.execute("SELECT DISTINCT key FROM versions ORDER BY key")]

    def _rows(self, where: str, args: tuple[object, ...]) -> list[Row]:
        sql = "SELECT key, version, ntp64, ts, stamp_ns, payload, encoding FROM versions WHERE "
        return [Row(*r) for r in self._conn.execute(sql + where, args)]

    def latest(self, key: str, at_ntp64: int = MAX_NTP64) -> Row | None:
        """The newest version by Zenoh timestamp (at or before ``at_ntp64``)."""
        rows = self._rows(
            "key = ? AND ntp64 <= ? ORDER BY ntp64 DESC, ts DESC LIMIT 1", (key, at_ntp64)
        )
        return rows[0] if rows else None

    def version(self, key: str, version: int) -> Row | None:
        rows = self._rows("key = ? AND version = ?", (key, version))
        return rows[0] if rows else None

    def history(self, key: str, start: int = 0, end: int = MAX_NTP64) -> list[Row]:
        """Every version in ``[start, end]`` (NTP64 bounds), oldest first."""
        return self._rows(
            "key = ? AND ntp64 >= ? AND ntp64 <= ? ORDER BY ntp64, ts", (key, start, end)
        )

    def count(self) -> int:
        (n,) = self._conn.execute("SELECT COUNT(*) FROM versions").fetchone()
        return int(n)
