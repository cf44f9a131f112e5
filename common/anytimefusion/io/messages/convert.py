"""Core types (:mod:`anytimefusion.method.frames`) to wire messages and back.

Round trips ``core -> message -> core`` are exact, with these documented exceptions:

* radar contours travel as float32 (``contour_vessel_f32``): a float64 contour comes back
  rounded to float32 (about 30 micrometres at 500 m); contours that are already float32 values
  come back exactly. Every other float travels as float64 (MessagePack float 64): exact.
* Label images are PNG (lossless): bit-exact.
* Optional floats that the core marks "unknown" with NaN (``AzimuthModel.rmse_deg``,
  ``IpmParams.cost``, ``Track.cpa_m``/``tcpa_s``) travel as ``None`` and come back as NaN; an
  infinite value there also travels as ``None`` (and so comes back as NaN).
* Latitude/longitude are added on the way out (``geometry.map_to_wgs84``) and dropped on the
  way in (the core keeps map metres).

Messages and core types name their shared fields alike; a conversion copies those and spells
out only what differs.

A core value that cannot be a message (NaN where a finite number is required, a camera name
that is not a key chunk, ...) raises :class:`~anytimefusion.errors.SchemaError` naming the field.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Iterable
from typing import Any, Required, TypedDict, TypeVar, Unpack

import numpy as np
from pydantic import ValidationError

from anytimefusion.errors import InvalidInput, SchemaError
from anytimefusion.io.chart import check_land_polygons
from anytimefusion.io.messages.codec import describe
from anytimefusion.io.messages.limits import DEFAULT_LIMITS, Limits
from anytimefusion.io.messages.models import (
    AzimuthModelMsg,
    CameraConfigMsg,
    CameraFrameMsg,
    CameraIntrinsicsMsg,
    CameraObjectMsg,
    CameraRefMsg,
    ChartBuoyMsg,
    ChartMsg,
    FrameBundleMsg,
    FusedObjectMsg,
    FusedObjectsMsg,
    IpmParamsMsg,
    LabelImage,
    NavMsg,
    RadarConfigMsg,
    RadarFrameMsg,
    RadarObjectMsg,
    SensorConfigMsg,
    TrackMsg,
    TracksMsg,
    WireModel,
)
from anytimefusion.method.frames import (
    AzimuthModel,
    CameraConfig,
    CameraFrame,
    CameraIntrinsics,
    CameraObject,
    Chart,
    ChartBuoy,
    Frame,
    FusedObject,
    IpmParams,
    NavSample,
    RadarConfig,
    RadarFrame,
    RadarObject,
    SensorConfig,
    Track,
    UInt8Array,
)
from anytimefusion.method.geometry import map_to_wgs84

T = TypeVar("T")
W = TypeVar("W", bound=WireModel)


class HeaderFields(TypedDict, total=False):
    """Header fields a conversion passes to the message; ``stamp_ns`` defaults to the core
    value's own stamp where it has one."""

    source: Required[str]
    seq: int
    stamp_ns: int
    received_ns: int


@functools.cache
def _names(cls: Any, model: type[WireModel] | None = None) -> tuple[str, ...]:
    """The field names of a core dataclass or named tuple (those ``model`` has too, if given)."""
    names = cls._fields if issubclass(cls, tuple) else [f.name for f in dataclasses.fields(cls)]
    return tuple(n for n in names if model is None or n in model.model_fields)


def _build(model: type[W], core: Any = None, **fields: Any) -> W:
    """Validate ``model`` from the fields of ``core`` that it shares and ``fields`` (which take
    precedence), turning a validation error into a ``SchemaError``."""
    if core is not None:
        fields = {n: getattr(core, n) for n in _names(core.__class__, model)} | fields
    try:
        return model(**fields)
    except ValidationError as exc:
        raise SchemaError(f"cannot build {model.__name__}: {describe(exc)}") from exc


