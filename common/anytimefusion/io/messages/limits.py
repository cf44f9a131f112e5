"""Decoding limits: how large a message may be before any heavy part of it is decoded."""

from __future__ import annotations

from dataclasses import dataclass, fields

from anytimefusion.errors import ConfigError

MiB = 1024 * 1024


@dataclass(frozen=True)
class Limits:
    """Bounds on untrusted input, enforced by :func:`anytimefusion.io.messages.codec.decode`.

    They are checked in order of cost: the payload size before MessagePack is parsed; container
    lengths while it is parsed; object, point and camera counts before their items are
    validated; PNG dimensions from the PNG header before the image is decompressed.
    """

    max_payload_bytes: int = 16 * MiB
    """Largest accepted payload, bytes."""
    max_image_width: int = 8192
    """Widest label image, pixels (camera ``width``; radar ``n_range``)."""
    max_image_height: int = 8192
    """Tallest label image, pixels (camera ``height``; radar ``n_azimuth``)."""
    max_image_pixels: int = 1 << 25
    """Most pixels of one decoded label image (bounds decoded memory, bytes)."""
    max_objects_per_frame: int = 1024
    """Most radar objects, camera objects or fused objects in one message."""
    max_contour_points: int = 4096
    """Most points of one radar contour."""
    max_cameras: int = 16
    """Most cameras in one frame bundle or sensor configuration."""
    max_tracks: int = 4096
    """Most tracks in one tracks message."""
    max_buoys: int = 65536
    """Most buoys in one chart."""
    max_polygon_points: int = 1 << 20
    """Most land-polygon vertices in one chart, all polygons together."""
    max_array_len: int = 1 << 20
    """Longest MessagePack array anywhere in a payload (entries)."""
    max_map_len: int = 1 << 16
    """Largest MessagePack map anywhere in a payload (entries)."""
    max_str_len: int = 1 << 20
    """Longest MessagePack string anywhere in a payload, bytes."""
    decode_images: bool = True
    """Decode (and so verify) every PNG during ``decode``; the pixels are cached on the message."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "decode_images":
                continue
            if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
                raise ConfigError(f"Limits.{f.name} must be a positive integer, got {value!r}")


DEFAULT_LIMITS = Limits()
