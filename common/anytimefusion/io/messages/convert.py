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

A core value that cannot be a message (NaN where a finite number is required, a camera name
that is not a key chunk, ...) raises :class:`~anytimefusion.errors.SchemaError` naming the field.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

import numpy as np
from pydantic import ValidationError

from anytimefusion.errors import SchemaError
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
    Header,
    IpmParamsMsg,
    LabelImage,
    NavMsg,
    RadarConfigMsg,
    RadarFrameMsg,
    RadarObjectMsg,
    SensorConfigMsg,
    TrackMsg,
    TracksMsg,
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


def _build(factory: Callable[..., T], **fields: Any) -> T:
    """Construct a message, turning a validation error into a ``SchemaError``."""
    try:
        return factory(**fields)
    except ValidationError as exc:
        errs = exc.errors(include_url=False, include_input=False)[:3]
        detail = "; ".join(
            f"{'.'.join(map(str, e['loc'])) or '<message>'}: {e['msg']}" for e in errs
        )
        name = getattr(factory, "__name__", str(factory))
        raise SchemaError(f"cannot build {name}: {detail}") from exc


def _opt(value: float) -> float | None:
    """NaN/inf (the core's "unknown") -> None."""
    return float(value) if math.isfinite(value) else None


def _nan(value: float | None) -> float:
    return float("nan") if value is None else float(value)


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
def nav_to_msg(nav: NavSample, *, source: str, seq: int = 0, received_ns: int = 0) -> NavMsg:
    """``NavSample`` -> ``NavMsg`` (``stamp_ns`` is the sample's time)."""
    return _build(
        NavMsg,
        source=source,
        seq=seq,
        stamp_ns=nav.stamp_ns,
        received_ns=received_ns,
        x_m=nav.x_m,
        y_m=nav.y_m,
        heading_deg=nav.heading_deg,
        sog_mps=nav.sog_mps,
        cog_deg=nav.cog_deg,
    )


def nav_from_msg(msg: NavMsg) -> NavSample:
    """``NavMsg`` -> ``NavSample``."""
    return NavSample(
        stamp_ns=msg.stamp_ns,
        x_m=msg.x_m,
        y_m=msg.y_m,
        heading_deg=msg.heading_deg,
        sog_mps=msg.sog_mps,
        cog_deg=msg.cog_deg,
    )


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
    return _build(
        RadarObjectMsg,
        object_id=obj.object_id,
        range_m=obj.range_m,
        azimuth_deg=obj.azimuth_deg,
        area_m2=obj.area_m2,
        class_id=obj.class_id,
        contour_vessel_f32=contour_to_bytes(obj.contour_vessel),
    )


def radar_object_from_msg(
    msg: RadarObjectMsg, contour_vessel: np.ndarray | None = None
) -> RadarObject:
    """``RadarObjectMsg`` -> ``RadarObject``; ``contour_vessel``, when given, is its contour
    already converted (``RadarFrameMsg.contours_vessel`` converts a frame's in one pass)."""
    return RadarObject(
        object_id=msg.object_id,
        range_m=msg.range_m,
        azimuth_deg=msg.azimuth_deg,
        contour_vessel=msg.contour_vessel() if contour_vessel is None else contour_vessel,
        area_m2=msg.area_m2,
        class_id=msg.class_id,
    )


def _label_image(array: np.ndarray, what: str) -> LabelImage:
    a = np.asarray(array)
    if a.dtype != np.uint8 or a.ndim != 2 or a.size == 0:
        raise SchemaError(
            f"{what} image must be a non-empty 2-D uint8 array, got {a.dtype} {a.shape}"
        )
    return LabelImage.from_array(a)


def radar_frame_to_msg(
    frame: RadarFrame, *, source: str, seq: int = 0, received_ns: int = 0
) -> RadarFrameMsg:
    """``RadarFrame`` -> ``RadarFrameMsg`` (the image is PNG-encoded)."""
    return _build(
        RadarFrameMsg,
        source=source,
        seq=seq,
        stamp_ns=frame.stamp_ns,
        received_ns=received_ns,
        image=_label_image(frame.image, "radar"),
        objects=tuple(radar_object_to_msg(o) for o in frame.objects),
    )


