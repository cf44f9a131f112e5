"""The store: a Zenoh storage for ``<root>/calib/**``, ``<root>/chart/**`` and
``<root>/state/**`` over SQLite.

Puts arrive through an advanced subscriber (history + recovery, so values cached by advanced
publishers while the store was down are fetched when it comes back) and through the ack path,
a key space of its own (a query ``<root>/store/ack/<rest of key>?ack=<timestamp>`` carrying the
payload, answered after the commit; an ACL can allow it to writers only). Queries on the stored
keys are answered from the database; see the README for the selector parameters.

A calibration value is kept only when it decodes, is plausible for its camera
(``anytimefusion.io.calibration``; the camera's configuration comes from ``<root>/sensors``) and
its version follows the newest kept for its key and fingerprint; a calibration event
(``CalibEventMsg``) only when it decodes. The history is thinned by
the retention policy (``db.Retention``) every ``prune_every_s``.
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
from anytimefusion.io.calibration import CalibMsg, check_calibration
from anytimefusion.io.messages import (
    AzimuthModelMsg,
    CalibStateMsg,
    ChartMsg,
    IpmParamsMsg,
    SensorConfigMsg,
    codec,
    convert,
    keys,
)
from anytimefusion.io.messages.models import CalibEventMsg
from anytimefusion.method.calibration import sensor_fingerprints
from anytimefusion.method.calibration.plausibility import version_follows
from anytimefusion.method.frames import SensorConfig
from anytimefusion.runtime.durable import ACK_PARAM
from anytimefusion.runtime.service import Service
from anytimefusion.runtime.settings import CommonSettings, service_config
from pydantic import Field

from services.store.db import MAX_NTP64, Retention, Row, StoreDb, ntp64_from_ns, ntp64_of

log = logging.getLogger(__name__)

_NOW = re.compile(r"^now\((?:([+-]?\d+(?:\.\d+)?)(ms|s|m|h|d)?)?\)$")
_UNIT_S = {"ms": 1e-3, "s": 1.0, "m": 60.0, "h": 3600.0, "d": 86400.0, None: 1.0}
#: the message a value under each kind of key must decode as
_MODELS: dict[str, type[Any]] = {
    "azimuth": AzimuthModelMsg,
    "ipm": IpmParamsMsg,
    "state": CalibStateMsg,
    "event": CalibEventMsg,
    "chart": ChartMsg,
}


class StoreSettings(CommonSettings):
    model_config = service_config("store")

    db: Path = Field(Path("data/store.sqlite"), description="SQLite database file")
    keep_all_s: float = Field(
        86_400.0, ge=0.0, description="history: every version younger than this is kept, s"
    )
    hourly_s: float = Field(
        30 * 86_400.0,
        ge=0.0,
        description="history: older versions are thinned to the last of each hour up to this "
        "age and to the last of each day beyond, s",
    )
    prune_every_s: float = Field(600.0, gt=0.0, description="thin the history this often, s")


def parse_time_bound(text: str, now_ns: int, empty: int) -> int:
    """One bound of a time selector as NTP64: RFC 3339, ns integer, or ``now(-5m)``;
    ``empty`` when ``text`` is blank."""
    text = text.strip()
    if not text:
        return empty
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


def select(db: StoreDb, key: str, params: zenoh.Parameters, now_ns: int) -> list[Row]:
    """The rows a query asks for on one concrete key (see the README's selector table)."""
    version, at, time_range = params.get("version"), params.get("at"), params.get("_time")
    fp = params.get(keys.FINGERPRINT_PARAM)
    if version is not None:
        try:
            row = db.version(key, int(version), fp)
        except ValueError as exc:
            raise InvalidInput(f"version={version!r} is not an integer") from exc
    elif at is not None:
        row = db.latest(key, parse_time_bound(at, now_ns, MAX_NTP64), fp)
    elif time_range is not None:
        text = time_range.strip()
        lo = hi = text  # a lone time t means [t..t]
        if text.startswith("[") and text.endswith("]"):
            if ".." not in text:
                raise InvalidInput(f"_time range {text!r} must look like [start..end]")
            lo, hi = text[1:-1].split("..", 1)
        return db.history(
            key, parse_time_bound(lo, now_ns, 0), parse_time_bound(hi, now_ns, MAX_NTP64), fp
        )
    elif params.get("history") == "all":
        return db.history(key, fingerprint=fp)
    else:
        row = db.latest(key, fingerprint=fp)
    return [row] if row else []


def _timestamp(row: Row) -> zenoh.Timestamp | None:
    try:
        _, zid = row.ts.split("/", 1)
        secs, rem = divmod(row.stamp_ns, 1_000_000_000)
        return zenoh.Timestamp(zenoh.NTP64(secs, rem), zenoh.TimestampId(bytes.fromhex(zid)))
    except (ValueError, zenoh.ZError):
        return None


def validate_value(root: str, key: str, payload: bytes, limits: Any) -> Any:
    """Reject values that do not decode as the message their key carries (so a garbage put
    can never become the latest calibration); returns the decoded message. Keys the codec
    does not know pass unchecked (``None``)."""
    if key == keys.tracker_state(root):  # MessagePack {"stamp_ns": int, "state": {...}}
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
        return None
    try:
        kind, camera = "chart", ""
        if key != keys.chart(root):
            camera, kind = keys.parse_calib(root, key)
    except InvalidInput:
        return None
    msg = codec.decode(payload, _MODELS[kind], limits)
    if kind != "chart" and msg.camera != camera:
        raise InvalidInput(f"a value for camera {msg.camera!r} on the key of {camera!r}")
    return msg


class StoreService(Service):
    name = "store"
    poll_s = 0.1

    def __init__(self, settings: StoreSettings, session: zenoh.Session) -> None:
        super().__init__(settings, session)
        self.cfg = settings
        self.db = StoreDb(settings.db)
        self.retention = Retention(settings.keep_all_s, settings.hourly_s)
        self.sensors: SensorConfig | None = None
        self.fingerprints: dict[str, str] = {}
        self._last_prune = 0.0
        self.stats.extra["versions"] = self.db.count()
        self.stats.extra["queries"] = 0
        self.stats.extra["pruned"] = 0
        self.stats.extra["calib_rejected"] = 0
        self.stats.extra["stale"] = 0

    def start(self) -> None:
        exprs = [keys.calib_all(self.root), keys.chart_all(self.root), keys.state_all(self.root)]
        # the ack path and queries first: they are waited for
        self.inbox.channel("query", "fifo", 100_000)
        on_query = self.inbox.callback("query")
        # the cameras' configuration first: calibration values are checked against it
        self.subscribe(keys.sensors(self.root), "sensors", "fifo", 100, advanced=True)
        for expr in exprs:
            self.subscribe(expr, "put", "fifo", 100_000, advanced=True)
            self.keep(self.session.declare_queryable(expr, on_query, complete=True))
        ack_all = keys.store_ack_all(self.root)
        self.keep(self.session.declare_queryable(ack_all, on_query, complete=True))
        log.info("store on %s serving %s (%d versions)", self.cfg.db, exprs, self.db.count())

    def handle(self, channel: str, item: Any) -> None:
        if channel == "sensors":
            msg = codec.decode(item.payload.to_bytes(), SensorConfigMsg, self.cfg.limits())
            self.sensors = convert.sensor_config_from_msg(msg)
            self.fingerprints = sensor_fingerprints(self.sensors)
        elif channel == "put":
            self._on_put(item)
        else:
            with item:
                self._on_query(item)

    def _check(self, key: str, payload: bytes) -> Any:
        if len(payload) > self.cfg.max_payload_bytes:
            raise SchemaError(f"payload of {len(payload)} bytes over {self.cfg.max_payload_bytes}")
        if not payload:
            raise SchemaError("empty payload")
        return validate_value(self.root, key, payload, self.cfg.limits())

    def _check_calibration(self, key: str, msg: CalibMsg) -> bool:
        """Plausible for its camera (when the store knows it under that fingerprint) and a
        version that follows the newest kept for the key and fingerprint (``False``: a late
        copy of an older version, not kept)."""
        camera = None
        if self.sensors is not None and self.fingerprints.get(msg.camera) == msg.fingerprint:
            camera = self.sensors.camera(msg.camera)
        try:
            check_calibration(msg, camera)
            return version_follows(
                msg.version, msg.stamp_ns, self.db.last_calibration(key, msg.fingerprint)
            )
        except InvalidInput as exc:
            self.stats.extra["calib_rejected"] += 1
            raise InvalidInput(f"{key}: not kept: {exc}") from exc

    def _persist(self, key: str, ts: str, payload: bytes, encoding: str) -> int | None:
        """Check and keep one value (idempotent on ``(key, ts)``: a value already kept is not
        checked again); returns its version (``None``: a late copy of a calibration older
        than the one kept, not kept)."""
        known = self.db.find(key, ts)
        if known is not None:
            return known
        msg = self._check(key, payload)
        calib: dict[str, Any] = {}
        if isinstance(msg, AzimuthModelMsg | IpmParamsMsg | CalibStateMsg):
            if not self._check_calibration(key, msg):
                self.stats.extra["stale"] += 1
                log.debug("%s: version %d is older than the kept one: not kept", key, msg.version)
                return None
            calib = dict(
                fingerprint=msg.fingerprint, msg_version=msg.version, msg_stamp_ns=msg.stamp_ns
            )
        elif isinstance(msg, CalibEventMsg):
            calib = dict(fingerprint=msg.fingerprint)  # history: no version order to keep
        t0 = time.perf_counter()
        version, new = self.db.insert(key, ts, payload, encoding, **calib)
        if new:
            self.stats.out += 1
            self.stats.extra["versions"] += 1
            self.stats.latency((time.perf_counter() - t0) * 1e3)
        return version

    def _on_put(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if sample.kind != zenoh.SampleKind.PUT:
            raise InvalidInput(f"{key}: deletes are not kept (history is append-only)")
        if sample.timestamp is None:
            raise InvalidInput(f"{key}: put without a Zenoh timestamp (enable timestamping)")
        self._persist(key, str(sample.timestamp), sample.payload.to_bytes(), str(sample.encoding))

    def _on_query(self, query: zenoh.Query) -> None:
        key = str(query.key_expr)
        ack = query.parameters.get(ACK_PARAM)
        try:
            if key.startswith(f"{self.root}/store/ack/"):
                payload = query.payload.to_bytes() if query.payload is not None else b""
                try:
                    if ack is None:
                        raise InvalidInput(f"{key}: ack query without ?{ACK_PARAM}=<timestamp>")
                    target = keys.parse_store_ack(self.root, key)
                    ntp64_of(ack)
                    version = self._persist(target, ack, payload, "")
                    if version is None:
                        raise InvalidInput("a newer version of the key is kept already")
                except (ValueError, InvalidInput) as exc:
                    raise InvalidInput(f"{key}: ack put rejected: {exc}") from exc
                query.reply(key, msgpack.packb({"version": version, "ts": ack}))
                return
            if ack is not None or query.payload is not None:
                # writes come only through the ack path (its own key space, so the ACL can tell)
                raise InvalidInput(
                    f"{key}: a query on a stored key is a read; acknowledged puts go to "
                    f"{self.root}/store/ack/..."
                )
            self.stats.extra["queries"] += 1
            now_ns = time.time_ns()
            for stored in self.db.keys():
                if query.key_expr.intersects(stored):
                    for row in select(self.db, stored, query.parameters, now_ns):
                        query.reply(
                            row.key,
                            row.payload,
                            timestamp=_timestamp(row),
                            attachment=msgpack.packb({"version": row.version, "ts": row.ts}),
                        )
        except InvalidInput as exc:
            query.reply_err(str(exc).encode())
            raise

    def tick(self) -> None:
        now = time.monotonic()
        if self._last_prune and now - self._last_prune < self.cfg.prune_every_s:
            return
        self._last_prune = now
        deleted = self.db.prune(time.time_ns(), self.retention)
        if deleted:
            self.stats.extra["pruned"] += deleted
            self.stats.extra["versions"] = self.db.count()
            log.info("history thinned: %d versions deleted, %d kept", deleted, self.db.count())

    def close(self) -> None:
        self.db.close()
