"""Input limits as settings: common ``AF_MAX_…``, per-service ``AF_<SERVICE>_MAX_…`` overrides."""

from __future__ import annotations

import pytest
from anytimefusion.io.messages import DEFAULT_LIMITS

from services.fusion.app import FusionSettings
from services.ipm.app import IpmSettings
from services.store.app import StoreSettings


def test_defaults_are_the_codec_defaults() -> None:
    assert FusionSettings().limits() == DEFAULT_LIMITS


def test_common_limit_and_service_override(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("AF_MAX_OBJECTS_PER_FRAME", "7")
    monkeypatch.setenv("AF_FUSION_MAX_OBJECTS_PER_FRAME", "5")
    monkeypatch.setenv("AF_STORE_MAX_PAYLOAD_BYTES", "1000")
    assert FusionSettings().limits().max_objects_per_frame == 5
    assert IpmSettings().limits().max_objects_per_frame == 7
    assert StoreSettings().limits().max_payload_bytes == 1000
    assert FusionSettings().limits().max_payload_bytes == DEFAULT_LIMITS.max_payload_bytes
    assert StoreSettings(max_payload_bytes=5).max_payload_bytes == 5  # arguments win
    assert not FusionSettings().limits(decode_images=False).decode_images