def radar_frame_from_msg(msg: RadarFrameMsg, limits: Limits = DEFAULT_LIMITS) -> RadarFrame:
    """``RadarFrameMsg`` -> ``RadarFrame``; the image array is read-only (decoded once)."""
    image = msg.image.pixels(limits)
    contours = msg.contours_vessel()
    # radar_object_from_msg(o, c) for each object, without a call per object (200-object frames)
    objects = tuple(
        RadarObject(o.object_id, o.range_m, o.azimuth_deg, c, o.area_m2, o.class_id)
        for o, c in zip(msg.objects, contours, strict=True)
    )
    return RadarFrame(stamp_ns=msg.stamp_ns, image=image, objects=objects)


# ------------------------------------------------------------------------------ camera
def camera_object_to_msg(obj: CameraObject) -> CameraObjectMsg:
    return _build(
        CameraObjectMsg,
        object_id=obj.object_id,
        box_uv=tuple(float(v) for v in obj.box_uv),
        class_id=obj.class_id,
        score=obj.score,
    )


def camera_object_from_msg(msg: CameraObjectMsg) -> CameraObject:
    return CameraObject(
        object_id=msg.object_id, box_uv=msg.box_uv, class_id=msg.class_id, score=msg.score
    )


def camera_frame_to_msg(
    frame: CameraFrame, *, source: str, seq: int = 0, received_ns: int = 0
) -> CameraFrameMsg:
    """``CameraFrame`` -> ``CameraFrameMsg`` (the image is PNG-encoded)."""
    return _build(
        CameraFrameMsg,
        source=source,
        seq=seq,
        stamp_ns=frame.stamp_ns,
        received_ns=received_ns,
        camera=frame.camera,
        image=_label_image(frame.image, f"camera {frame.camera!r}"),
        objects=tuple(camera_object_to_msg(o) for o in frame.objects),
    )


NO_IMAGE: UInt8Array = np.zeros((0, 0), dtype=np.uint8)
NO_IMAGE.setflags(write=False)


def camera_frame_from_msg(
    msg: CameraFrameMsg, limits: Limits = DEFAULT_LIMITS, image: bool = True
) -> CameraFrame:
    """``CameraFrameMsg`` -> ``CameraFrame``; the image array is read-only (decoded once).

    With ``image=False`` the PNG is not decoded and the frame carries :data:`NO_IMAGE`, an
    empty ``(0, 0) uint8`` array (for consumers that read only the boxes).
    """
    return CameraFrame(
        camera=msg.camera,
        stamp_ns=msg.stamp_ns,
        image=msg.image.pixels(limits) if image else NO_IMAGE,
        objects=tuple(camera_object_from_msg(o) for o in msg.objects),
    )


# ------------------------------------------------------------------------------ bundle
def frame_to_msg(
    frame: Frame, *, source: str, seq: int = 0, received_ns: int = 0
) -> FrameBundleMsg:
    """``Frame`` -> ``FrameBundleMsg``: the parts share ``source``, ``seq``, ``received_ns``.

    Cameras are sent in the order of ``frame.cameras``; the dictionary key must equal each
    camera frame's ``camera``.
    """
    for name, cam in frame.cameras.items():
        if name != cam.camera:
            raise SchemaError(f"frame.cameras key {name!r} differs from its camera {cam.camera!r}")
    hdr: dict[str, Any] = {"source": source, "seq": seq, "received_ns": received_ns}
    return _build(
        FrameBundleMsg,
        stamp_ns=frame.stamp_ns,
        index=frame.index,
        nav=nav_to_msg(frame.nav, **hdr),
        radar=radar_frame_to_msg(frame.radar, **hdr),
        cameras=tuple(camera_frame_to_msg(c, **hdr) for c in frame.cameras.values()),
        **hdr,
    )


def frame_from_msg(
    msg: FrameBundleMsg, limits: Limits = DEFAULT_LIMITS, camera_images: bool = True
) -> Frame:
    """``FrameBundleMsg`` -> ``Frame`` (cameras keyed by name, in message order).

    ``camera_images=False`` leaves the camera PNGs undecoded (:data:`NO_IMAGE` in their place):
    Stage IV and the calibration read only the boxes, and the two camera PNGs are most of the
    decoding time of a bundle. Pair it with ``Limits(decode_images=False)`` in ``decode`` (which
    otherwise decodes every image while validating).
    """
    return Frame(
        index=msg.index,
        stamp_ns=msg.stamp_ns,
        nav=nav_from_msg(msg.nav),
        radar=radar_frame_from_msg(msg.radar, limits),
        cameras={c.camera: camera_frame_from_msg(c, limits, camera_images) for c in msg.cameras},
    )


