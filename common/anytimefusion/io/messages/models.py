"""Wire messages: pydantic v2 models, one per payload kind on the bus.

Every model is frozen and forbids extra fields; every field is described, and names carry
units (``_m``, ``_deg``, ``_ns``, ``_s``, ``_mps``). Floats must be finite: a NaN or an infinity
is a validation error (an optional float uses ``None`` for "not known").

Each message starts with the header fields (:class:`Header`): ``schema`` (message kind and
version, a constant per model), ``source``, ``seq``, ``stamp_ns`` (the time the data is *about*,
from the sensor where it has one) and ``received_ns`` (the time it *arrived*). In Python the
``schema`` field is called ``schema_version`` (``schema`` shadows a ``BaseModel`` attribute); on
the wire and in the JSON Schemas it is ``schema``. Construct with either name.

Label images travel as PNG (:class:`LabelImage`); radar contours as little-endian float32
bytes. :mod:`anytimefusion.io.messages.codec` turns these models into MessagePack and back, and
:mod:`anytimefusion.io.messages.convert` into the core types of :mod:`anytimefusion.method.frames`.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal, Self

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    JsonValue,
    PrivateAttr,
    Strict,
    StrictBool,
    StrictBytes,
    ValidationInfo,
    field_validator,
    model_validator,
)

from anytimefusion.io.messages.limits import DEFAULT_LIMITS, Limits
from anytimefusion.io.messages.png import (
    check_png_dimensions,
    decode_label_png,
    encode_label_png,
    png_header,
)
from anytimefusion.method.frames import DIST_LENGTHS, FloatArray, UInt8Array

INT64_MAX = 2**63 - 1
MAX_OUTLINE_POINTS = 1024
"""Points of one object outline ring at most."""

# ------------------------------------------------------------------------------ field types
F64 = Annotated[float, Strict()]
"""A finite float64 (integers are accepted and become floats)."""
Int = Annotated[int, Strict(), Field(ge=-INT64_MAX - 1, le=INT64_MAX)]
Count = Annotated[int, Strict(), Field(ge=0, le=INT64_MAX)]
Nanos = Annotated[int, Strict(), Field(ge=0, le=INT64_MAX)]
Pixels = Annotated[int, Strict(), Field(ge=1, le=1 << 20)]
ChunkName = Annotated[str, Strict(), Field(min_length=1, max_length=128, pattern=r"^[^*$/?#\s]+$")]
"""A name that becomes one key chunk (camera, service, instance, vessel)."""
Text = Annotated[str, Strict(), Field(max_length=4096)]
ShortText = Annotated[str, Strict(), Field(max_length=256)]
Fingerprint = Annotated[str, Strict(), Field(pattern=r"^[0-9a-f]{16}$")]
"""16 hex digits: ``method.calibration.camera_fingerprint`` of the camera a calibration is for."""


def _limits(info: ValidationInfo) -> Limits:
    ctx = info.context
    if isinstance(ctx, dict):
        limits = ctx.get("limits")
        if isinstance(limits, Limits):
            return limits
    return DEFAULT_LIMITS


def _limited(limit: str, what: str) -> BeforeValidator:
    """Reject a container longer than ``Limits.<limit>`` before its items are validated."""

    def check(value: Any, info: ValidationInfo) -> Any:
        bound = getattr(_limits(info), limit)
        if isinstance(value, list | tuple | dict) and len(value) > bound:
            raise ValueError(f"{len(value)} {what} exceed the limit of {bound}")
        return value

    return BeforeValidator(check)


def _unique_names(names: list[str], value: Any) -> Any:
    if len(set(names)) != len(names):
        raise ValueError(f"camera names repeat: {names}")
    return value


class WireModel(BaseModel):
    """Base of every wire model: frozen, no extra fields, finite floats, ``schema`` alias."""

    model_config = ConfigDict(
        frozen=True,
        extra="forbid",
        allow_inf_nan=False,
        validate_by_name=True,
        validate_by_alias=True,
        serialize_by_alias=True,
        json_schema_serialization_defaults_required=True,
        use_enum_values=True,
    )


class Header(WireModel):
    """Header fields every message starts with."""

    schema_version: str = Field(
        alias="schema", description="Message kind and schema version (a constant per message)."
    )
    source: ShortText = Field(
        min_length=1, description="Who produced the message (sensor or service instance)."
    )
    seq: Count = Field(default=0, description="Sequence number per source, counting from 0.")
    stamp_ns: Nanos = Field(
        description="Time the data is about (sensor time), ns since the Unix epoch."
    )
    received_ns: Nanos = Field(
        default=0,
        description="Time the data arrived at its producer, ns since the Unix epoch (0: unset).",
    )

    SCHEMA: ClassVar[str] = ""
    """The constant ``schema`` value of this message kind (the default of its field)."""

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs: Any) -> None:
        super().__pydantic_init_subclass__(**kwargs)
        cls.SCHEMA = cls.model_fields["schema_version"].default


def _schema_field(tag: str) -> Any:
    return Field(
        default=tag, alias="schema", description=f"Message kind and schema version: {tag!r}."
    )


# ------------------------------------------------------------------------------ label images
class LabelImage(WireModel):
    """A label mask: uint8 class ids as an 8-bit grayscale PNG (lossless) of width x height.

    In Python, ``pixels()`` decodes it once and caches the read-only array (``decode`` does so
    for every image when ``Limits.decode_images`` is set).
    """

    width: Pixels = Field(description="Image width, pixels (columns).")
    height: Pixels = Field(description="Image height, pixels (rows).")
    png: StrictBytes = Field(description="PNG bytes: 8-bit grayscale, one class id per pixel.")

    _pixels: UInt8Array | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _check_png(self, info: ValidationInfo) -> Self:
        limits = _limits(info)
        width, height = png_header(self.png)  # SchemaError is a ValueError: a validation error
        check_png_dimensions(width, height, limits)
        if (width, height) != (self.width, self.height):
            raise ValueError(
                f"PNG is {width}x{height} but the message declares {self.width}x{self.height}"
            )
        # validated with limits in its context (``decode``): a corrupt PNG is a validation
        # error, and the pixels are cached
        if isinstance(info.context, dict) and limits.decode_images:
            self._pixels = decode_label_png(self.png, (height, width), limits)
        return self

    @classmethod
    def from_array(cls, array: UInt8Array, compression: int = 3) -> LabelImage:
        """PNG-encode a ``(height, width) uint8`` array (the array is cached, read-only)."""
        png = encode_label_png(array, compression)
        height, width = np.asarray(array).shape
        image = cls(width=width, height=height, png=png)
        cached = np.array(array, dtype=np.uint8, copy=True)
        cached.setflags(write=False)
        image._pixels = cached
        return image

    def pixels(self, limits: Limits = DEFAULT_LIMITS) -> UInt8Array:
        """The decoded ``(height, width) uint8`` image (read-only); ``SchemaError`` if corrupt."""
        if self._pixels is None:
            self._pixels = decode_label_png(self.png, (self.height, self.width), limits)
        return self._pixels

    # Equality and hash look at the fields only, not at the cached pixels.
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LabelImage):
            return NotImplemented
        return (self.width, self.height, self.png) == (other.width, other.height, other.png)

    def __hash__(self) -> int:
        return hash((self.width, self.height, self.png))


# ------------------------------------------------------------------------------ navigation
class NavMsg(Header):
    """Ownship navigation (GNSS position in the map frame, compass heading)."""

    schema_version: Literal["nav/1"] = _schema_field("nav/1")
    x_m: F64 = Field(description="Position east of the map origin, m.")
    y_m: F64 = Field(description="Position north of the map origin, m.")
    heading_deg: F64 = Field(description="Heading, deg clockwise from north, normally [0, 360).")
    sog_mps: F64 = Field(default=0.0, ge=0.0, description="Speed over ground, m/s.")
    cog_deg: F64 = Field(
        default=0.0, description="Course over ground, deg clockwise from north, normally [0, 360)."
    )


# ------------------------------------------------------------------------------ radar
class RadarObjectMsg(WireModel):
    """One object cut from the radar segmentation."""

    object_id: Int = Field(description="Object id, unique within its frame.")
    range_m: F64 = Field(ge=0.0, description="Range of the centroid from the radar, m.")
    azimuth_deg: F64 = Field(
        description="Relative azimuth of the centroid, deg clockwise from bow, in (-180, 180]."
    )
    area_m2: F64 = Field(ge=0.0, description="Area of the object's cells, m^2.")
    class_id: Int = Field(description="RadarClass id (2 = object).")
    contour_vessel_f32: StrictBytes = Field(
        description=(
            "Outer contour in the vessel frame: N (fwd_m, stbd_m) pairs as little-endian "
            "float32, 8 bytes per point, row-major."
        )
    )

    @field_validator("contour_vessel_f32")
    @classmethod
    def _check_contour(cls, value: bytes, info: ValidationInfo) -> bytes:
        size = len(value)
        if size % 8:
            raise ValueError(f"contour has {size} bytes, not a multiple of 8 (2 x float32)")
        limit = _limits(info).max_contour_points
        if size // 8 > limit:
            raise ValueError(f"contour has {size // 8} points, more than the limit {limit}")
        if not np.isfinite(np.frombuffer(value, dtype="<f4")).all():
            raise ValueError("contour holds NaN or infinite coordinates")
        return value

    def contour_vessel(self) -> FloatArray:
        """``(N, 2) float64`` contour, ``(fwd, stbd)`` metres."""
        return np.frombuffer(self.contour_vessel_f32, dtype="<f4").astype(np.float64).reshape(-1, 2)


class RadarFrameMsg(Header):
    """One radar scan: the polar label image and the objects cut from it."""

    schema_version: Literal["radar_frame/1"] = _schema_field("radar_frame/1")
    image: LabelImage = Field(
        description=(
            "Polar label image: height = n_azimuth rows (row i covers relative azimuth "
            "[i, i+1) * 360 / n_azimuth deg), width = n_range columns; RadarClass ids."
        )
    )
    objects: Annotated[
        tuple[RadarObjectMsg, ...], _limited("max_objects_per_frame", "radar objects")
    ] = Field(description="Radar objects of this scan.")


# ------------------------------------------------------------------------------ camera
class CameraObjectMsg(WireModel):
    """One object cut from a camera segmentation."""

    object_id: Int = Field(description="Object id, unique within its camera frame.")
    box_uv: tuple[F64, F64, F64, F64] = Field(
        description="Bounding box (u0, v0, u1, v1), pixels; u right, v down; u1, v1 exclusive."
    )
    class_id: Int = Field(description="CameraClass id (3 = ship, 4 = buoy).")
    score: F64 = Field(default=1.0, description="Detector confidence, 0..1.")

    @field_validator("box_uv")
    @classmethod
    def _check_box(cls, value: tuple[float, float, float, float]) -> tuple[float, ...]:
        u0, v0, u1, v1 = value
        if u1 < u0 or v1 < v0:
            raise ValueError(f"box {value} has u1 < u0 or v1 < v0")
        return value


class CameraFrameMsg(Header):
    """One camera image: its label image and the objects cut from it."""

    schema_version: Literal["camera_frame/1"] = _schema_field("camera_frame/1")
    camera: ChunkName = Field(description="Camera name (as in the sensor configuration).")
    image: LabelImage = Field(description="Label image, (height, width); CameraClass ids.")
    objects: Annotated[
        tuple[CameraObjectMsg, ...], _limited("max_objects_per_frame", "camera objects")
    ] = Field(description="Camera objects of this image.")


# ------------------------------------------------------------------------------ bundle
class FrameBundleMsg(Header):
    """What ingest publishes on ``<root>/frame``: one radar scan, each camera's nearest image
    and navigation. The header's ``stamp_ns`` is the scan's time; each part keeps its own."""

    schema_version: Literal["frame/1"] = _schema_field("frame/1")
    index: Count = Field(description="Frame index in the run (recording entry), from 0.")
    nav: NavMsg = Field(description="Ownship navigation nearest the scan.")
    radar: RadarFrameMsg = Field(description="The radar scan.")
    cameras: Annotated[
        tuple[CameraFrameMsg, ...],
        _limited("max_cameras", "camera frames"),
        AfterValidator(lambda v: _unique_names([c.camera for c in v], v)),
    ] = Field(description="Each camera's image nearest the scan; camera names are unique.")


# ------------------------------------------------------------------------------ chart
class ChartBuoyMsg(WireModel):
    """One charted buoy."""

    buoy_id: ShortText = Field(min_length=1, description="Chart identifier of the buoy.")
    x_m: F64 = Field(description="Charted position east of the map origin, m.")
    y_m: F64 = Field(description="Charted position north of the map origin, m.")


class ChartMsg(Header):
    """The nautical chart as the vessel has it (map frame)."""

    schema_version: Literal["chart/1"] = _schema_field("chart/1")
    buoys: Annotated[tuple[ChartBuoyMsg, ...], _limited("max_buoys", "buoys")] = Field(
        description="Charted buoys."
    )
    land_polygons_map: tuple[tuple[tuple[F64, F64], ...], ...] = Field(
        default=(),
        description=(
            "Land polygons, each a list of (x_m east, y_m north) vertices forming a valid "
            "simple polygon (readers reject a self-intersecting or degenerate one)."
        ),
    )
    ref_lat_deg: F64 | None = Field(
        default=None,
        ge=-90.0,
        le=90.0,
        description="Latitude of the map origin, deg (None: not given).",
    )
    ref_lon_deg: F64 | None = Field(
        default=None,
        ge=-180.0,
        le=180.0,
        description="Longitude of the map origin, deg (None: not given).",
    )

    @field_validator("land_polygons_map", mode="before")
    @classmethod
    def _limit_points(cls, value: Any, info: ValidationInfo) -> Any:
        if isinstance(value, list | tuple):
            total = sum(len(p) for p in value if isinstance(p, list | tuple))
            limit = _limits(info).max_polygon_points
            if total > limit:
                raise ValueError(f"{total} land-polygon vertices exceed the limit of {limit}")
        return value


# ------------------------------------------------------------------------------ sensors
class CameraIntrinsicsMsg(WireModel):
    """Camera intrinsics as OpenCV defines them (possibly wrong, as the system is told)."""

    width: Pixels = Field(description="Image width, pixels.")
    height: Pixels = Field(description="Image height, pixels.")
    fx: F64 = Field(gt=0.0, description="Focal length along u, pixels.")
    fy: F64 = Field(gt=0.0, description="Focal length along v, pixels.")
    cx: F64 = Field(description="Principal point u, pixels.")
    cy: F64 = Field(description="Principal point v, pixels.")
    dist: tuple[F64, ...] = Field(
        default=(),
        max_length=14,
        description="Distortion: OpenCV's vector (k1, k2, p1, p2[, k3[, k4, k5, k6[, s1, s2, s3, "
        "s4[, tau_x, tau_y]]]]) pinhole (4, 5, 8 rational, 12 thin prism or 14 values) or "
        "(k1, k2, k3, k4) fisheye; empty: none.",
    )
    model: Literal["pinhole", "fisheye"] = Field(
        default="pinhole", description="OpenCV lens model."
    )

    @model_validator(mode="after")
    def _check_dist(self) -> Self:
        lengths = DIST_LENGTHS[self.model]
        if len(self.dist) not in lengths:
            raise ValueError(
                f"a {self.model} lens takes {' or '.join(map(str, lengths[1:]))} distortion "
                f"coefficients, got {len(self.dist)}"
            )
        return self


class CameraConfigMsg(WireModel):
    """What the system is told about one camera."""

    name: ChunkName = Field(description="Camera name (a key chunk).")
    intrinsics: CameraIntrinsicsMsg = Field(description="Nominal intrinsics.")
    position_m: tuple[F64, F64, F64] = Field(
        description="Mounting position (fwd, stbd, height_up) in the vessel frame, m."
    )
    nominal_yaw_deg: F64 = Field(description="Nominal mounting yaw, deg clockwise from bow.")
    hfov_deg: F64 = Field(gt=0.0, le=360.0, description="Nominal horizontal field of view, deg.")


class RadarConfigMsg(WireModel):
    """Geometry of the head-up polar radar image."""

    range_m: F64 = Field(gt=0.0, description="Range of the last column's far edge, m.")
    n_azimuth: Pixels = Field(description="Rows of the polar image (azimuth bins).")
    n_range: Pixels = Field(description="Columns of the polar image (range bins).")
    beamwidth_deg: F64 = Field(ge=0.0, description="Horizontal beam width, deg.")
    scan_period_s: F64 = Field(gt=0.0, description="Antenna rotation period, s.")
    position_m: tuple[F64, F64] = Field(
        default=(0.0, 0.0), description="Antenna position (fwd, stbd) in the vessel frame, m."
    )


class SensorConfigMsg(Header):
    """The vessel's sensors and the map frame's reference point."""

    schema_version: Literal["sensor_config/1"] = _schema_field("sensor_config/1")
    vessel: ChunkName = Field(description="Vessel name (a key chunk).")
    cameras: Annotated[
        tuple[CameraConfigMsg, ...],
        _limited("max_cameras", "cameras"),
        AfterValidator(lambda v: _unique_names([c.name for c in v], v)),
    ] = Field(description="Cameras; names are unique.")
    radar: RadarConfigMsg = Field(description="The radar.")
    ref_lat_deg: F64 = Field(ge=-90.0, le=90.0, description="Latitude of the map origin, deg.")
    ref_lon_deg: F64 = Field(ge=-180.0, le=180.0, description="Longitude of the map origin, deg.")


# ------------------------------------------------------------------------------ calibration
_FINGERPRINT_DOC = (
    "Fingerprint of the camera the calibration was learned on (vessel, camera name, image "
    "size, nominal intrinsics and mounting); never applied to a camera with another one."
)


class AzimuthModelMsg(Header):
    """Stage II output for one camera: polynomial pixel column -> relative azimuth."""

    schema_version: Literal["azimuth_model/2"] = _schema_field("azimuth_model/2")
    camera: ChunkName = Field(description="Camera name.")
    fingerprint: Fingerprint = Field(description=_FINGERPRINT_DOC)
    version: Count = Field(description="Calibration version, increasing per camera.")
    width: Pixels = Field(description="Image width the model is for, pixels.")
    height: Count = Field(
        default=0, description="Image height, pixels (needed only with v_coeffs)."
    )
    coeffs: tuple[F64, ...] = Field(
        min_length=1,
        max_length=16,
        description=(
            "Polynomial in s = 2 u / width - 1, highest power first (numpy.polyval order); "
            "value in deg relative azimuth."
        ),
    )
    v_coeffs: tuple[F64, ...] = Field(
        default=(),
        max_length=16,
        description="Optional row terms (c_t, c_st, c_s2t, c_t2) with t = 2 v / height - 1, deg.",
    )
    inliers: Count = Field(default=0, description="Matches used in the fit.")
    outliers: Count = Field(default=0, description="Matches rejected as outliers.")
    converged: StrictBool = Field(default=False, description="Stage II termination rule met.")
    rmse_deg: F64 | None = Field(
        default=None, ge=0.0, description="Fit RMS error, deg (None: unknown)."
    )


class IpmParamsMsg(Header):
    """Stage III output for one camera: the effective attitude used for IPM."""

    schema_version: Literal["ipm_params/2"] = _schema_field("ipm_params/2")
    camera: ChunkName = Field(description="Camera name.")
    fingerprint: Fingerprint = Field(description=_FINGERPRINT_DOC)
    version: Count = Field(description="Calibration version, increasing per camera.")
    roll_deg: F64 = Field(description="Camera roll, deg.")
    pitch_deg: F64 = Field(description="Camera pitch, deg.")
    yaw_deg: F64 = Field(description="Camera yaw, deg clockwise from bow.")
    cost: F64 | None = Field(default=None, description="Final Eq. 6 cost (None: unknown).")
    n_rays: Count = Field(default=0, description="Rays that entered the cost.")
    sigma_deg: F64 | None = Field(
        default=None,
        ge=0.0,
        description="Robust spread of the fit's ray depressions about the radar returns, deg "
        "(None: unknown).",
    )


class CalibStateMsg(Header):
    """Calibration state of one camera, persisted so that a new instance can carry on."""

    schema_version: Literal["calib_state/2"] = _schema_field("calib_state/2")
    camera: ChunkName = Field(description="Camera name.")
    fingerprint: Fingerprint = Field(description=_FINGERPRINT_DOC)
    version: Count = Field(description="State version, increasing per camera.")
    strategy: ShortText = Field(
        default="", description="Target-selection strategy that built the state."
    )
    state: Annotated[dict[str, JsonValue] | None, _limited("max_map_len", "state entries")] = Field(
        default=None,
        description="The state as a JSON-able mapping (exactly one of state, state_bytes).",
    )
    state_bytes: StrictBytes | None = Field(
        default=None, description="The state as opaque bytes (exactly one of state, state_bytes)."
    )
    samples: Count = Field(default=0, description="Matches accumulated so far.")
    inliers: Count = Field(default=0, description="Inliers among them.")
    converged: StrictBool = Field(default=False, description="Stage II termination rule met.")

    @model_validator(mode="after")
    def _one_payload(self) -> Self:
        if (self.state is None) == (self.state_bytes is None):
            raise ValueError("exactly one of state and state_bytes must be given")
        return self


class CalibEventMsg(Header):
    """A calibration event of one camera: Stage II found that its converged model no longer
    fits what the camera sees and learns again (the model to use meanwhile, when plausible,
    is put on ``<root>/calib/<cam>/azimuth`` just before, with the same ``version``)."""

    schema_version: Literal["calib_event/1"] = _schema_field("calib_event/1")
    camera: ChunkName = Field(description="Camera name.")
    fingerprint: Fingerprint = Field(description=_FINGERPRINT_DOC)
    version: Count = Field(description="Version of the calibration state that starts it.")
    frame_index: Count = Field(description="Index of the frame that showed it.")
    kind: Literal["relearn"] = Field(description="What happened: Stage II learns again.")
    verdict: Literal["shifted", "does_not_fit"] = Field(
        description=(
            "Why: the residuals are shifted by a turn within the nominal yaw's uncertainty "
            "(the camera turned on its mount), or the model does not fit (another camera's)."
        )
    )
    offset_deg: F64 = Field(
        description="The turn (target minus model azimuth) learning starts from, deg."
    )
    relearns: Count = Field(description="Times Stage II went back to learning for this camera.")
    reason: Text = Field(description="The monitor's judgement in words.")


# ------------------------------------------------------------------------------ fusion
class CameraRefMsg(WireModel):
    """Names one camera object."""

    camera: ChunkName = Field(description="Camera name.")
    object_id: Int = Field(description="Object id within that camera's frame.")


class FusedObjectMsg(WireModel):
    """One Stage IV object; ``kind`` says which sensors saw it."""

    kind: Literal["fused", "camera_only", "radar_only"] = Field(description="Sensors that saw it.")
    fwd_m: F64 = Field(description="Position ahead of the radar, vessel frame, m.")
    stbd_m: F64 = Field(description="Position to starboard, vessel frame, m.")
    x_m: F64 = Field(description="Position east of the map origin, m.")
    y_m: F64 = Field(description="Position north of the map origin, m.")
    lat_deg: F64 = Field(ge=-90.0, le=90.0, description="WGS-84 latitude, deg.")
    lon_deg: F64 = Field(ge=-180.0, le=180.0, description="WGS-84 longitude, deg.")
    range_m: F64 = Field(ge=0.0, description="Range from the radar, m.")
    azimuth_deg: F64 = Field(description="Relative azimuth, deg clockwise from bow.")
    class_id: Int = Field(description="CameraClass id for fused/camera-only, RadarClass otherwise.")
    camera_refs: tuple[CameraRefMsg, ...] = Field(
        default=(), max_length=64, description="Source camera objects."
    )
    radar_id: Int | None = Field(default=None, description="Source radar object id (None: none).")
    score: F64 = Field(default=0.0, description="Association score for fused pairs (0 otherwise).")
    outline_map: tuple[tuple[F64, F64], ...] = Field(
        default=(),
        max_length=MAX_OUTLINE_POINTS,
        description=(
            "Outline in the map frame as a GeoJSON-style linear ring of (x_m east, y_m north): "
            "closed (first point = last), counter-clockwise, a valid polygon. The error polygon "
            "for fused and camera-only objects, the radar contour for radar-only ones; "
            "empty when unknown."
        ),
    )

    @field_validator("outline_map")
    @classmethod
    def _check_ring(cls, value: tuple[tuple[float, float], ...]) -> tuple[tuple[float, float], ...]:
        if value and (len(value) < 4 or value[0] != value[-1]):
            raise ValueError("an outline is empty or a closed ring of at least 4 points")
        return value


class FusedObjectsMsg(Header):
    """Stage IV output for one frame, on ``<root>/fusion/objects``."""

    schema_version: Literal["fused_objects/2"] = _schema_field("fused_objects/2")
    frame_index: Count = Field(description="Index of the frame these objects come from.")
    ref_lat_deg: F64 = Field(ge=-90.0, le=90.0, description="Latitude of the map origin, deg.")
    ref_lon_deg: F64 = Field(ge=-180.0, le=180.0, description="Longitude of the map origin, deg.")
    objects: Annotated[
        tuple[FusedObjectMsg, ...], _limited("max_objects_per_frame", "fused objects")
    ] = Field(description="Fused, camera-only and radar-only.")


# ------------------------------------------------------------------------------ tracks
class TrackMsg(WireModel):
    """One track: what other apps on the vessel read."""

    track_id: Count = Field(description="Persistent track id.")
    status: Literal["tentative", "confirmed", "coasting"] = Field(description="Track status.")
    sensors: Literal["fused", "radar_only", "camera_only", "none"] = Field(
        description="Sensors that updated the track at the last scan."
    )
    class_id: Int = Field(description="CameraClass id (ship 3, buoy 4) or RadarClass for radar.")
    x_m: F64 = Field(description="Position east of the map origin, m.")
    y_m: F64 = Field(description="Position north of the map origin, m.")
    lat_deg: F64 = Field(ge=-90.0, le=90.0, description="WGS-84 latitude, deg.")
    lon_deg: F64 = Field(ge=-180.0, le=180.0, description="WGS-84 longitude, deg.")
    course_deg: F64 = Field(description="Course over ground, deg clockwise from north.")
    speed_mps: F64 = Field(ge=0.0, description="Speed over ground, m/s.")
    range_m: F64 = Field(ge=0.0, description="Range from ownship, m.")
    bearing_deg: F64 = Field(description="Bearing from ownship, deg clockwise from north.")
    cpa_m: F64 | None = Field(
        default=None, ge=0.0, description="Closest point of approach, m (None: n/a)."
    )
    tcpa_s: F64 | None = Field(
        default=None, description="Time to CPA, s; negative when past (None: not defined)."
    )
    position_sigma_m: F64 = Field(ge=0.0, description="Position standard deviation, m.")
    hits: Count = Field(description="Scans that updated the track.")
    age_scans: Count = Field(description="Scans since the track started.")
    stamp_ns: Nanos = Field(description="Time of the last update, ns since the Unix epoch.")


class TracksMsg(Header):
    """All current tracks, on ``<root>/tracks``."""

    schema_version: Literal["tracks/1"] = _schema_field("tracks/1")
    ref_lat_deg: F64 = Field(ge=-90.0, le=90.0, description="Latitude of the map origin, deg.")
    ref_lon_deg: F64 = Field(ge=-180.0, le=180.0, description="Longitude of the map origin, deg.")
    tracks: Annotated[tuple[TrackMsg, ...], _limited("max_tracks", "tracks")] = Field(
        description="Current tracks."
    )


# ------------------------------------------------------------------------------ operations
class ErrorMsg(Header):
    """A rejected input, on ``<root>/errors/<service>``."""

    schema_version: Literal["error/1"] = _schema_field("error/1")
    service: ChunkName = Field(description="Service that rejected the input.")
    key: Text = Field(description="Key expression the input arrived on.")
    reason: Text = Field(description="Why it was rejected (human-readable).")
    error_class: ShortText = Field(description="Exception class name, e.g. SchemaError.")
    input_source: ShortText | None = Field(
        default=None, description="The input's source, if it decoded."
    )
    input_seq: Count | None = Field(default=None, description="The input's seq, if it decoded.")
    payload_bytes: Count = Field(default=0, description="Size of the offending payload, bytes.")


class StatusMsg(Header):
    """Status and counters of one service instance, on ``<root>/status/<service>``."""

    schema_version: Literal["status/1"] = _schema_field("status/1")
    service: ChunkName = Field(description="Service name.")
    instance: ChunkName = Field(description="Instance id.")
    state: Literal["starting", "running", "standby", "degraded", "stopping"] = Field(
        description="Lifecycle state."
    )
    uptime_s: F64 = Field(ge=0.0, description="Time since the instance started, s.")
    counters: dict[ChunkName, Count] = Field(
        default_factory=dict,
        max_length=256,
        description="Monotonic counters (frames_in, frames_out, rejected, dropped, ...).",
    )
    latency_p50_ms: F64 | None = Field(default=None, ge=0.0, description="Median latency, ms.")
    latency_p99_ms: F64 | None = Field(
        default=None, ge=0.0, description="99th-percentile latency, ms."
    )
    latency_max_ms: F64 | None = Field(default=None, ge=0.0, description="Largest latency, ms.")


MESSAGE_TYPES: tuple[type[Header], ...] = (
    NavMsg,
    RadarFrameMsg,
    CameraFrameMsg,
    FrameBundleMsg,
    ChartMsg,
    SensorConfigMsg,
    AzimuthModelMsg,
    IpmParamsMsg,
    CalibStateMsg,
    CalibEventMsg,
    FusedObjectsMsg,
    TracksMsg,
    ErrorMsg,
    StatusMsg,
)
"""Every public message, in documentation order."""

MESSAGE_BY_SCHEMA: dict[str, type[Header]] = {m.SCHEMA: m for m in MESSAGE_TYPES}