def _core(cls: type[T], msg: WireModel, **fields: Any) -> T:
    """The core value ``cls`` from the same-named fields of ``msg`` and ``fields`` (which take
    precedence)."""
    names: tuple[str, ...] = _names(cls)  # type: ignore[arg-type]  # a class is hashable
    return cls(**{n: getattr(msg, n) for n in names if n not in fields}, **fields)


def _opt(value: float) -> float | None:
    """NaN/inf (the core's "unknown") -> None."""
    return float(value) if math.isfinite(value) else None


def _nan(value: float | None) -> float:
    return float("nan") if value is None else float(value)


def _floats(values: Iterable[Any]) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


def _latlon(
    x_m: Iterable[float], y_m: Iterable[float], ref_lat_deg: float, ref_lon_deg: float
) -> tuple[list[float], list[float]]:
    # a position that is not finite maps to NaN, which the schema then rejects with its own
    # error; NumPy's warning on the way (np.mod of inf) is not that error
    with np.errstate(invalid="ignore"):
        lat, lon = map_to_wgs84(
            np.asarray(list(x_m), dtype=np.float64),
            np.asarray(list(y_m), dtype=np.float64),
            ref_lat_deg,
            ref_lon_deg,
        )
    return [float(v) for v in np.atleast_1d(lat)], [float(v) for v in np.atleast_1d(lon)]


# ------------------------------------------------------------------------------ navigation
def nav_to_msg(nav: NavSample, **header: Unpack[HeaderFields]) -> NavMsg:
    """``NavSample`` -> ``NavMsg`` (``stamp_ns`` is the sample's time)."""
    return _build(NavMsg, nav, **header)


def nav_from_msg(msg: NavMsg) -> NavSample:
    """``NavMsg`` -> ``NavSample``."""
    return _core(NavSample, msg)


# ------------------------------------------------------------------------------ radar
def contour_to_bytes(contour_vessel: np.ndarray) -> bytes:
    """``(N, 2)`` contour -> little-endian float32 bytes (row-major)."""
    a = np.asarray(contour_vessel, dtype=np.float64)
    if a.size == 0:
        return b""
    if a.ndim != 2 or a.shape[1] != 2:
        raise SchemaError(f"contour must have shape (N, 2), got {a.shape}")
    return np.ascontiguousarray(a, dtype="<f4").tobytes()


def radar_object_to_msg(obj: RadarObject) -> RadarObjectMsg:
    return _build(RadarObjectMsg, obj, contour_vessel_f32=contour_to_bytes(obj.contour_vessel))


def radar_object_from_msg(msg: RadarObjectMsg) -> RadarObject:
    return _core(RadarObject, msg, contour_vessel=msg.contour_vessel())


def _label_image(array: np.ndarray, what: str) -> LabelImage:
    a = np.asarray(array)
    if a.dtype != np.uint8 or a.ndim != 2 or a.size == 0:
        raise SchemaError(
            f"{what} image must be a non-empty 2-D uint8 array, got {a.dtype} {a.shape}"
        )
    return LabelImage.from_array(a)


def radar_frame_to_msg(frame: RadarFrame, **header: Unpack[HeaderFields]) -> RadarFrameMsg:
    """``RadarFrame`` -> ``RadarFrameMsg`` (the image is PNG-encoded)."""
    return _build(
        RadarFrameMsg,
        frame,
        image=_label_image(frame.image, "radar"),
        objects=tuple(radar_object_to_msg(o) for o in frame.objects),
        **header,
    )


#: the image of a frame part whose PNG was not decoded: an empty ``(0, 0) uint8`` array
NO_IMAGE: UInt8Array = np.zeros((0, 0), dtype=np.uint8)
NO_IMAGE.setflags(write=False)