# ------------------------------------------------------------------------------ chart
def chart_to_msg(
    chart: Chart,
    *,
    source: str,
    stamp_ns: int,
    seq: int = 0,
    received_ns: int = 0,
    ref_lat_deg: float | None = None,
    ref_lon_deg: float | None = None,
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
        source=source,
        seq=seq,
        stamp_ns=stamp_ns,
        received_ns=received_ns,
        buoys=tuple(
            _build(ChartBuoyMsg, buoy_id=b.buoy_id, x_m=b.x_m, y_m=b.y_m) for b in chart.buoys
        ),
        land_polygons_map=tuple(polygons),
        ref_lat_deg=ref_lat_deg,
        ref_lon_deg=ref_lon_deg,
    )


def chart_from_msg(msg: ChartMsg) -> Chart:
    """``ChartMsg`` -> ``Chart`` (each land polygon an ``(M, 2) float64`` array)."""
    return Chart(
        buoys=tuple(ChartBuoy(buoy_id=b.buoy_id, x_m=b.x_m, y_m=b.y_m) for b in msg.buoys),
        land_polygons_map=tuple(
            np.array(p, dtype=np.float64).reshape(-1, 2) for p in msg.land_polygons_map
        ),
    )


# ------------------------------------------------------------------------------ sensors
def _camera_config_to_msg(cam: CameraConfig) -> CameraConfigMsg:
    intr = cam.intrinsics
    return _build(
        CameraConfigMsg,
        name=cam.name,
        intrinsics=_build(
            CameraIntrinsicsMsg,
            width=intr.width,
            height=intr.height,
            fx=intr.fx,
            fy=intr.fy,
            cx=intr.cx,
            cy=intr.cy,
            dist=tuple(float(d) for d in intr.dist),
            model=intr.model,
        ),
        position_m=tuple(float(p) for p in cam.position_m),
        nominal_yaw_deg=cam.nominal_yaw_deg,
        hfov_deg=cam.hfov_deg,
    )


def _camera_config_from_msg(msg: CameraConfigMsg) -> CameraConfig:
    i = msg.intrinsics
    return CameraConfig(
        name=msg.name,
        intrinsics=CameraIntrinsics(
            width=i.width,
            height=i.height,
            fx=i.fx,
            fy=i.fy,
            cx=i.cx,
            cy=i.cy,
            dist=i.dist,
            model=i.model,
        ),
        position_m=msg.position_m,
        nominal_yaw_deg=msg.nominal_yaw_deg,
        hfov_deg=msg.hfov_deg,
    )


def sensor_config_to_msg(
    sensors: SensorConfig, *, source: str, stamp_ns: int, seq: int = 0, received_ns: int = 0
) -> SensorConfigMsg:
    """``SensorConfig`` -> ``SensorConfigMsg``."""
    r = sensors.radar
    return _build(
        SensorConfigMsg,
        source=source,
        seq=seq,
        stamp_ns=stamp_ns,
        received_ns=received_ns,
        vessel=sensors.vessel,
        cameras=tuple(_camera_config_to_msg(c) for c in sensors.cameras),
        radar=_build(
            RadarConfigMsg,
            range_m=r.range_m,
            n_azimuth=r.n_azimuth,
            n_range=r.n_range,
            beamwidth_deg=r.beamwidth_deg,
            scan_period_s=r.scan_period_s,
            position_m=tuple(float(p) for p in r.position_m),
        ),
        ref_lat_deg=sensors.ref_lat_deg,
        ref_lon_deg=sensors.ref_lon_deg,
    )


def sensor_config_from_msg(msg: SensorConfigMsg) -> SensorConfig:
    """``SensorConfigMsg`` -> ``SensorConfig``."""
    r = msg.radar
    return SensorConfig(
        vessel=msg.vessel,
        cameras=tuple(_camera_config_from_msg(c) for c in msg.cameras),
        radar=RadarConfig(
            range_m=r.range_m,
            n_azimuth=r.n_azimuth,
            n_range=r.n_range,
            beamwidth_deg=r.beamwidth_deg,
            scan_period_s=r.scan_period_s,
            position_m=r.position_m,
        ),
        ref_lat_deg=msg.ref_lat_deg,
        ref_lon_deg=msg.ref_lon_deg,
    )


