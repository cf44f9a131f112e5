"""The identity of what a calibration was learned on.

A Stage II azimuth model or a Stage III attitude describes one camera on one vessel, as it was
mounted and as the system was told about it: the vessel, the camera's name, its image size, its
nominal intrinsics and its nominal mounting. :func:`camera_fingerprint` digests these into a
short string. A calibration is applied only to a camera with the same fingerprint; a camera
with another size, lens or mounting under the same name gets a fresh calibration.
"""

from __future__ import annotations

import hashlib
import json

from anytimefusion.method.frames import CameraConfig, SensorConfig

#: hex digits kept of the SHA-256 digest (64 bits: collisions are not a concern per vessel)
FINGERPRINT_LEN = 16


def _rounded(value: float) -> float:
    # 1e-6 of a pixel, metre or degree: survives a JSON/MessagePack round trip of the config
    return round(float(value), 6)


def camera_fingerprint(vessel: str, camera: CameraConfig) -> str:
    """The fingerprint of ``camera`` on ``vessel``: 16 hex digits of a SHA-256 over a canonical
    JSON of vessel, name, image size, nominal intrinsics (model, focal lengths, principal
    point, distortion) and nominal mounting (position, yaw, field of view)."""
    intr = camera.intrinsics
    identity = {
        "vessel": vessel,
        "camera": camera.name,
        "size": [int(intr.width), int(intr.height)],
        "model": intr.model,
        "focal": [_rounded(intr.fx), _rounded(intr.fy)],
        "centre": [_rounded(intr.cx), _rounded(intr.cy)],
        "dist": [_rounded(d) for d in intr.dist],
        "position_m": [_rounded(p) for p in camera.position_m],
        "nominal_yaw_deg": _rounded(camera.nominal_yaw_deg),
        "hfov_deg": _rounded(camera.hfov_deg),
    }
    text = json.dumps(identity, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:FINGERPRINT_LEN]


def sensor_fingerprints(sensors: SensorConfig) -> dict[str, str]:
    """Each camera's fingerprint on ``sensors``' vessel, by camera name."""
    return {c.name: camera_fingerprint(sensors.vessel, c) for c in sensors.cameras}
