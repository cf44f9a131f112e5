"""Liveliness: which instances of a service hold their token ``<root>/alive/<service>/*``."""

from __future__ import annotations

import threading
import time

import zenoh

from anytimefusion.io.messages import keys


def alive_instances(session: zenoh.Session, key_expr: str, timeout_s: float = 1.0) -> list[str]:
    """Key expressions of the liveliness tokens matching ``key_expr`` right now."""
    replies = session.liveliness().get(key_expr, timeout=timeout_s)
    return [str(reply.ok.key_expr) for reply in replies if reply.ok is not None]


def wait_alive(
    session: zenoh.Session,
    root: str,
    service: str,
    timeout_s: float,
    stop: threading.Event | None = None,
) -> bool:
    """Wait until an instance of ``service`` is alive; false after ``timeout_s`` or ``stop``."""
    deadline = time.monotonic() + timeout_s
    expr = keys.alive_all(root, service)
    while not alive_instances(session, expr, 0.3):
        if time.monotonic() > deadline or (stop is not None and stop.is_set()):
            return False
        time.sleep(0.1)
    return True