# ------------------------------------------------------------------------------ calibration
def azimuth_model_to_msg(
    model: AzimuthModel,
    *,
    version: int,
    source: str,
    stamp_ns: int,
    seq: int = 0,
    received_ns: int = 0,
) -> AzimuthModelMsg:
    """``AzimuthModel`` -> ``AzimuthModelMsg`` (NaN ``rmse_deg`` -> ``None``)."""
    return _build(
        AzimuthModelMsg,
        source=source,
        seq=seq,
        stamp_ns=stamp_ns,
        received_ns=received_ns,
        camera=model.camera,
        version=version,
        width=model.width,
        height=model.height,
        coeffs=tuple(float(c) for c in model.coeffs),
        v_coeffs=tuple(float(c) for c in model.v_coeffs),
        inliers=model.inliers,
        outliers=model.outliers,
        converged=bool(model.converged),
        rmse_deg=_opt(model.rmse_deg),
    )


def azimuth_model_from_msg(msg: AzimuthModelMsg) -> AzimuthModel:
    """``AzimuthModelMsg`` -> ``AzimuthModel`` (``None`` ``rmse_deg`` -> NaN)."""
    return AzimuthModel(
        camera=msg.camera,
        width=msg.width,
        coeffs=msg.coeffs,
        inliers=msg.inliers,
        outliers=msg.outliers,
        converged=msg.converged,
        rmse_deg=_nan(msg.rmse_deg),
        height=msg.height,
        v_coeffs=msg.v_coeffs,
    )


def ipm_params_to_msg(
    params: IpmParams, *, version: int, source: str, seq: int = 0, received_ns: int = 0
) -> IpmParamsMsg:
    """``IpmParams`` -> ``IpmParamsMsg`` (``stamp_ns`` is ``params.stamp_ns``)."""
    return _build(
        IpmParamsMsg,
        source=source,
        seq=seq,
        stamp_ns=params.stamp_ns,
        received_ns=received_ns,
        camera=params.camera,
        version=version,
        roll_deg=params.roll_deg,
        pitch_deg=params.pitch_deg,
        yaw_deg=params.yaw_deg,
        cost=_opt(params.cost),
        n_rays=params.n_rays,
    )


def ipm_params_from_msg(msg: IpmParamsMsg) -> IpmParams:
    """``IpmParamsMsg`` -> ``IpmParams`` (``None`` ``cost`` -> NaN)."""
    return IpmParams(
        camera=msg.camera,
        roll_deg=msg.roll_deg,
        pitch_deg=msg.pitch_deg,
        yaw_deg=msg.yaw_deg,
        cost=_nan(msg.cost),
        n_rays=msg.n_rays,
        stamp_ns=msg.stamp_ns,
    )


# ------------------------------------------------------------------------------ fusion
def fused_objects_to_msg(
    objects: Iterable[FusedObject],
    *,
    frame_index: int,
    ref_lat_deg: float,
    ref_lon_deg: float,
    source: str,
    stamp_ns: int,
    seq: int = 0,
    received_ns: int = 0,
) -> FusedObjectsMsg:
    """Stage IV objects -> ``FusedObjectsMsg``, adding WGS-84 lat/lon of each map position."""
    objs = tuple(objects)
    lat, lon = _latlon((o.x_m for o in objs), (o.y_m for o in objs), ref_lat_deg, ref_lon_deg)
    return _build(
        FusedObjectsMsg,
        source=source,
        seq=seq,
        stamp_ns=stamp_ns,
        received_ns=received_ns,
        frame_index=frame_index,
        ref_lat_deg=ref_lat_deg,
        ref_lon_deg=ref_lon_deg,
        objects=tuple(
            _build(
                FusedObjectMsg,
                kind=o.kind,
                fwd_m=o.fwd_m,
                stbd_m=o.stbd_m,
                x_m=o.x_m,
                y_m=o.y_m,
                lat_deg=la,
                lon_deg=lo,
                range_m=o.range_m,
                azimuth_deg=o.azimuth_deg,
                class_id=o.class_id,
                camera_refs=tuple(
                    _build(CameraRefMsg, camera=cam, object_id=oid) for cam, oid in o.camera_refs
                ),
                radar_id=o.radar_id,
                score=o.score,
            )
            for o, la, lo in zip(objs, lat, lon, strict=True)
        ),
    )