def radar_frame_from_msg(
    msg: RadarFrameMsg, limits: Limits = DEFAULT_LIMITS, image: bool = True
) -> RadarFrame:
    """``RadarFrameMsg`` -> ``RadarFrame``; the image array is read-only (decoded once). With
    ``image=False`` the PNG is not decoded and the frame carries :data:`NO_IMAGE` (for
    consumers that read only the radar objects)."""
    return RadarFrame(
        stamp_ns=msg.stamp_ns,
        image=msg.image.pixels(limits) if image else NO_IMAGE,
        objects=tuple(radar_object_from_msg(o) for o in msg.objects),
    )


# ------------------------------------------------------------------------------ camera
def camera_object_to_msg(obj: CameraObject) -> CameraObjectMsg:
    return _build(CameraObjectMsg, obj, box_uv=_floats(obj.box_uv))


def camera_object_from_msg(msg: CameraObjectMsg) -> CameraObject:
    return _core(CameraObject, msg)


def camera_frame_to_msg(frame: CameraFrame, **header: Unpack[HeaderFields]) -> CameraFrameMsg:
    """``CameraFrame`` -> ``CameraFrameMsg`` (the image is PNG-encoded)."""
    return _build(
        CameraFrameMsg,
        frame,
        image=_label_image(frame.image, f"camera {frame.camera!r}"),
        objects=tuple(camera_object_to_msg(o) for o in frame.objects),
        **header,
    )


def camera_frame_from_msg(
    msg: CameraFrameMsg, limits: Limits = DEFAULT_LIMITS, image: bool = True
) -> CameraFrame:
    """``CameraFrameMsg`` -> ``CameraFrame``; the image array is read-only (decoded once).

    With ``image=False`` the PNG is not decoded and the frame carries :data:`NO_IMAGE` (for
    consumers that read only the boxes).
    """
    return CameraFrame(
        camera=msg.camera,
        stamp_ns=msg.stamp_ns,
        image=msg.image.pixels(limits) if image else NO_IMAGE,
        objects=tuple(camera_object_from_msg(o) for o in msg.objects),
    )


# ------------------------------------------------------------------------------ bundle
def frame_to_msg(frame: Frame, **header: Unpack[HeaderFields]) -> FrameBundleMsg:
    """``Frame`` -> ``FrameBundleMsg``: the parts share ``source``, ``seq``, ``received_ns``.

    Cameras are sent in the order of ``frame.cameras``; the dictionary key must equal each
    camera frame's ``camera``.
    """
    for name, cam in frame.cameras.items():
        if name != cam.camera:
            raise SchemaError(f"frame.cameras key {name!r} differs from its camera {cam.camera!r}")
    return _build(
        FrameBundleMsg,
        frame,
        nav=nav_to_msg(frame.nav, **header),
        radar=radar_frame_to_msg(frame.radar, **header),
        cameras=tuple(camera_frame_to_msg(c, **header) for c in frame.cameras.values()),
        **header,
    )


def frame_from_msg(
    msg: FrameBundleMsg,
    limits: Limits = DEFAULT_LIMITS,
    camera_images: bool = True,
    radar_image: bool = True,
) -> Frame:
    """``FrameBundleMsg`` -> ``Frame`` (cameras keyed by name, in message order).

    ``camera_images=False`` leaves the camera PNGs undecoded (:data:`NO_IMAGE` in their place),
    for Stage IV and the calibration, which read only the boxes; ``radar_image=False`` the
    radar PNG, for the calibration, which reads only the radar objects. Pair either with
    ``Limits(decode_images=False)`` in ``decode`` (which otherwise decodes every image while
    validating).
    """
    return Frame(
        index=msg.index,
        stamp_ns=msg.stamp_ns,
        nav=nav_from_msg(msg.nav),
        radar=radar_frame_from_msg(msg.radar, limits, radar_image),
        cameras={c.camera: camera_frame_from_msg(c, limits, camera_images) for c in msg.cameras},
    )


