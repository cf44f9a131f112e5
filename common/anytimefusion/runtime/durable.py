"""Durable puts: a value put, then acknowledged by the store once it is committed.

The ack path is a query on ``<root>/store/ack/<rest of key>?ack=<zenoh timestamp>`` carrying
the payload: a key space of its own, so an access-control list can let only writers use it.
The store commits the row (idempotent on key and timestamp) and only then replies.
"""

from __future__ import annotations

import contextlib
import logging
from typing import Any

import msgpack
import zenoh

from anytimefusion.errors import AnytimeFusionError
from anytimefusion.io.messages import keys

log = logging.getLogger(__name__)

#: selector parameter of the store's ack path (value: the Zenoh timestamp of the put)
ACK_PARAM = "ack"


def durable_put(
    session: zenoh.Session,
    key: str,
    payload: bytes,
    *,
    publisher: Any | None = None,
    timeout_s: float = 2.0,
) -> int | None:
    """Put ``payload`` on ``key`` (through ``publisher`` if given) with a fresh Zenoh
    timestamp, then wait for the store's acknowledgement (:func:`ack_put`). Returns the stored
    version, or ``None`` when no store acknowledged within ``timeout_s`` (the caller keeps the
    value and retries)."""
    ts = session.new_timestamp()
    if publisher is not None:
        publisher.put(payload, timestamp=ts)
    else:
        session.put(key, payload, timestamp=ts)
    return ack_put(session, key, payload, ts, timeout_s=timeout_s)


def ack_put(
    session: zenoh.Session,
    key: str,
    payload: bytes,
    ts: zenoh.Timestamp,
    *,
    timeout_s: float = 2.0,
) -> int | None:
    """The ack half of :func:`durable_put` (retry it with the same ``ts`` to stay idempotent)."""
    try:
        replies = session.get(
            ack_selector(key, ts),
            payload=payload,
            timeout=timeout_s,
            target=zenoh.QueryTarget.ALL_COMPLETE,
        )
        for reply in replies:
            if reply.ok is None:
                continue
            with contextlib.suppress(ValueError, msgpack.UnpackException):
                info = msgpack.unpackb(reply.ok.payload.to_bytes(), raw=False)
                if isinstance(info, dict) and "version" in info:
                    return int(info["version"])
    except (AnytimeFusionError, zenoh.ZError) as exc:  # no ack path for the key, a failed query
        log.warning("no acknowledgement for %s: %s", key, exc)
    return None


def ack_selector(key: str, ts: zenoh.Timestamp | str) -> str:
    """The store's ack-path selector of ``key``: ``<root>/store/ack/<rest of key>?ack=<ts>``."""
    return f"{keys.store_ack_of(key)}?{ACK_PARAM}={ts}"