def fused_objects_from_msg(msg: FusedObjectsMsg) -> tuple[FusedObject, ...]:
    """``FusedObjectsMsg`` -> the Stage IV objects (lat/lon dropped)."""
    return tuple(
        FusedObject(
            kind=o.kind,
            fwd_m=o.fwd_m,
            stbd_m=o.stbd_m,
            x_m=o.x_m,
            y_m=o.y_m,
            range_m=o.range_m,
            azimuth_deg=o.azimuth_deg,
            class_id=o.class_id,
            camera_refs=tuple((r.camera, r.object_id) for r in o.camera_refs),
            radar_id=o.radar_id,
            score=o.score,
        )
        for o in msg.objects
    )


# ------------------------------------------------------------------------------ tracks
def tracks_to_msg(
    tracks: Iterable[Track],
    *,
    ref_lat_deg: float,
    ref_lon_deg: float,
    source: str,
    stamp_ns: int,
    seq: int = 0,
    received_ns: int = 0,
) -> TracksMsg:
    """Tracks -> ``TracksMsg``, adding WGS-84 lat/lon (NaN/inf ``cpa_m``/``tcpa_s`` -> None)."""
    trs = tuple(tracks)
    lat, lon = _latlon((t.x_m for t in trs), (t.y_m for t in trs), ref_lat_deg, ref_lon_deg)
    return _build(
        TracksMsg,
        source=source,
        seq=seq,
        stamp_ns=stamp_ns,
        received_ns=received_ns,
        ref_lat_deg=ref_lat_deg,
        ref_lon_deg=ref_lon_deg,
        tracks=tuple(
            _build(
                TrackMsg,
                track_id=t.track_id,
                status=t.status,
                sensors=t.sensors,
                class_id=t.class_id,
                x_m=t.x_m,
                y_m=t.y_m,
                lat_deg=la,
                lon_deg=lo,
                course_deg=t.course_deg,
                speed_mps=t.speed_mps,
                range_m=t.range_m,
                bearing_deg=t.bearing_deg,
                cpa_m=_opt(t.cpa_m),
                tcpa_s=_opt(t.tcpa_s),
                position_sigma_m=t.position_sigma_m,
                hits=t.hits,
                age_scans=t.age_scans,
                stamp_ns=t.stamp_ns,
            )
            for t, la, lo in zip(trs, lat, lon, strict=True)
        ),
    )


def tracks_from_msg(msg: TracksMsg) -> tuple[Track, ...]:
    """``TracksMsg`` -> tracks (lat/lon dropped; ``None`` ``cpa_m``/``tcpa_s`` -> NaN)."""
    return tuple(
        Track(
            track_id=t.track_id,
            status=t.status,
            sensors=t.sensors,
            class_id=t.class_id,
            x_m=t.x_m,
            y_m=t.y_m,
            course_deg=t.course_deg,
            speed_mps=t.speed_mps,
            range_m=t.range_m,
            bearing_deg=t.bearing_deg,
            cpa_m=_nan(t.cpa_m),
            tcpa_s=_nan(t.tcpa_s),
            position_sigma_m=t.position_sigma_m,
            hits=t.hits,
            age_scans=t.age_scans,
            stamp_ns=t.stamp_ns,
        )
        for t in msg.tracks
    )


# ------------------------------------------------------------------------------ fast payloads
# Fusion's two outputs are on the latency path: building the pydantic messages (a model per
# object and track) and dumping them costs about as much as the tracker's step on a few
# objects. These write the same MessagePack bytes as ``encode(fused_objects_to_msg(...))``
# and ``encode(tracks_to_msg(...))`` straight from the core values, after checks that are
# sufficient for the models' constraints (finite floats, ranges, counts, names); a value that
# fails one goes through the validated path, which raises its ``SchemaError`` (or, where the
# check here was stricter than the model, builds the message after all).

