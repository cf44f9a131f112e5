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
``AF_CONGESTION``  ``drop``                    sensor frames and fused output when a link is
                                             congested: ``drop`` (live: the newest matters) or
                                             ``block`` (a replay in lockstep: lose nothing)
``AF_LOCKSTEP``    (none)                      lockstep replay: the stages in pipeline order
                                             (``calibration,ipm,fusion``; runtime.lockstep)
=================  ==========================  =============================================

Frame freshness (calibration, ipm and fusion; ``runtime.frame_input.Freshness``): a bundle
whose stamp repeats or goes backwards for its source is rejected, and so is one whose
producer clock (``received_ns``: ingest's wall clock when it built the bundle; the stamp if
unset) is more than ``AF_MAX_CLOCK_SKEW_S`` seconds (default 10; 0: not checked) from the
receiver's clock. Replays keep their sensor time in ``stamp_ns``; ingest sets ``received_ns``
in every mode, so replays and lockstep pass. Hosts need synchronised clocks (NTP or GNSS)
within that bound.

Input limits (every service, checked before any heavy decoding; a per-service variable
``AF_<SERVICE>_MAX_…`` overrides the common one, e.g. ``AF_FUSION_MAX_OBJECTS_PER_FRAME``):

============================  ============  ==================================================
variable                      default       meaning
============================  ============  ==================================================
``AF_MAX_PAYLOAD_BYTES``      16777216      largest accepted message, bytes
``AF_MAX_IMAGE_WIDTH``        8192          widest label image, pixels
``AF_MAX_IMAGE_HEIGHT``       8192          tallest label image, pixels
``AF_MAX_IMAGE_PIXELS``       33554432      most pixels of one label image
``AF_MAX_OBJECTS_PER_FRAME``  1024          most radar/camera/fused objects in one message
============================  ============  ==================================================

Every service also takes ``AF_<SERVICE>_STATUS_PERIOD_S``, its status heartbeat (1 s).

Service settings use the prefix ``AF_<SERVICE>_`` (``AF_STORE_DB``, ``AF_INGEST_SPEED``...).
An optional settings file (YAML or JSON) named by ``AF_<SERVICE>_SETTINGS_FILE`` sits under the
environment. Settings are built once in a service's ``__main__`` and passed down; nothing reads
the environment at import time.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path
from typing import Any, Literal

from pydantic import AliasChoices, Field
from pydantic_settings import (
    BaseSettings,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
    YamlConfigSettingsSource,
)

from anytimefusion.io.messages.limits import Limits

DEFAULT_CONNECT = "tcp/127.0.0.1:7447"

#: the input limits a service's settings carry (``AF_<NAME>`` or ``AF_<SERVICE>_<NAME>``)
LIMIT_FIELDS = (
    "max_payload_bytes",
    "max_image_width",
    "max_image_height",
    "max_image_pixels",
    "max_objects_per_frame",
)


class _ServiceLimitsSource(PydanticBaseSettingsSource):
    """``AF_<SERVICE>_MAX_…`` variables: a service's own limits, over the common ``AF_MAX_…``."""

    def __init__(self, settings_cls: type[BaseSettings], prefix: str) -> None:
        super().__init__(settings_cls)
        self.prefix = prefix

    def get_field_value(self, field: Any, field_name: str) -> tuple[Any, str, bool]:
        return None, field_name, False

    def __call__(self) -> dict[str, Any]:
        env = {k.upper(): v for k, v in os.environ.items()}
        values = {name: env.get(f"{self.prefix}{name}".upper()) for name in LIMIT_FIELDS}
        return {name: value for name, value in values.items() if value is not None}


def _common(name: str, default: Any, description: str) -> Any:
    return Field(
        default,
        validation_alias=AliasChoices(name.lower(), f"AF_{name}"),
        description=description,
    )


class CommonSettings(BaseSettings):
    """The ``AF_`` variables every service shares (see the module table)."""

    model_config = SettingsConfigDict(env_prefix="AF_", extra="ignore", populate_by_name=True)

    vessel: str = _common("VESSEL", "ownship", "vessel name")
    root: str | None = _common("ROOT", None, "key root; default anytimefusion/<vessel>")
    connect: str = _common("CONNECT", DEFAULT_CONNECT, "Zenoh router endpoint")
    zenoh_config: Path | None = _common("ZENOH_CONFIG", None, "json5 Zenoh config file")
    log_format: Literal["plain", "json"] = _common("LOG_FORMAT", "plain", "log line format")
    log_level: str = _common("LOG_LEVEL", "INFO", "logging level")
    instance: str = Field(
        default_factory=lambda: f"{socket.gethostname()}-{os.getpid()}",
        validation_alias=AliasChoices("instance", "AF_INSTANCE"),
        description="instance name in the liveliness token",
    )
    status_period_s: float = Field(1.0, description="status heartbeat period, seconds")
    congestion: Literal["drop", "block"] = _common(
        "CONGESTION",
        "drop",
        "frames and fused output on a congested link: drop (live) or block (lockstep replay)",
    )
    lockstep: str = _common(
        "LOCKSTEP",
        "",
        "lockstep replay: the stages in pipeline order, e.g. calibration,ipm,fusion (each "
        "handles every frame after the ones before it; ingest waits for them all)",
    )
    max_clock_skew_s: float = Field(
        10.0,
        ge=0.0,
        validation_alias=AliasChoices("max_clock_skew_s", "AF_MAX_CLOCK_SKEW_S"),
        description="frames whose producer clock is further than this from ours are rejected, "
        "seconds (0: not checked)",
    )
    max_payload_bytes: int = _common("MAX_PAYLOAD_BYTES", 16 * 1024 * 1024, "largest message")
    max_image_width: int = _common("MAX_IMAGE_WIDTH", 8192, "widest label image, pixels")
    max_image_height: int = _common("MAX_IMAGE_HEIGHT", 8192, "tallest label image, pixels")
    max_image_pixels: int = _common("MAX_IMAGE_PIXELS", 1 << 25, "most pixels of one image")
    max_objects_per_frame: int = _common(
        "MAX_OBJECTS_PER_FRAME", 1024, "most objects in one message"
    )

    def limits(self, decode_images: bool = True) -> Limits:
        """The decoding :class:`~anytimefusion.io.messages.limits.Limits` of these settings (the
        other bounds at their defaults)."""
        values = {name: getattr(self, name) for name in LIMIT_FIELDS}
        return Limits(**values, decode_images=decode_images)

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
        prefix = settings_cls.model_config.get("env_prefix", "AF_")
        sources: list[PydanticBaseSettingsSource] = [init_settings]
        if prefix != "AF_":
            sources.append(_ServiceLimitsSource(settings_cls, prefix))
        sources.append(env_settings)
        file = os.environ.get(f"{prefix}SETTINGS_FILE")
        if file:
            sources.append(YamlConfigSettingsSource(settings_cls, yaml_file=file))
        return tuple(sources)


def service_config(service: str) -> SettingsConfigDict:
    """The ``model_config`` of a service's settings class: prefix ``AF_<SERVICE>_``."""
    return SettingsConfigDict(
        env_prefix=f"AF_{service.upper()}_", extra="ignore", populate_by_name=True
    )
