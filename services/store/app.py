"""The store: a Zenoh storage for ``<root>/calib/**``, ``<root>/chart/**`` and
``<root>/state/**`` over SQLite.

Puts arrive through an advanced subscriber (history + recovery, so values cached by advanced
publishers while the store was down are fetched when it comes back) and through the ack path,
a key space of its own (a query ``<root>/store/ack/<rest of key>?ack=<timestamp>`` carrying the
payload, answered after the commit; an ACL can allow it to writers only). Queries on the stored
keys are answered from the database; see the README for the selector parameters.
"""

from __future__ import annotations

import logging
import re
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import msgpack
import zenoh
from anytimefusion.errors import InvalidInput, SchemaError
from anytimefusion.io.messages import codec, keys
from anytimefusion.runtime.durable import ACK_PARAM
from anytimefusion.runtime.pubsub import advanced_subscriber
from anytimefusion.runtime.service import Service
from anytimefusion.runtime.settings import CommonSettings, service_config
from pydantic import Field

from services.store.db import Row, StoreDb, ntp64_of

log = logging.getLogger(__name__)

_NOW = re.compile(r"^now\((?:([+-]?\d+(?:\.\d+)?)(ms|s|m|h|d)?)?\)$")
_UNIT_S = {"ms": 1e-3, "s": 1.0, "m": 60.0, "h": 3600.0, "d": 86400.0, None: 1.0}


class StoreSettings(CommonSettings):
    model_config = service_config("store")

    db: Path = Field(Path("data/store.sqlite"), description="SQLite database file")
    # max_payload_bytes and the other input limits: common settings (AF_MAX_PAYLOAD_BYTES,
    # overridden by AF_STORE_MAX_PAYLOAD_BYTES)