_INT64 = (-(2**63), 2**63 - 1)
_CHUNK_BAD = frozenset("*$/?# \t\n\r\x0b\x0c")
_KINDS = frozenset({"fused", "camera_only", "radar_only"})
_STATUSES = frozenset({"tentative", "confirmed", "coasting"})
_SENSORS = frozenset({"fused", "radar_only", "camera_only", "none"})


class _Fallback(Exception):
    """A value the fast path does not vouch for: build through the models instead."""


def _f(value: Any) -> float:
    if not isinstance(value, float | int) or isinstance(value, bool):
        raise _Fallback
    try:
        out = float(value)
    except OverflowError:  # an int beyond float64: the model rejects it
        raise _Fallback from None
    if not math.isfinite(out):
        raise _Fallback
    return out


def _i(value: Any, low: int = _INT64[0]) -> int:
    if type(value) is not int or not low <= value <= _INT64[1]:
        raise _Fallback
    return value


def _chunk(name: Any) -> str:
    if (
        type(name) is not str
        or not 1 <= len(name) <= 128
        or not name.isprintable()
        or not _CHUNK_BAD.isdisjoint(name)
        or any(c.isspace() for c in name)
    ):
        raise _Fallback
    return name


def _header(schema: str, source: Any, seq: Any, stamp_ns: Any, received_ns: Any) -> dict[str, Any]:
    if type(source) is not str or not 1 <= len(source) <= 256:
        raise _Fallback
    return {
        "schema": schema,
        "source": source,
        "seq": _i(seq, 0),
        "stamp_ns": _i(stamp_ns, 0),
        "received_ns": _i(received_ns, 0),
    }


def _latlon_checked(lat: list[float], lon: list[float]) -> None:
    for la, lo in zip(lat, lon, strict=True):
        if not (-90.0 <= la <= 90.0 and -180.0 <= lo <= 180.0):
            raise _Fallback


def _checked_positions(
    items: tuple[FusedObject, ...] | tuple[Track, ...], ref_lat_deg: Any, ref_lon_deg: Any
) -> tuple[float, float, list[tuple[float, float, float, float]]]:
    """The map origin and each item's ``(x_m, y_m, lat_deg, lon_deg)``: finite, and latitudes
    and longitudes within the models' bounds (else :class:`_Fallback`)."""
    ref_lat, ref_lon = _f(ref_lat_deg), _f(ref_lon_deg)
    _latlon_checked([ref_lat], [ref_lon])
    xs, ys = [_f(o.x_m) for o in items], [_f(o.y_m) for o in items]
    lat, lon = _latlon(xs, ys, ref_lat, ref_lon)
    _latlon_checked(lat, lon)
    return ref_lat, ref_lon, list(zip(xs, ys, lat, lon, strict=True))


def _pack(obj: dict[str, Any]) -> bytes:
    import msgpack

    try:
        return msgpack.packb(obj, use_bin_type=True)
    except (TypeError, ValueError, OverflowError):  # e.g. a lone surrogate in ``source``
        raise _Fallback from None


Position = tuple[float, float, float, float]  # x_m, y_m, lat_deg, lon_deg of one item


def _fast_payload(
    items: tuple[Any, ...],
    limit: int,
    row: Callable[[Any, Position], dict[str, Any]],
    schema: str,
    common: dict[str, Any],
    own_fields: Callable[[], dict[str, Any]],
    list_key: str,
    validated: Callable[[], Header],
) -> bytes:
    """A message's MessagePack bytes written straight from ``items`` (one ``row`` each), or,
    where anything is outside what the fast path checks (:class:`_Fallback`), ``encode`` of
    the validated model (the same bytes, or its ``SchemaError``). ``common`` holds the
    arguments every such message takes (``ref_lat_deg``, ``ref_lon_deg``, ``source``,
    ``stamp_ns``, ``seq``, ``received_ns``). The map keeps the models' field order: the header
    (source, seq, stamp_ns, received_ns), the message's own fields (checked by
    ``own_fields``), the map origin, then the items under ``list_key``."""
    try:
        if len(items) > limit:
            raise _Fallback
        ref_lat, ref_lon, positions = _checked_positions(
            items, common["ref_lat_deg"], common["ref_lon_deg"]
        )
        rows = [row(item, pos) for item, pos in zip(items, positions, strict=True)]
        out = _header(
            schema, common["source"], common["seq"], common["stamp_ns"], common["received_ns"]
        )
        out.update(own_fields())
        out.update(ref_lat_deg=ref_lat, ref_lon_deg=ref_lon)
        out[list_key] = rows
        return _pack(out)
    except _Fallback:
        from anytimefusion.io.messages.codec import encode

        return encode(validated())


