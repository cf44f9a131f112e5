"""Valid and invalid payloads for the SVC integration tests."""

from __future__ import annotations

from anytimefusion.messages import AzimuthModelMsg, encode


def azimuth_payload(cam: str, n: int) -> bytes:
    """An azimuth-model message for camera ``cam`` whose content depends on ``n``."""
    msg = AzimuthModelMsg(
        source="test",
        seq=n,
        stamp_ns=1_000_000_000 + n,
        camera=cam,
        version=n,
        width=1280,
        coeffs=(0.5, 60.0 + n * 1e-3),
    )
    return encode(msg)
