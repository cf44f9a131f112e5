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
#: columns added since the first schema: a calibration's camera fingerprint ('' for values
#: that have none, and for rows written before), and the message's own version and stamp
_ADDED = {
    "fingerprint": "TEXT NOT NULL DEFAULT ''",
    "msg_version": "INTEGER",
    "msg_stamp_ns": "INTEGER",
}
_INDEXES = "CREATE INDEX IF NOT EXISTS versions_by_fp ON versions (key, fingerprint, ntp64);"

#: the WAL file is cut back to this size after a checkpoint, bytes
JOURNAL_SIZE_LIMIT = 4 << 20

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


def ntp64_from_ns(ns: int) -> int:
    """Nanoseconds since the epoch to NTP64."""
    secs, rem = divmod(ns, 1_000_000_000)
    return (secs << 32) | ((rem << 32) // 1_000_000_000)


def ns_of_ntp64(ntp64: int) -> int:
    """NTP64 (32.32 fixed point seconds) to nanoseconds since the epoch."""
    return (ntp64 >> 32) * 1_000_000_000 + (((ntp64 & 0xFFFFFFFF) * 1_000_000_000) >> 32)


@dataclass(frozen=True)
class Retention:
    """Which rows of the history are kept (the rest is deleted by :meth:`StoreDb.prune`).

    Per key and fingerprint: every row younger than ``keep_all_s``; of older ones, the last
    row of each clock hour up to ``hourly_s`` of age, and the last row of each day (UTC)
    beyond. The last row of an hour is the version that was active at its end, so every
    version that was active at the turn of an hour (of a day, past ``hourly_s``) stays, and so
    does the newest row of each key and fingerprint, however old.
    """

    keep_all_s: float = 86_400.0
    hourly_s: float = 30 * 86_400.0


_HOUR_NTP64 = 3600 << 32
_DAY_NTP64 = 86_400 << 32
_PRUNE = """
DELETE FROM versions WHERE rowid IN (
    SELECT rid FROM (
        SELECT rowid AS rid, ROW_NUMBER() OVER (
            PARTITION BY key, fingerprint,
                CASE WHEN ntp64 >= :hourly_from THEN ntp64 / :hour ELSE -1 - ntp64 / :day END
            ORDER BY ntp64 DESC, ts DESC
        ) AS rank
        FROM versions WHERE ntp64 < :all_from
    ) WHERE rank > 1
)
"""


class StoreDb:
    """Versions per key; ``insert`` is idempotent on ``(key, timestamp)``."""

    def __init__(self, path: Path | str, synchronous: str = "FULL") -> None:
        """Open (or create) the database; ``synchronous="FULL"``: a committed row survives a
        power loss (the service), ``"OFF"`` for bulk work that can be redone."""
        if synchronous not in ("FULL", "NORMAL", "OFF"):
            raise ValueError(f"synchronous must be FULL, NORMAL or OFF, not {synchronous!r}")
        path = Path(path)
        if str(path) != ":memory:":
            path.parent.mkdir(parents=True, exist_ok=True)
        self._conn = sqlite3.connect(str(path), isolation_level=None, check_same_thread=False)
        # freed pages go back to the file system on prune (set before the first table; an
        # older file is rewritten once by VACUUM to take it)
        self._conn.execute("PRAGMA auto_vacuum=INCREMENTAL")
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute(f"PRAGMA synchronous={synchronous}")
        self._conn.execute(f"PRAGMA journal_size_limit={JOURNAL_SIZE_LIMIT}")
        self._conn.executescript(_SCHEMA)
        have = {r[1] for r in self._conn.execute("PRAGMA table_info(versions)")}
        for column, decl in _ADDED.items():
            if column not in have:
                self._conn.execute(f"ALTER TABLE versions ADD COLUMN {column} {decl}")
        self._conn.executescript(_INDEXES)
        if self._conn.execute("PRAGMA auto_vacuum").fetchone()[0] != 2:
            self._conn.execute("VACUUM")

    def close(self) -> None:
        self._conn.close()

    def find(self, key: str, ts: str) -> int | None:
        """The version stored for ``(key, timestamp)``, if any."""
        row = self._conn.execute(
            "SELECT version FROM versions WHERE key = ? AND ts = ?", (key, ts)
        ).fetchone()
        return int(row[0]) if row is not None else None

    def insert(
        self,
        key: str,
        ts: str,
        payload: bytes,
        encoding: str = "",
        *,
        fingerprint: str = "",
        msg_version: int | None = None,
        msg_stamp_ns: int | None = None,
    ) -> tuple[int, bool]:
        """Persist one version (with the calibration's fingerprint and its message's version
        and stamp, where it has them); returns ``(version, new)``. Committed when it returns."""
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
                " payload, fingerprint, msg_version, msg_stamp_ns)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    key,
                    version,
                    ntp64,
                    ts,
                    ns_of_ntp64(ntp64),
                    time.time_ns(),
                    encoding,
                    payload,
                    fingerprint,
                    msg_version,
                    msg_stamp_ns,
                ),
            )
            cur.execute("COMMIT")
        except BaseException:
            cur.execute("ROLLBACK")
            raise
        return version, True

    def keys(self) -> list[str]:
        return [r[0] for r in self._conn.execute("SELECT DISTINCT key FROM versions ORDER BY key")]

    def _rows(self, where: str, args: tuple[object, ...], fingerprint: str | None) -> list[Row]:
        sql = "SELECT key, version, ntp64, ts, stamp_ns, payload, encoding FROM versions WHERE "
        if fingerprint is not None:
            sql, args = sql + "fingerprint = ? AND ", (fingerprint, *args)
        return [Row(*r) for r in self._conn.execute(sql + where, args)]

    def latest(
        self, key: str, at_ntp64: int = MAX_NTP64, fingerprint: str | None = None
    ) -> Row | None:
        """The newest version by Zenoh timestamp (at or before ``at_ntp64``; of
        ``fingerprint`` only, if given)."""
        rows = self._rows(
            "key = ? AND ntp64 <= ? ORDER BY ntp64 DESC, ts DESC LIMIT 1",
            (key, at_ntp64),
            fingerprint,
        )
        return rows[0] if rows else None

    def version(self, key: str, version: int, fingerprint: str | None = None) -> Row | None:
        rows = self._rows("key = ? AND version = ?", (key, version), fingerprint)
        return rows[0] if rows else None

    def history(
        self, key: str, start: int = 0, end: int = MAX_NTP64, fingerprint: str | None = None
    ) -> list[Row]:
        """Every version in ``[start, end]`` (NTP64 bounds), oldest first."""
        return self._rows(
            "key = ? AND ntp64 >= ? AND ntp64 <= ? ORDER BY ntp64, ts",
            (key, start, end),
            fingerprint,
        )

    def last_calibration(self, key: str, fingerprint: str) -> tuple[int, int] | None:
        """``(msg_version, msg_stamp_ns)`` of the newest row of ``key`` learned on
        ``fingerprint`` (``None``: none)."""
        row = self._conn.execute(
            "SELECT msg_version, msg_stamp_ns FROM versions WHERE key = ? AND fingerprint = ?"
            " AND msg_version IS NOT NULL ORDER BY ntp64 DESC, ts DESC LIMIT 1",
            (key, fingerprint),
        ).fetchone()
        return (int(row[0]), int(row[1])) if row is not None else None

    def prune(self, now_ns: int, retention: Retention) -> int:
        """Delete what ``retention`` does not keep (ages relative to ``now_ns``), give the
        freed pages back to the file system and cut the WAL back; returns the rows deleted."""
        now = ntp64_from_ns(now_ns)
        params = {
            "all_from": now - int(retention.keep_all_s * (1 << 32)),
            "hourly_from": now - int(retention.hourly_s * (1 << 32)),
            "hour": _HOUR_NTP64,
            "day": _DAY_NTP64,
        }
        deleted = self._conn.execute(_PRUNE, params).rowcount
        if deleted:
            self._conn.executescript("PRAGMA incremental_vacuum;")  # execute(): one page a call
            self._conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        return int(deleted)

    def count(self) -> int:
        (n,) = self._conn.execute("SELECT COUNT(*) FROM versions").fetchone()
        return int(n)