def _object_row(o: FusedObject, pos: Position) -> dict[str, Any]:
    x, y, la, lo = pos
    if o.kind not in _KINDS or len(o.camera_refs) > 64:
        raise _Fallback
    range_m = _f(o.range_m)
    if range_m < 0.0:
        raise _Fallback
    return {
        "kind": o.kind,
        "fwd_m": _f(o.fwd_m),
        "stbd_m": _f(o.stbd_m),
        "x_m": x,
        "y_m": y,
        "lat_deg": la,
        "lon_deg": lo,
        "range_m": range_m,
        "azimuth_deg": _f(o.azimuth_deg),
        "class_id": _i(o.class_id),
        "camera_refs": [
            {"camera": _chunk(cam), "object_id": _i(oid)} for cam, oid in o.camera_refs
        ],
        "radar_id": None if o.radar_id is None else _i(o.radar_id),
        "score": _f(o.score),
    }


def _track_row(t: Track, pos: Position) -> dict[str, Any]:
    x, y, la, lo = pos
    if t.status not in _STATUSES or t.sensors not in _SENSORS:
        raise _Fallback
    speed, range_m, sigma = _f(t.speed_mps), _f(t.range_m), _f(t.position_sigma_m)
    cpa = _opt(t.cpa_m)
    if speed < 0.0 or range_m < 0.0 or sigma < 0.0 or (cpa is not None and cpa < 0.0):
        raise _Fallback
    return {
        "track_id": _i(t.track_id, 0),
        "status": t.status,
        "sensors": t.sensors,
        "class_id": _i(t.class_id),
        "x_m": x,
        "y_m": y,
        "lat_deg": la,
        "lon_deg": lo,
        "course_deg": _f(t.course_deg),
        "speed_mps": speed,
        "range_m": range_m,
        "bearing_deg": _f(t.bearing_deg),
        "cpa_m": cpa,
        "tcpa_s": _opt(t.tcpa_s),
        "position_sigma_m": sigma,
        "hits": _i(t.hits, 0),
        "age_scans": _i(t.age_scans, 0),
        "stamp_ns": _i(t.stamp_ns, 0),
    }


def fused_objects_payload(
    objects: Iterable[FusedObject],
    *,
    frame_index: int,
    ref_lat_deg: float,
    ref_lon_deg: float,
    source: str,
    stamp_ns: int,
    seq: int = 0,
    received_ns: int = 0,
) -> bytes:
    """``encode(fused_objects_to_msg(...))``, the same bytes, without building the models."""
    objs = tuple(objects)
    kwargs: dict[str, Any] = dict(
        ref_lat_deg=ref_lat_deg,
        ref_lon_deg=ref_lon_deg,
        source=source,
        stamp_ns=stamp_ns,
        seq=seq,
        received_ns=received_ns,
    )
    return _fast_payload(
        objs,
        DEFAULT_LIMITS.max_objects_per_frame,
        _object_row,
        FusedObjectsMsg.SCHEMA,
        kwargs,
        lambda: {"frame_index": _i(frame_index, 0)},
        "objects",
        lambda: fused_objects_to_msg(objs, frame_index=frame_index, **kwargs),
    )


def tracks_payload(
    tracks: Iterable[Track],
    *,
    ref_lat_deg: float,
    ref_lon_deg: float,
    source: str,
    stamp_ns: int,
    seq: int = 0,
    received_ns: int = 0,
) -> bytes:
    """``encode(tracks_to_msg(...))``, the same bytes, without building the models."""
    trs = tuple(tracks)
    kwargs: dict[str, Any] = dict(
        ref_lat_deg=ref_lat_deg,
        ref_lon_deg=ref_lon_deg,
        source=source,
        stamp_ns=stamp_ns,
        seq=seq,
        received_ns=received_ns,
    )
    return _fast_payload(
        trs,
        DEFAULT_LIMITS.max_tracks,
        _track_row,
        TracksMsg.SCHEMA,
        kwargs,
        dict,
        "tracks",
        lambda: tracks_to_msg(trs, **kwargs),
    )