# ------------------------------------------------------------------------------ chart
def chart_to_msg(
    chart: Chart,
    *,
    ref_lat_deg: float | None = None,
    ref_lon_deg: float | None = None,
    **header: Unpack[HeaderFields],
) -> ChartMsg:
    """``Chart`` -> ``ChartMsg`` (land polygons as lists of ``(x_m, y_m)`` float64 pairs)."""
    polygons = []
    for i, poly in enumerate(chart.land_polygons_map):
        a = np.asarray(poly, dtype=np.float64)
        if a.size and (a.ndim != 2 or a.shape[1] != 2):
            raise SchemaError(f"land polygon {i} must have shape (M, 2), got {a.shape}")
        polygons.append(tuple((float(x), float(y)) for x, y in a.reshape(-1, 2)))
    return _build(
        ChartMsg,
        buoys=tuple(_build(ChartBuoyMsg, b) for b in chart.buoys),
        land_polygons_map=tuple(polygons),
        ref_lat_deg=ref_lat_deg,
        ref_lon_deg=ref_lon_deg,
        **header,
    )


def chart_from_msg(msg: ChartMsg) -> Chart:
    """``ChartMsg`` -> ``Chart`` (each land polygon an ``(M, 2) float64`` array); a land
    polygon that is not valid (self-intersecting, degenerate) raises ``SchemaError`` naming its
    index and the reason."""
    polygons = tuple(np.array(p, dtype=np.float64).reshape(-1, 2) for p in msg.land_polygons_map)
    try:
        check_land_polygons(polygons)
    except InvalidInput as exc:
        raise SchemaError(f"ChartMsg: land_polygons_map: {exc}") from exc
    return Chart(buoys=tuple(_core(ChartBuoy, b) for b in msg.buoys), land_polygons_map=polygons)


# ------------------------------------------------------------------------------ sensors
def _camera_config_to_msg(cam: CameraConfig) -> CameraConfigMsg:
    intr = cam.intrinsics
    return _build(
        CameraConfigMsg,
        cam,
        intrinsics=_build(CameraIntrinsicsMsg, intr, dist=_floats(intr.dist)),
        position_m=_floats(cam.position_m),
    )


def _camera_config_from_msg(msg: CameraConfigMsg) -> CameraConfig:
    return _core(CameraConfig, msg, intrinsics=_core(CameraIntrinsics, msg.intrinsics))


def sensor_config_to_msg(sensors: SensorConfig, **header: Unpack[HeaderFields]) -> SensorConfigMsg:
    """``SensorConfig`` -> ``SensorConfigMsg``."""
    r = sensors.radar
    return _build(
        SensorConfigMsg,
        sensors,
        cameras=tuple(_camera_config_to_msg(c) for c in sensors.cameras),
        radar=_build(RadarConfigMsg, r, position_m=_floats(r.position_m)),
        **header,
    )


def sensor_config_from_msg(msg: SensorConfigMsg) -> SensorConfig:
    """``SensorConfigMsg`` -> ``SensorConfig``."""
    return _core(
        SensorConfig,
        msg,
        cameras=tuple(_camera_config_from_msg(c) for c in msg.cameras),
        radar=_core(RadarConfig, msg.radar),
    )


# ------------------------------------------------------------------------------ calibration
def azimuth_model_to_msg(
    model: AzimuthModel, *, version: int, fingerprint: str, **header: Unpack[HeaderFields]
) -> AzimuthModelMsg:
    """``AzimuthModel`` -> ``AzimuthModelMsg`` for the camera of ``fingerprint``
    (``method.calibration.camera_fingerprint``; NaN ``rmse_deg`` -> ``None``)."""
    return _build(
        AzimuthModelMsg,
        model,
        version=version,
        fingerprint=fingerprint,
        coeffs=_floats(model.coeffs),
        v_coeffs=_floats(model.v_coeffs),
        converged=bool(model.converged),
        rmse_deg=_opt(model.rmse_deg),
        **header,
    )


def azimuth_model_from_msg(msg: AzimuthModelMsg) -> AzimuthModel:
    """``AzimuthModelMsg`` -> ``AzimuthModel`` (``None`` ``rmse_deg`` -> NaN)."""
    return _core(AzimuthModel, msg, rmse_deg=_nan(msg.rmse_deg))


