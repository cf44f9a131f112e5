"""Settings of the service shells: one pydantic-settings class per service.

Common variables (every service reads them, no service prefix):

=================  ==========================  =============================================
variable           default                     meaning
=================  ==========================  =============================================
``AF_VESSEL``      ``ownship``                 vessel name, part of the key root
``AF_ROOT``        ``anytimefusion/<vessel>``  key root every key hangs under
``AF_CONNECT``     ``tcp/127.0.0.1:7447``      Zenoh router endpoint the client connects to
``AF_ZENOH_CONFIG``  (none)                    json5 Zenoh config file; overrides go on top
``AF_LOG_FORMAT``  ``plain``                   ``plain`` or ``json`` (one JSON object a line)
``AF_LOG_LEVEL``   ``INFO``                    logging level
``AF_INSTANCE``    ``<host>-<pid>``            instance name in the liveliness token
=================  ==========================  =============================================

Service settings use the prefix ``AF_<SERVICE>_`` (``AF_STORE_DB``, ``AF_INGEST_SPEED``...).
An optional settings file (YAML or JSON) named by ``AF_<SERVICE>_SETTINGS_FILE`` sits under the
environment. Settings are built once in a service's ``__main__`` and passed down; nothing reads
the environment at import time.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path
from typing import Any, ClassVar, Literal

from pydantic import AliasChoices, Field
from pydantic_settings import (
    BaseSettings,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
    YamlConfigSettingsSource,
)

DEFAULT_CONNECT = "tcp/127.0.0.1:7447"


def _common(name: str, default: Any, description: str) -> Any:
    return Field(
        default,
        validation_alias=AliasChoices(name.lower(), f"AF_{name}"),
        description=description,
    )


def default_instance() -> str:
    """``<host>-<pid>``: unique per process on a vessel."""
    return f"{socket.gethostname()}-{os.getpid()}"


class CommonSettings(BaseSettings):
    """The ``AF_`` variables every service shares (see the module table)."""

    model_config = SettingsConfigDict(env_prefix="AF_", extra="ignore", populate_by_name=True)
    service_name: ClassVar[str] = ""

    vessel: str = _common("VESSEL", "ownship", "vessel name")
    root: str | None = _common("ROOT", None, "key root; default anytimefusion/<vessel>")
    connect: str = _common("CONNECT", DEFAULT_CONNECT, "Zenoh router endpoint")
    zenoh_config: Path | None = _common("ZENOH_CONFIG", None, "json5 Zenoh config file")
    log_format: Literal["plain", "json"] = _common("LOG_FORMAT", "plain", "log line format")
    log_level: str = _common("LOG_LEVEL", "INFO", "logging level")
    instance: str = Field(
        default_factory=default_instance,
        validation_alias=AliasChoices("instance", "AF_INSTANCE"),
        description="instance name in the liveliness token",
    )
    status_period_s: float = Field(1.0, description="status heartbeat period, seconds")

    @property
    def key_root(self) -> str:
        return self.root or f"anytimefusion/{self.vessel}"

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        sources: list[PydanticBaseSettingsSource] = [init_settings, env_settings]
        prefix = settings_cls.model_config.get("env_prefix", "AF_")
        file = os.environ.get(f"{prefix}SETTINGS_FILE")
        if file:
            sources.append(YamlConfigSettingsSource(settings_cls, yaml_file=file))
        return tuple(sources)


def service_config(service: str) -> SettingsConfigDict:
    """The ``model_config`` of a service's settings class: prefix ``AF_<SERVICE>_``."""
    return SettingsConfigDict(
        env_prefix=f"AF_{service.upper()}_", extra="ignore", populate_by_name=True
    )