def ntp64_from_ns(ns: int) -> int:
    secs, rem = divmod(ns, 1_000_000_000)
    return (secs << 32) | ((rem << 32) // 1_000_000_000)


def parse_time_bound(text: str, now_ns: int) -> int | None:
    """One bound of a ``_time=[a..b]`` range as NTP64: RFC3339, ns integer, or ``now(-5m)``."""
    text = text.strip()
    if not text:
        return None
    m = _NOW.match(text)
    if m:
        offset_s = float(m.group(1) or 0.0) * _UNIT_S[m.group(2)]
        return ntp64_from_ns(now_ns + int(offset_s * 1e9))
    if text.isdigit():
        return ntp64_from_ns(int(text))
    try:
        dt = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError as exc:
        raise InvalidInput(f"bad time bound {text!r}: {exc}") from exc
    if dt.tzinfo is None:
        raise InvalidInput(f"time bound {text!r} needs a time zone (e.g. Z)")
    return ntp64_from_ns(int(dt.timestamp() * 1e9))


def parse_time_range(text: str, now_ns: int) -> tuple[int | None, int | None]:
    """``[a..b]`` (either side may be empty) to NTP64 bounds; a lone ``t`` means ``[t..t]``."""
    text = text.strip()
    if text.startswith("[") and text.endswith("]"):
        inner = text[1:-1]
        if ".." not in inner:
            raise InvalidInput(f"_time range {text!r} must look like [start..end]")
        lo, hi = inner.split("..", 1)
        return parse_time_bound(lo, now_ns), parse_time_bound(hi, now_ns)
    t = parse_time_bound(text, now_ns)
    return t, t


def select(db: StoreDb, key: str, params: zenoh.Parameters, now_ns: int) -> list[Row]:
    """The rows a query asks for on one concrete key (see the README's selector table)."""
    version = params.get("version")
    if version is not None:
        try:
            n = int(version)
        except ValueError as exc:
            raise InvalidInput(f"version={version!r} is not an integer") from exc
        row = db.version(key, n)
        return [row] if row else []
    at = params.get("at")
    if at is not None:
        row = db.latest(key, parse_time_bound(at, now_ns))
        return [row] if row else []
    time_range = params.get("_time")
    if time_range is not None:
        lo, hi = parse_time_range(time_range, now_ns)
        return db.history(key, lo, hi)
    if params.get("history") == "all":
        return db.history(key)
    row = db.latest(key)
    return [row] if row else []


def _timestamp(row: Row) -> zenoh.Timestamp | None:
    try:
        _, zid = row.ts.split("/", 1)
        secs, rem = divmod(row.stamp_ns, 1_000_000_000)
        return zenoh.Timestamp(zenoh.NTP64(secs, rem), zenoh.TimestampId(bytes.fromhex(zid)))
    except (ValueError, zenoh.ZError):
        return None


class StoreService(Service):
    name = "store"
    poll_s = 0.1

    def __init__(self, settings: StoreSettings, session: zenoh.Session) -> None:
        super().__init__(settings, session)
        self.cfg = settings
        self.db = StoreDb(settings.db)
        self.stats.extra["versions"] = self.db.count()
        self.stats.extra["queries"] = 0

    def start(self) -> None:
        exprs = [keys.calib_all(self.root), keys.chart_all(self.root), keys.state_all(self.root)]
        # the ack path and queries first: they are waited for
        self.inbox.channel("query", "fifo", 100_000)
        self.inbox.channel("put", "fifo", 100_000)
        for expr in exprs:
            self.keep(advanced_subscriber(self.session, expr, self.inbox.callback("put")))
            self.keep(
                self.session.declare_queryable(expr, self.inbox.callback("query"), complete=True)
            )
        self.keep(
            self.session.declare_queryable(
                keys.store_ack_all(self.root), self.inbox.callback("query"), complete=True
            )
        )
        log.info("store on %s serving %s (%d versions)", self.cfg.db, exprs, self.db.count())

    def handle(self, channel: str, item: Any) -> None:
        if channel == "put":
            self._on_put(item)
        else:
            with item:
                self._on_query(item)

    def _check(self, key: str, payload: bytes) -> None:
        if len(payload) > self.cfg.max_payload_bytes:
            raise SchemaError(f"payload of {len(payload)} bytes over {self.cfg.max_payload_bytes}")
        if not payload:
            raise SchemaError("empty payload")
        validate_value(self.root, key, payload, self.cfg.limits())

    def _persist(self, key: str, ts: str, payload: bytes, encoding: str) -> int:
        t0 = time.perf_counter()
        version, new = self.db.insert(key, ts, payload, encoding)
        if new:
            self.stats.out += 1
            self.stats.extra["versions"] = int(self.stats.extra["versions"]) + 1
            self.stats.latency((time.perf_counter() - t0) * 1e3)
        return version

    def _on_put(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if sample.kind != zenoh.SampleKind.PUT:
            raise InvalidInput(f"{key}: deletes are not kept (history is append-only)")
        if sample.timestamp is None:
            raise InvalidInput(f"{key}: put without a Zenoh timestamp (enable timestamping)")
        payload = sample.payload.to_bytes()
        self._check(key, payload)
        self._persist(key, str(sample.timestamp), payload, str(sample.encoding))

    def _on_query(self, query: zenoh.Query) -> None:
        key = str(query.key_expr)
        params = query.parameters
        ack = params.get(ACK_PARAM)
        on_ack_path = key.startswith(f"{self.root}/store/ack/")
        if on_ack_path:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            try:
                if ack is None:
                    raise InvalidInput(f"{key}: ack query without ?{ACK_PARAM}=<timestamp>")
                target = keys.parse_store_ack(self.root, key)
                ntp64_of(ack)
                self._check(target, payload)
            except (ValueError, InvalidInput) as exc:
                query.reply_err(str(exc).encode())
                raise InvalidInput(f"{key}: ack put rejected: {exc}") from exc
            version = self._persist(target, ack, payload, "")
            query.reply(key, msgpack.packb({"version": version, "ts": ack}))
            return
        if ack is not None or query.payload is not None:
            # writes come only through the ack path (its own key space, so the ACL can tell)
            why = f"{key}: a query on a stored key is a read; acknowledged puts go to " + (
                f"{self.root}/store/ack/..."
            )
            query.reply_err(why.encode())
            raise InvalidInput(why)
        self.stats.extra["queries"] = int(self.stats.extra["queries"]) + 1
        now_ns = time.time_ns()
        try:
            for stored in self.db.keys():
                if not query.key_expr.intersects(stored):
                    continue
                for row in select(self.db, stored, params, now_ns):
                    query.reply(
                        row.key,
                        row.payload,
                        timestamp=_timestamp(row),
                        attachment=msgpack.packb({"version": row.version, "ts": row.ts}),
                    )
        except InvalidInput as exc:
            query.reply_err(str(exc).encode())
            raise

    def close(self) -> None:
        self.db.close()


def validate_value(root: str, key: str, payload: bytes, limits: Any = None) -> None:
    """Reject values that do not decode as the message their key carries (so a garbage put
    can never become the latest calibration). Keys the codec does not know pass unchecked."""
    kind: str
    if key == keys.chart(root):
        kind = "chart"
    elif key == keys.tracker_state(root):
        _check_tracker_state(payload)
        return
    else:
        try:
            _, kind = keys.parse_calib(root, key)
        except InvalidInput:
            return
    model = _MODELS.get(kind)
    if model is None:
        return
    codec.decode(payload, getattr(_models(), model), limits or codec.DEFAULT_LIMITS)


def _check_tracker_state(payload: bytes) -> None:
    """The tracker state is MessagePack ``{"stamp_ns": int, "state": {...}}``."""
    try:
        value = msgpack.unpackb(payload, raw=False)
    except Exception as exc:
        raise SchemaError(f"tracker state is not MessagePack: {exc}") from exc
    if not (
        isinstance(value, dict)
        and isinstance(value.get("stamp_ns"), int)
        and isinstance(value.get("state"), dict)
    ):
        raise SchemaError("tracker state must be a map with stamp_ns (int) and state (map)")


_MODELS = {
    "azimuth": "AzimuthModelMsg",
    "ipm": "IpmParamsMsg",
    "state": "CalibStateMsg",
    "chart": "ChartMsg",
}


def _models() -> Any:
    from anytimefusion.io.messages import models

    return models
