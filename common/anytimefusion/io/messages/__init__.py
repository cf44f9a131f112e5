"""Wire messages of the bus: pydantic models, the MessagePack codec, key expressions.

* :mod:`.keys` — every key expression (``keys.tracks(root)``), the only place one is spelled;
* :mod:`.models` — the messages (``NavMsg``, ``FrameBundleMsg``, ``TracksMsg``, ...);
* :mod:`.codec` — ``encode(message) -> bytes`` and ``decode(data, MessageClass, limits)``,
  which raises only :class:`~anytimefusion.errors.SchemaError` on bad input;
* :mod:`.convert` — core types of :mod:`anytimefusion.method.frames` to messages and back.

See ``docs/messages.md`` for every message, its key, fields and units.
"""

from anytimefusion.io.messages import (
    keys as keys,
)
from anytimefusion.io.messages.codec import decode as decode
from anytimefusion.io.messages.codec import encode as encode
from anytimefusion.io.messages.codec import peek_schema as peek_schema
from anytimefusion.io.messages.limits import DEFAULT_LIMITS as DEFAULT_LIMITS
from anytimefusion.io.messages.limits import Limits as Limits
from anytimefusion.io.messages.models import MESSAGE_BY_SCHEMA as MESSAGE_BY_SCHEMA
from anytimefusion.io.messages.models import MESSAGE_TYPES as MESSAGE_TYPES
from anytimefusion.io.messages.models import AzimuthModelMsg as AzimuthModelMsg
from anytimefusion.io.messages.models import CalibStateMsg as CalibStateMsg
from anytimefusion.io.messages.models import CameraConfigMsg as CameraConfigMsg
from anytimefusion.io.messages.models import CameraFrameMsg as CameraFrameMsg
from anytimefusion.io.messages.models import CameraIntrinsicsMsg as CameraIntrinsicsMsg
from anytimefusion.io.messages.models import CameraObjectMsg as CameraObjectMsg
from anytimefusion.io.messages.models import CameraRefMsg as CameraRefMsg
from anytimefusion.io.messages.models import ChartBuoyMsg as ChartBuoyMsg
from anytimefusion.io.messages.models import ChartMsg as ChartMsg
from anytimefusion.io.messages.models import ErrorMsg as ErrorMsg
from anytimefusion.io.messages.models import FrameBundleMsg as FrameBundleMsg
from anytimefusion.io.messages.models import FusedObjectMsg as FusedObjectMsg
from anytimefusion.io.messages.models import FusedObjectsMsg as FusedObjectsMsg
from anytimefusion.io.messages.models import Header as Header
from anytimefusion.io.messages.models import IpmParamsMsg as IpmParamsMsg
from anytimefusion.io.messages.models import LabelImage as LabelImage
from anytimefusion.io.messages.models import NavMsg as NavMsg
from anytimefusion.io.messages.models import RadarConfigMsg as RadarConfigMsg
from anytimefusion.io.messages.models import RadarFrameMsg as RadarFrameMsg
from anytimefusion.io.messages.models import RadarObjectMsg as RadarObjectMsg
from anytimefusion.io.messages.models import SensorConfigMsg as SensorConfigMsg
from anytimefusion.io.messages.models import StatusMsg as StatusMsg
from anytimefusion.io.messages.models import TrackMsg as TrackMsg
from anytimefusion.io.messages.models import TracksMsg as TracksMsg
from anytimefusion.io.messages.png import decode_label_png as decode_label_png
from anytimefusion.io.messages.png import encode_label_png as encode_label_png
