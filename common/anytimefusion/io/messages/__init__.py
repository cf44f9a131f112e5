"""Wire messages of the bus: pydantic models, the MessagePack codec, key expressions.

* :mod:`.keys` — every key expression (``keys.tracks(root)``), the only place one is spelled;
* :mod:`.models` — the messages (``NavMsg``, ``FrameBundleMsg``, ``TracksMsg``, ...);
* :mod:`.codec` — ``encode(message) -> bytes`` and ``decode(data, MessageClass, limits)``,
  which raises only :class:`~anytimefusion.errors.SchemaError` on bad input;
* :mod:`.convert` — core types of :mod:`anytimefusion.method.frames` to messages and back.

See ``docs/messages.md`` for every message, its key, fields and units.
"""

from anytimefusion.io.messages import keys
from anytimefusion.io.messages.codec import decode, encode, peek_schema
from anytimefusion.io.messages.limits import DEFAULT_LIMITS, Limits
from anytimefusion.io.messages.models import (
    MESSAGE_BY_SCHEMA,
    MESSAGE_TYPES,
    AzimuthModelMsg,
    CalibStateMsg,
    CameraConfigMsg,
    CameraFrameMsg,
    CameraIntrinsicsMsg,
    CameraObjectMsg,
    CameraRefMsg,
    ChartBuoyMsg,
    ChartMsg,
    ErrorMsg,
    FrameBundleMsg,
    FusedObjectMsg,
    FusedObjectsMsg,
    Header,
    IpmParamsMsg,
    LabelImage,
    NavMsg,
    RadarConfigMsg,
    RadarFrameMsg,
    RadarObjectMsg,
    SensorConfigMsg,
    StatusMsg,
    TrackMsg,
    TracksMsg,
)
from anytimefusion.io.messages.png import decode_label_png, encode_label_png

__all__ = [
    "DEFAULT_LIMITS",
    "MESSAGE_BY_SCHEMA",
    "MESSAGE_TYPES",
    "AzimuthModelMsg",
    "CalibStateMsg",
    "CameraConfigMsg",
    "CameraFrameMsg",
    "CameraIntrinsicsMsg",
    "CameraObjectMsg",
    "CameraRefMsg",
    "ChartBuoyMsg",
    "ChartMsg",
    "ErrorMsg",
    "FrameBundleMsg",
    "FusedObjectMsg",
    "FusedObjectsMsg",
    "Header",
    "IpmParamsMsg",
    "LabelImage",
    "Limits",
    "NavMsg",
    "RadarConfigMsg",
    "RadarFrameMsg",
    "RadarObjectMsg",
    "SensorConfigMsg",
    "StatusMsg",
    "TrackMsg",
    "TracksMsg",
    "decode",
    "decode_label_png",
    "encode",
    "encode_label_png",
    "keys",
    "peek_schema",
]
