"""One pipeline per vessel root: before ``up`` starts its router it asks a router already
answering at its endpoint which services of the root hold a liveliness token."""

from __future__ import annotations

from pathlib import Path

import zenoh

from anytimefusion.errors import ConfigError
from anytimefusion.io.messages import keys
from anytimefusion.runtime.liveliness import alive_instances
from anytimefusion.runtime.session import zenoh_config

#: every service that holds a token ``<root>/alive/<service>/<instance>``
SERVICES = ("store", "ingest", "calibration", "ipm", "fusion", "nmea", "viewer")
#: how long the probe tries to reach a router, ms (on loopback one answers at once)
PROBE_TIMEOUT_MS = 1000


def live_services(
    connect: str, root: str, config_file: Path | None = None, timeout_s: float = 1.0
) -> list[str]:
    """``<service>/<instance>`` of every service of ``root`` alive through the router at
    ``connect``; empty when no router answers there."""
    cfg = zenoh_config(connect=connect, config_file=config_file)
    cfg.insert_json5("connect/timeout_ms", str(PROBE_TIMEOUT_MS))
    cfg.insert_json5("connect/exit_on_failure", "true")
    try:
        session = zenoh.open(cfg)
    except zenoh.ZError:
        return []
    try:
        found = [
            "/".join(keys.parse_alive(root, key))
            for service in SERVICES
            for key in alive_instances(session, keys.alive_all(root, service), timeout_s)
        ]
    finally:
        session.close()
    return sorted(found)


def refuse_if_running(connect: str, root: str, config_file: Path | None = None) -> None:
    """``ConfigError`` naming the live services of ``root`` at ``connect``, if there are any."""
    found = live_services(connect, root, config_file)
    if found:
        raise ConfigError(
            f"{root} already has live services at {connect}: {', '.join(found)}. Another "
            "`anytimefusion up` (or a deployment) runs this vessel; stop it first, or use "
            "another --vessel or --listen"
        )