def ipm_params_to_msg(
    params: IpmParams, *, version: int, fingerprint: str, **header: Unpack[HeaderFields]
) -> IpmParamsMsg:
    """``IpmParams`` -> ``IpmParamsMsg`` for the camera of ``fingerprint`` (``stamp_ns`` is
    ``params.stamp_ns``)."""
    return _build(
        IpmParamsMsg,
        params,
        version=version,
        fingerprint=fingerprint,
        cost=_opt(params.cost),
        sigma_deg=_opt(params.sigma_deg),
        **header,
    )


def ipm_params_from_msg(msg: IpmParamsMsg) -> IpmParams:
    """``IpmParamsMsg`` -> ``IpmParams`` (``None`` ``cost``/``sigma_deg`` -> NaN)."""
    return _core(IpmParams, msg, cost=_nan(msg.cost), sigma_deg=_nan(msg.sigma_deg))


# ------------------------------------------------------------------------------ fusion
def fused_objects_to_msg(
    objects: Iterable[FusedObject],
    *,
    frame_index: int,
    ref_lat_deg: float,
    ref_lon_deg: float,
    **header: Unpack[HeaderFields],
) -> FusedObjectsMsg:
    """Stage IV objects -> ``FusedObjectsMsg``, adding WGS-84 lat/lon of each map position."""
    objs = tuple(objects)
    lat, lon = _latlon((o.x_m for o in objs), (o.y_m for o in objs), ref_lat_deg, ref_lon_deg)
    return _build(
        FusedObjectsMsg,
        frame_index=frame_index,
        ref_lat_deg=ref_lat_deg,
        ref_lon_deg=ref_lon_deg,
        objects=tuple(
            _build(
                FusedObjectMsg,
                o,
                lat_deg=la,
                lon_deg=lo,
                camera_refs=tuple(
                    _build(CameraRefMsg, camera=cam, object_id=oid) for cam, oid in o.camera_refs
                ),
            )
            for o, la, lo in zip(objs, lat, lon, strict=True)
        ),
        **header,
    )


def fused_objects_from_msg(msg: FusedObjectsMsg) -> tuple[FusedObject, ...]:
    """``FusedObjectsMsg`` -> the Stage IV objects (lat/lon dropped)."""
    return tuple(
        _core(FusedObject, o, camera_refs=tuple((r.camera, r.object_id) for r in o.camera_refs))
        for o in msg.objects
    )


# ------------------------------------------------------------------------------ tracks
def tracks_to_msg(
    tracks: Iterable[Track],
    *,
    ref_lat_deg: float,
    ref_lon_deg: float,
    **header: Unpack[HeaderFields],
) -> TracksMsg:
    """Tracks -> ``TracksMsg``, adding WGS-84 lat/lon (NaN/inf ``cpa_m``/``tcpa_s`` -> None)."""
    trs = tuple(tracks)
    lat, lon = _latlon((t.x_m for t in trs), (t.y_m for t in trs), ref_lat_deg, ref_lon_deg)
    return _build(
        TracksMsg,
        ref_lat_deg=ref_lat_deg,
        ref_lon_deg=ref_lon_deg,
        tracks=tuple(
            _build(TrackMsg, t, lat_deg=la, lon_deg=lo, cpa_m=_opt(t.cpa_m), tcpa_s=_opt(t.tcpa_s))
            for t, la, lo in zip(trs, lat, lon, strict=True)
        ),
        **header,
    )


def tracks_from_msg(msg: TracksMsg) -> tuple[Track, ...]:
    """``TracksMsg`` -> tracks (lat/lon dropped; ``None`` ``cpa_m``/``tcpa_s`` -> NaN)."""
    return tuple(_core(Track, t, cpa_m=_nan(t.cpa_m), tcpa_s=_nan(t.tcpa_s)) for t in msg.tracks)
