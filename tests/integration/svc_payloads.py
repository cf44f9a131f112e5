"""Valid and invalid payloads for the SVC integration tests."""

from __future__ import annotations

import time
from dataclasses import replace

import msgpack
import numpy as np
from anytimefusion.io.messages import AzimuthModelMsg, convert, encode
from anytimefusion.method.frames import Frame


def azimuth_payload(cam: str, n: int) -> bytes:
    """An azimuth-model message for camera ``cam`` whose content depends on ``n``."""
    msg = AzimuthModelMsg(
        source="test",
        seq=n,
        stamp_ns=1_000_000_000 + n,
        camera=cam,
        fingerprint="0123456789abcdef",
        version=n,
        width=1280,
        coeffs=(0.5, 60.0 + n * 1e-3),
    )
    return encode(msg)


def frame_bundle(frame: Frame, source: str = "test-ingest", seq: int = 0) -> bytes:
    """A valid ``FrameBundleMsg`` payload of a core frame."""
    return encode(convert.frame_to_msg(frame, source=source, seq=seq, received_ns=time.time_ns()))


def bad_frames(good: bytes, frame: Frame) -> dict[str, bytes]:
    """Invalid variants of a frame bundle, by what is wrong with them."""
    rng = np.random.default_rng(3)
    wrong_version = msgpack.unpackb(good, raw=False)
    wrong_version["schema"] = "frame/99"
    nan_nav = msgpack.unpackb(good, raw=False)
    nan_nav["nav"]["x_m"] = float("nan")
    inf_obj = msgpack.unpackb(good, raw=False)
    inf_obj["stamp_ns"] = inf_obj["stamp_ns"]
    if inf_obj["radar"]["objects"]:
        inf_obj["radar"]["objects"][0]["range_m"] = float("inf")
    else:
        inf_obj["nav"]["heading_deg"] = float("inf")
    cam = next(iter(frame.cameras.values()))
    small = replace(cam, image=np.zeros((cam.image.shape[0] // 2, cam.image.shape[1]), np.uint8))
    wrong_size = frame_bundle(replace(frame, cameras={**frame.cameras, cam.camera: small}))
    return {
        "truncated": good[: len(good) // 2],
        "random bytes": rng.integers(0, 256, 3000, dtype=np.uint8).tobytes(),
        "wrong schema version": msgpack.packb(wrong_version, use_bin_type=True),
        "NaN field": msgpack.packb(nan_nav, use_bin_type=True),
        "inf field": msgpack.packb(inf_obj, use_bin_type=True),
        "wrong image size": wrong_size,
        "oversized payload": b"\x00" * (17 * 1024 * 1024),
    }
