"""The Zenoh session of a process: one config builder, a client session, an in-process router."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

import zenoh

from anytimefusion.errors import ConfigError
from anytimefusion.runtime.settings import CommonSettings


def zenoh_config(
    *,
    mode: Literal["client", "router"] = "client",
    connect: str | None = None,
    listen: str | None = None,
    config_file: Path | str | None = None,
) -> zenoh.Config:
    """A Zenoh config: ``config_file`` (json5) if given, then these overrides on top.

    Multicast scouting is always off and timestamping on; a client waits for its router
    forever (``connect/timeout_ms = -1``) and retries the connection by itself. Shared memory
    is off: Zenoh's default pool would be resident in every service that receives frames, and
    payloads go over loopback TCP just as well.
    """
    config = zenoh.Config.from_file(str(config_file)) if config_file else zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("transport/shared_memory/enabled", "false")
    config.insert_json5("timestamping/enabled", "true")
    if connect:
        config.insert_json5("connect/endpoints", json.dumps([connect]))
        config.insert_json5("connect/timeout_ms", "-1")
    if listen:
        config.insert_json5("listen/endpoints", json.dumps([listen]))
    return config


def open_session(settings: CommonSettings) -> zenoh.Session:
    """Open the Zenoh session a service runs on (client of ``settings.connect``)."""
    cfg = zenoh_config(connect=settings.connect, config_file=settings.zenoh_config)
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        raise ConfigError(f"cannot open Zenoh session to {settings.connect}: {exc}") from exc


def open_router(listen: str, *, config_file: Path | str | None = None) -> zenoh.Session:
    """An in-process Zenoh router listening on ``listen`` (the embedded default and tests)."""
    cfg = zenoh_config(mode="router", listen=listen, config_file=config_file)
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        raise ConfigError(f"cannot start a Zenoh router on {listen}: {exc}") from exc
