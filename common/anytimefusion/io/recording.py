"""The on-disk recording format (see ``docs/recording-format.md``).

A recording is a directory::

    manifest.json            format + version, SensorConfig, Chart, frame count, source
    frames/000000/radar.png  radar label image (n_azimuth x n_range, uint8 RadarClass ids)
    frames/000000/cam_<name>.png   camera label image (height x width, uint8 CameraClass ids)
    frames/000000/frame.json stamp, nav, radar objects (with contours), camera objects
    groundtruth.json         optional; only ``read_truth`` opens it

Real data is written the same way as simulated data; ground truth lives in its own file so
nothing that reads a :class:`Recording` can see it. Everything read is validated:
:class:`~anytimefusion.errors.RecordingError` names the frame and the field.

This module is the imperative shell around the core types (it reads and writes files); the
``*_to_dict`` / ``*_from_dict`` helpers are pure and shared with the wire messages.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections.abc import Iterable, Iterator
from dataclasses import asdict
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from anytimefusion.errors import InvalidInput, RecordingError
from anytimefusion.io.chart import check_land_polygons
from anytimefusion.io.messages.png import encode_label_png
from anytimefusion.io.truth import (
    CameraObjectTruth,
    CameraTruth,
    FrameTruth,
    GroundTruth,
    ObjectState,
    OwnshipTruth,
    PhysicalObject,
)
from anytimefusion.method.frames import (
    CameraClass,
    CameraConfig,
    CameraFrame,
    CameraIntrinsics,
    CameraObject,
    Chart,
    ChartBuoy,
    Frame,
    NavSample,
    RadarClass,
    RadarConfig,
    RadarFrame,
    RadarObject,
    SensorConfig,
)

FORMAT_NAME = "anytimefusion-recording"
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
TRUTH_FILE = "groundtruth.json"
FRAMES_DIR = "frames"
CONTOUR_DECIMALS = 3  # contours are stored to the millimetre

_N_CAMERA_CLASSES = len(CameraClass)
_N_RADAR_CLASSES = len(RadarClass)


# ----------------------------------------------------------------------------- small checks
class _Ctx:
    """Prefix for error messages: ``"frame 12: radar.png"`` etc."""

    def __init__(self, where: str) -> None:
        self.where = where

    def fail(self, field: str, msg: str) -> RecordingError:
        return RecordingError(f"{self.where}: {field}: {msg}")


def _get(d: Any, key: str, ctx: _Ctx, field: str | None = None) -> Any:
    name = field or key
    if not isinstance(d, dict):
        raise ctx.fail(name, f"expected an object, got {type(d).__name__}")
    if key not in d:
        raise ctx.fail(name, "missing")
    return d[key]


def _num(v: Any, ctx: _Ctx, field: str, finite: bool = True) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ctx.fail(field, f"expected a number, got {type(v).__name__}")
    f = float(v)
    if finite and not math.isfinite(f):
        raise ctx.fail(field, f"not finite ({v})")
    return f


def _int(v: Any, ctx: _Ctx, field: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ctx.fail(field, f"expected an integer, got {type(v).__name__}")
    return int(v)


def _str(v: Any, ctx: _Ctx, field: str) -> str:
    if not isinstance(v, str) or not v:
        raise ctx.fail(field, "expected a non-empty string")
    return v


def _list(v: Any, ctx: _Ctx, field: str) -> list[Any]:
    if not isinstance(v, list):
        raise ctx.fail(field, f"expected a list, got {type(v).__name__}")
    return v


# ----------------------------------------------------------------------------- sensors
def intrinsics_to_dict(intr: CameraIntrinsics) -> dict[str, Any]:
    """JSON-able dict of :class:`CameraIntrinsics`."""
    d = asdict(intr)
    d["dist"] = [float(x) for x in intr.dist]
    return d


def intrinsics_from_dict(d: Any, where: str = "intrinsics") -> CameraIntrinsics:
    """Inverse of :func:`intrinsics_to_dict`; raises ``RecordingError`` naming the field."""
    ctx = _Ctx(where)
    model = _get(d, "model", ctx)
    if model not in ("pinhole", "fisheye"):
        raise ctx.fail("model", f"unknown lens model {model!r}")
    width = _int(_get(d, "width", ctx), ctx, "width")
    height = _int(_get(d, "height", ctx), ctx, "height")
    if width <= 0 or height <= 0:
        raise ctx.fail("width/height", f"must be positive, got {width}x{height}")
    dist = tuple(_num(x, ctx, "dist") for x in _list(_get(d, "dist", ctx), ctx, "dist"))
    fx = _num(_get(d, "fx", ctx), ctx, "fx")
    fy = _num(_get(d, "fy", ctx), ctx, "fy")
    if fx <= 0 or fy <= 0:
        raise ctx.fail("fx/fy", "focal lengths must be positive")
    return CameraIntrinsics(
        width=width,
        height=height,
        fx=fx,
        fy=fy,
        cx=_num(_get(d, "cx", ctx), ctx, "cx"),
        cy=_num(_get(d, "cy", ctx), ctx, "cy"),
        dist=dist,
        model=model,
    )


def sensors_to_dict(sensors: SensorConfig) -> dict[str, Any]:
    """JSON-able dict of a :class:`SensorConfig` (cameras, radar, map reference)."""
    return {
        "vessel": sensors.vessel,
        "ref_lat_deg": float(sensors.ref_lat_deg),
        "ref_lon_deg": float(sensors.ref_lon_deg),
        "cameras": [
            {
                "name": c.name,
                "intrinsics": intrinsics_to_dict(c.intrinsics),
                "position_m": [float(x) for x in c.position_m],
                "nominal_yaw_deg": float(c.nominal_yaw_deg),
                "hfov_deg": float(c.hfov_deg),
            }
            for c in sensors.cameras
        ],
        "radar": {
            "range_m": float(sensors.radar.range_m),
            "n_azimuth": int(sensors.radar.n_azimuth),
            "n_range": int(sensors.radar.n_range),
            "beamwidth_deg": float(sensors.radar.beamwidth_deg),
            "scan_period_s": float(sensors.radar.scan_period_s),
            "position_m": [float(x) for x in sensors.radar.position_m],
        },
    }


def sensors_from_dict(d: Any, where: str = "sensors") -> SensorConfig:
    """Inverse of :func:`sensors_to_dict`; raises ``RecordingError`` naming the field."""
    ctx = _Ctx(where)
    cams = []
    names: set[str] = set()
    for i, c in enumerate(_list(_get(d, "cameras", ctx), ctx, "cameras")):
        cctx = _Ctx(f"{where}: cameras[{i}]")
        name = _str(_get(c, "name", cctx), cctx, "name")
        if name in names:
            raise cctx.fail("name", f"duplicate camera name {name!r}")
        names.add(name)
        pos = [_num(x, cctx, "position_m") for x in _list(_get(c, "position_m", cctx), cctx, "")]
        if len(pos) != 3:
            raise cctx.fail("position_m", f"expected 3 numbers, got {len(pos)}")
        hfov = _num(_get(c, "hfov_deg", cctx), cctx, "hfov_deg")
        if not 0.0 < hfov < 360.0:
            raise cctx.fail("hfov_deg", f"out of (0, 360): {hfov}")
        cams.append(
            CameraConfig(
                name=name,
                intrinsics=intrinsics_from_dict(
                    _get(c, "intrinsics", cctx), f"{where}: cameras[{i}]: intrinsics"
                ),
                position_m=(pos[0], pos[1], pos[2]),
                nominal_yaw_deg=_num(_get(c, "nominal_yaw_deg", cctx), cctx, "nominal_yaw_deg"),
                hfov_deg=hfov,
            )
        )
    r = _get(d, "radar", ctx)
    rctx = _Ctx(f"{where}: radar")
    _get(r, "range_m", rctx)
    rpos = [_num(x, rctx, "position_m") for x in _list(r.get("position_m", [0, 0]), rctx, "")]
    radar = RadarConfig(
        range_m=_num(_get(r, "range_m", rctx), rctx, "range_m"),
        n_azimuth=_int(_get(r, "n_azimuth", rctx), rctx, "n_azimuth"),
        n_range=_int(_get(r, "n_range", rctx), rctx, "n_range"),
        beamwidth_deg=_num(_get(r, "beamwidth_deg", rctx), rctx, "beamwidth_deg"),
        scan_period_s=_num(_get(r, "scan_period_s", rctx), rctx, "scan_period_s"),
        position_m=(rpos[0], rpos[1]) if len(rpos) == 2 else (0.0, 0.0),
    )
    if radar.range_m <= 0 or radar.n_azimuth <= 0 or radar.n_range <= 0:
        raise rctx.fail("range_m/n_azimuth/n_range", "must be positive")
    return SensorConfig(
        vessel=_str(_get(d, "vessel", ctx), ctx, "vessel"),
        cameras=tuple(cams),
        radar=radar,
        ref_lat_deg=_num(_get(d, "ref_lat_deg", ctx), ctx, "ref_lat_deg"),
        ref_lon_deg=_num(_get(d, "ref_lon_deg", ctx), ctx, "ref_lon_deg"),
    )


# ----------------------------------------------------------------------------- chart
def chart_to_dict(chart: Chart) -> dict[str, Any]:
    """JSON-able dict of a :class:`Chart` (buoys and land polygons, map frame)."""
    return {
        "buoys": [
            {"buoy_id": b.buoy_id, "x_m": float(b.x_m), "y_m": float(b.y_m)} for b in chart.buoys
        ],
        "land_polygons_map": [np.asarray(p, dtype=float).tolist() for p in chart.land_polygons_map],
    }


def chart_from_dict(d: Any, where: str = "chart") -> Chart:
    """Inverse of :func:`chart_to_dict`; raises ``RecordingError`` naming the field (also for
    a land polygon that is not valid, see :func:`~anytimefusion.io.chart.check_land_polygons`)."""
    ctx = _Ctx(where)
    buoys = []
    for i, b in enumerate(_list(_get(d, "buoys", ctx), ctx, "buoys")):
        bctx = _Ctx(f"{where}: buoys[{i}]")
        buoys.append(
            ChartBuoy(
                buoy_id=_str(_get(b, "buoy_id", bctx), bctx, "buoy_id"),
                x_m=_num(_get(b, "x_m", bctx), bctx, "x_m"),
                y_m=_num(_get(b, "y_m", bctx), bctx, "y_m"),
            )
        )
    polys = []
    for i, p in enumerate(_list(d.get("land_polygons_map", []), ctx, "land_polygons_map")):
        arr = _float_array(p, _Ctx(where), f"land_polygons_map[{i}]")
        polys.append(arr)
    try:
        check_land_polygons(polys)
    except InvalidInput as exc:
        raise ctx.fail("land_polygons_map", str(exc)) from exc
    return Chart(buoys=tuple(buoys), land_polygons_map=tuple(polys))


def _float_array(p: Any, ctx: _Ctx, field: str) -> np.ndarray:
    try:
        arr = np.asarray(p, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ctx.fail(field, f"not a numeric (N, 2) array ({exc})") from exc
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ctx.fail(field, f"shape {arr.shape} is not (N, 2)")
    if not np.all(np.isfinite(arr)):
        raise ctx.fail(field, "not finite")
    return arr


# ----------------------------------------------------------------------------- frame
def nav_to_dict(nav: NavSample) -> dict[str, Any]:
    return {
        "stamp_ns": int(nav.stamp_ns),
        "x_m": float(nav.x_m),
        "y_m": float(nav.y_m),
        "heading_deg": float(nav.heading_deg),
        "sog_mps": float(nav.sog_mps),
        "cog_deg": float(nav.cog_deg),
    }


def nav_from_dict(d: Any, where: str) -> NavSample:
    ctx = _Ctx(where)
    return NavSample(
        stamp_ns=_int(_get(d, "stamp_ns", ctx), ctx, "stamp_ns"),
        x_m=_num(_get(d, "x_m", ctx), ctx, "x_m"),
        y_m=_num(_get(d, "y_m", ctx), ctx, "y_m"),
        heading_deg=_num(_get(d, "heading_deg", ctx), ctx, "heading_deg"),
        sog_mps=_num(d.get("sog_mps", 0.0), ctx, "sog_mps"),
        cog_deg=_num(d.get("cog_deg", 0.0), ctx, "cog_deg"),
    )


def radar_object_to_dict(o: RadarObject) -> dict[str, Any]:
    return {
        "object_id": int(o.object_id),
        "range_m": float(o.range_m),
        "azimuth_deg": float(o.azimuth_deg),
        "area_m2": float(o.area_m2),
        "class_id": int(o.class_id),
        "contour_vessel": np.round(np.asarray(o.contour_vessel, float), CONTOUR_DECIMALS).tolist(),
    }


def radar_object_from_dict(d: Any, where: str) -> RadarObject:
    ctx = _Ctx(where)
    return RadarObject(
        object_id=_int(_get(d, "object_id", ctx), ctx, "object_id"),
        range_m=_num(_get(d, "range_m", ctx), ctx, "range_m"),
        azimuth_deg=_num(_get(d, "azimuth_deg", ctx), ctx, "azimuth_deg"),
        contour_vessel=_float_array(_get(d, "contour_vessel", ctx), ctx, "contour_vessel"),
        area_m2=_num(_get(d, "area_m2", ctx), ctx, "area_m2"),
        class_id=_int(d.get("class_id", int(RadarClass.OBJECT)), ctx, "class_id"),
    )


def camera_object_to_dict(o: CameraObject) -> dict[str, Any]:
    return {
        "object_id": int(o.object_id),
        "box_uv": [float(x) for x in o.box_uv],
        "class_id": int(o.class_id),
        "score": float(o.score),
    }


def camera_object_from_dict(d: Any, where: str, width: int, height: int) -> CameraObject:
    ctx = _Ctx(where)
    box = [_num(x, ctx, "box_uv") for x in _list(_get(d, "box_uv", ctx), ctx, "box_uv")]
    if len(box) != 4:
        raise ctx.fail("box_uv", f"expected 4 numbers, got {len(box)}")
    u0, v0, u1, v1 = box
    if not (0 <= u0 < u1 <= width and 0 <= v0 < v1 <= height):
        raise ctx.fail("box_uv", f"{box} not inside a {width}x{height} image with u0<u1, v0<v1")
    cls = _int(_get(d, "class_id", ctx), ctx, "class_id")
    if not 0 <= cls < _N_CAMERA_CLASSES:
        raise ctx.fail("class_id", f"{cls} is not a CameraClass")
    return CameraObject(
        object_id=_int(_get(d, "object_id", ctx), ctx, "object_id"),
        box_uv=(u0, v0, u1, v1),
        class_id=cls,
        score=_num(d.get("score", 1.0), ctx, "score"),
    )


def frame_to_dict(frame: Frame) -> dict[str, Any]:
    """``frame.json`` content of a frame (images are written separately)."""
    return {
        "index": int(frame.index),
        "stamp_ns": int(frame.stamp_ns),
        "nav": nav_to_dict(frame.nav),
        "radar": {
            "stamp_ns": int(frame.radar.stamp_ns),
            "objects": [radar_object_to_dict(o) for o in frame.radar.objects],
        },
        "cameras": {
            name: {
                "stamp_ns": int(cf.stamp_ns),
                "objects": [camera_object_to_dict(o) for o in cf.objects],
            }
            for name, cf in frame.cameras.items()
        },
    }


# ----------------------------------------------------------------------------- truth
def truth_to_dict(truth: GroundTruth) -> dict[str, Any]:
    """JSON-able dict of a :class:`GroundTruth` (``groundtruth.json``)."""
    return {
        "format": FORMAT_NAME + "-truth",
        "version": FORMAT_VERSION,
        "objects": [asdict(o) for o in truth.objects],
        "cameras": [
            {
                "name": c.name,
                "intrinsics": intrinsics_to_dict(c.intrinsics),
                "roll_deg": c.roll_deg,
                "pitch_deg": c.pitch_deg,
                "yaw_deg": c.yaw_deg,
            }
            for c in truth.cameras
        ],
        "frames": [frame_truth_to_dict(f) for f in truth.frames],
    }


def frame_truth_to_dict(f: FrameTruth) -> dict[str, Any]:
    return {
        "index": f.index,
        "stamp_ns": f.stamp_ns,
        "ownship": asdict(f.ownship),
        "objects": [asdict(o) for o in f.objects],
        "camera_objects": {
            cam: {str(cid): asdict(t) for cid, t in objs.items()}
            for cam, objs in f.camera_objects.items()
        },
        "radar_objects": {str(rid): pid for rid, pid in f.radar_objects.items()},
        "camera_visible": {cam: list(v) for cam, v in f.camera_visible.items()},
        "counters": dict(f.counters),
    }


def truth_from_dict(d: Any, where: str = TRUTH_FILE) -> GroundTruth:
    """Inverse of :func:`truth_to_dict`."""
    ctx = _Ctx(where)
    try:
        objects = tuple(PhysicalObject(**o) for o in _get(d, "objects", ctx))
        cameras = tuple(
            CameraTruth(
                name=c["name"],
                intrinsics=intrinsics_from_dict(c["intrinsics"], f"{where}: cameras"),
                roll_deg=float(c["roll_deg"]),
                pitch_deg=float(c["pitch_deg"]),
                yaw_deg=float(c["yaw_deg"]),
            )
            for c in _get(d, "cameras", ctx)
        )
        frames = []
        for f in _get(d, "frames", ctx):
            frames.append(
                FrameTruth(
                    index=int(f["index"]),
                    stamp_ns=int(f["stamp_ns"]),
                    ownship=OwnshipTruth(**f["ownship"]),
                    objects=tuple(ObjectState(**o) for o in f["objects"]),
                    camera_objects={
                        cam: {int(cid): CameraObjectTruth(**t) for cid, t in objs.items()}
                        for cam, objs in f["camera_objects"].items()
                    },
                    radar_objects={
                        int(rid): (None if pid is None else int(pid))
                        for rid, pid in f["radar_objects"].items()
                    },
                    camera_visible={
                        cam: tuple(int(x) for x in v)
                        for cam, v in f.get("camera_visible", {}).items()
                    },
                    counters={k: int(v) for k, v in f.get("counters", {}).items()},
                )
            )
    except (KeyError, TypeError, ValueError) as exc:
        raise ctx.fail("content", f"malformed ground truth ({exc!r})") from exc
    return GroundTruth(objects=objects, cameras=cameras, frames=tuple(frames))


# ----------------------------------------------------------------------------- images
def _write_png(path: Path, image: np.ndarray) -> None:
    # the wire's encoding: ingest sends a recording's PNG files as they are
    try:
        path.write_bytes(encode_label_png(image, 3))
    except InvalidInput as exc:
        raise RecordingError(f"{path}: cannot encode PNG ({exc})") from exc


def _read_png(path: Path, ctx: _Ctx, field: str, shape: tuple[int, int], n_cls: int) -> np.ndarray:
    if not path.is_file():
        raise ctx.fail(field, "missing")
    data = np.frombuffer(path.read_bytes(), dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise ctx.fail(field, "not a decodable PNG")
    if img.dtype != np.uint8:
        raise ctx.fail(field, f"dtype {img.dtype} != uint8")
    if img.shape != shape:
        raise ctx.fail(field, f"shape {img.shape} != {shape}")
    if int(img.max(initial=0)) >= n_cls:
        raise ctx.fail(field, f"class id {int(img.max())} out of range [0, {n_cls})")
    return np.asarray(img)


def frame_dir_name(index: int) -> str:
    return f"{index:06d}"


# ----------------------------------------------------------------------------- writer
class RecordingWriter:
    """Streaming writer: ``add`` frames one by one, then ``close`` (or use as a context).

    The manifest is written at open (``complete: false``) and rewritten with the frame count at
    close, so a crashed writer leaves a recording that says it is incomplete. Ground truth is
    written at close when ``truth_objects``/``truth_cameras`` were given or any frame truth was
    added.
    """

    def __init__(
        self,
        directory: str | os.PathLike[str],
        sensors: SensorConfig,
        chart: Chart,
        source: str = "unknown",
        truth_objects: Iterable[PhysicalObject] | None = None,
        truth_cameras: Iterable[CameraTruth] | None = None,
        extra: dict[str, Any] | None = None,
    ) -> None:
        self.dir = Path(directory)
        self.sensors = sensors
        self.chart = chart
        self.source = source
        self.extra = dict(extra or {})
        self._truth_objects = tuple(truth_objects) if truth_objects is not None else None
        self._truth_cameras = tuple(truth_cameras) if truth_cameras is not None else None
        self._frame_truth: list[FrameTruth] = []
        self._count = 0
        self._closed = False
        self._prepare_directory()
        self._write_manifest(complete=False)

    def _prepare_directory(self) -> None:
        """Create the directory; an existing recording there is replaced, anything else that
        is not empty is refused (so a typo cannot wipe someone's files)."""
        if self.dir.exists() and any(self.dir.iterdir()):
            try:
                old = json.loads((self.dir / MANIFEST).read_text())
                is_recording = isinstance(old, dict) and old.get("format") == FORMAT_NAME
            except (OSError, ValueError):
                is_recording = False
            if not is_recording:
                raise RecordingError(f"{self.dir}: exists, is not empty and is not a recording")
            shutil.rmtree(self.dir / FRAMES_DIR, ignore_errors=True)
            for name in (TRUTH_FILE, MANIFEST):
                (self.dir / name).unlink(missing_ok=True)
        self.dir.mkdir(parents=True, exist_ok=True)
        (self.dir / FRAMES_DIR).mkdir(exist_ok=True)

    def _write_manifest(self, complete: bool) -> None:
        manifest = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "source": self.source,
            "complete": complete,
            "frame_count": self._count,
            "cameras": [c.name for c in self.sensors.cameras],
            "sensors": sensors_to_dict(self.sensors),
            "chart": chart_to_dict(self.chart),
            "has_truth": complete and self._has_truth(),
            "extra": self.extra,
        }
        tmp = self.dir / (MANIFEST + ".tmp")
        tmp.write_text(json.dumps(manifest, indent=1))
        tmp.replace(self.dir / MANIFEST)

    def _has_truth(self) -> bool:
        return bool(self._frame_truth) or self._truth_objects is not None

    def add(self, frame: Frame, frame_truth: FrameTruth | None = None) -> None:
        """Write one frame (its index must be the next one: 0, 1, 2, ...)."""
        if self._closed:
            raise RecordingError(f"{self.dir}: writer is closed")
        if frame.index != self._count:
            raise RecordingError(f"frame {frame.index}: index: expected {self._count}")
        names = [c.name for c in self.sensors.cameras]
        if sorted(frame.cameras) != sorted(names):
            raise RecordingError(
                f"frame {frame.index}: cameras: {sorted(frame.cameras)} != {sorted(names)}"
            )
        fdir = self.dir / FRAMES_DIR / frame_dir_name(frame.index)
        fdir.mkdir(exist_ok=True)
        _write_png(fdir / "radar.png", np.asarray(frame.radar.image, dtype=np.uint8))
        for name, cf in frame.cameras.items():
            _write_png(fdir / f"cam_{name}.png", np.asarray(cf.image, dtype=np.uint8))
        (fdir / "frame.json").write_text(json.dumps(frame_to_dict(frame), separators=(",", ":")))
        if frame_truth is not None:
            self._frame_truth.append(frame_truth)
        self._count += 1

    def close(self) -> None:
        if self._closed:
            return
        if self._has_truth():
            truth = GroundTruth(
                objects=self._truth_objects or (),
                cameras=self._truth_cameras or (),
                frames=tuple(self._frame_truth),
            )
            (self.dir / TRUTH_FILE).write_text(json.dumps(truth_to_dict(truth)))
        self._write_manifest(complete=True)
        self._closed = True

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_recording(
    directory: str | os.PathLike[str],
    sensors: SensorConfig,
    chart: Chart,
    frames_iter: Iterable[Frame],
    truth: GroundTruth | None = None,
    source: str = "unknown",
) -> int:
    """Write a whole recording; returns the number of frames written."""
    with RecordingWriter(
        directory,
        sensors,
        chart,
        source=source,
        truth_objects=truth.objects if truth is not None else None,
        truth_cameras=truth.cameras if truth is not None else None,
    ) as w:
        truth_by_index = {f.index: f for f in truth.frames} if truth is not None else {}
        for frame in frames_iter:
            w.add(frame, truth_by_index.get(frame.index))
        return w._count


# ----------------------------------------------------------------------------- reader
class Recording:
    """A recording opened for reading: sensors, chart, and frames read lazily.

    ``len(rec)`` frames; ``rec.frame(i)`` reads and validates frame ``i``; iterating yields
    frames in order, one at a time. Ground truth is deliberately not reachable from here
    (use :func:`read_truth`).
    """

    def __init__(self, directory: Path, manifest: dict[str, Any]) -> None:
        self.dir = directory
        self.manifest = manifest
        self.source: str = str(manifest.get("source", "unknown"))
        self.sensors = sensors_from_dict(manifest["sensors"], f"{MANIFEST}: sensors")
        self.chart = chart_from_dict(manifest["chart"], f"{MANIFEST}: chart")
        self._count = int(manifest["frame_count"])

    def __len__(self) -> int:
        return self._count

    @property
    def camera_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.sensors.cameras)

    def frame(self, index: int) -> Frame:
        """Read and validate frame ``index`` (``RecordingError`` names frame and field)."""
        if not 0 <= index < self._count:
            raise IndexError(f"frame {index} not in [0, {self._count})")
        where = f"frame {index}"
        ctx = _Ctx(where)
        fdir = self.dir / FRAMES_DIR / frame_dir_name(index)
        if not fdir.is_dir():
            raise ctx.fail(f"{FRAMES_DIR}/{frame_dir_name(index)}", "directory missing")
        jpath = fdir / "frame.json"
        if not jpath.is_file():
            raise ctx.fail("frame.json", "missing")
        try:
            meta = json.loads(jpath.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ctx.fail("frame.json", f"not valid JSON ({exc})") from exc
        fctx = _Ctx(f"{where}: frame.json")
        idx = _int(_get(meta, "index", fctx), fctx, "index")
        if idx != index:
            raise fctx.fail("index", f"{idx} != {index}")
        stamp = _int(_get(meta, "stamp_ns", fctx), fctx, "stamp_ns")
        nav = nav_from_dict(_get(meta, "nav", fctx), f"{where}: frame.json: nav")
        radar_cfg = self.sensors.radar
        radar_img = _read_png(
            fdir / "radar.png",
            ctx,
            "radar.png",
            (radar_cfg.n_azimuth, radar_cfg.n_range),
            _N_RADAR_CLASSES,
        )
        rmeta = _get(meta, "radar", fctx)
        robjs = []
        seen: set[int] = set()
        for k, o in enumerate(_list(_get(rmeta, "objects", fctx, "radar"), fctx, "radar.objects")):
            ro = radar_object_from_dict(o, f"{where}: frame.json: radar.objects[{k}]")
            if ro.object_id in seen:
                raise fctx.fail(f"radar.objects[{k}].object_id", f"duplicate {ro.object_id}")
            seen.add(ro.object_id)
            robjs.append(ro)
        radar = RadarFrame(
            stamp_ns=_int(rmeta.get("stamp_ns", stamp), fctx, "radar.stamp_ns"),
            image=radar_img,
            objects=tuple(robjs),
        )
        cmeta = _get(meta, "cameras", fctx)
        cams: dict[str, CameraFrame] = {}
        for cam in self.sensors.cameras:
            name = cam.name
            cm = _get(cmeta, name, fctx, f"cameras.{name}")
            w, h = cam.intrinsics.width, cam.intrinsics.height
            img = _read_png(fdir / f"cam_{name}.png", ctx, f"cam_{name}.png", (h, w), 5)
            objs = []
            seen = set()
            olist = _list(_get(cm, "objects", fctx, f"cameras.{name}.objects"), fctx, name)
            for k, o in enumerate(olist):
                co = camera_object_from_dict(
                    o, f"{where}: frame.json: cameras.{name}.objects[{k}]", w, h
                )
                if co.object_id in seen:
                    raise fctx.fail(
                        f"cameras.{name}.objects[{k}].object_id", f"duplicate {co.object_id}"
                    )
                seen.add(co.object_id)
                objs.append(co)
            cams[name] = CameraFrame(
                camera=name,
                stamp_ns=_int(cm.get("stamp_ns", stamp), fctx, f"cameras.{name}.stamp_ns"),
                image=img,
                objects=tuple(objs),
            )
        return Frame(index=index, stamp_ns=stamp, nav=nav, radar=radar, cameras=cams)

    def __iter__(self) -> Iterator[Frame]:
        for i in range(self._count):
            yield self.frame(i)


def _read_manifest(directory: Path) -> dict[str, Any]:
    path = directory / MANIFEST
    ctx = _Ctx(MANIFEST)
    if not directory.is_dir():
        raise RecordingError(f"{directory}: not a directory")
    if not path.is_file():
        raise ctx.fail("file", f"missing in {directory}")
    try:
        manifest = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ctx.fail("file", f"not valid JSON ({exc})") from exc
    if _get(manifest, "format", ctx) != FORMAT_NAME:
        raise ctx.fail("format", f"{manifest['format']!r} != {FORMAT_NAME!r}")
    version = _int(_get(manifest, "version", ctx), ctx, "version")
    if version != FORMAT_VERSION:
        raise ctx.fail("version", f"unsupported version {version} (this reader: {FORMAT_VERSION})")
    count = _int(_get(manifest, "frame_count", ctx), ctx, "frame_count")
    if count < 0:
        raise ctx.fail("frame_count", f"negative ({count})")
    if manifest.get("complete") is False:
        raise ctx.fail("complete", "recording was not closed (writer interrupted?)")
    _get(manifest, "sensors", ctx)
    _get(manifest, "chart", ctx)
    return dict(manifest)


def open_recording(directory: str | os.PathLike[str]) -> Recording:
    """Open a recording directory; validates the manifest now and each frame when read."""
    d = Path(directory)
    return Recording(d, _read_manifest(d))


def read_truth(directory: str | os.PathLike[str]) -> GroundTruth | None:
    """The recording's ground truth, or ``None`` when it has none (real data)."""
    path = Path(directory) / TRUTH_FILE
    if not path.is_file():
        return None
    try:
        d = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RecordingError(f"{TRUTH_FILE}: file: not valid JSON ({exc})") from exc
    return truth_from_dict(d)


def validate_recording(directory: str | os.PathLike[str]) -> int:
    """Read every frame (and the truth, if any); returns the frame count or raises."""
    rec = open_recording(directory)
    for _ in rec:
        pass
    truth = read_truth(directory)
    if truth is not None and len(truth.frames) != len(rec):
        raise RecordingError(f"{TRUTH_FILE}: frames: {len(truth.frames)} != {len(rec)} frames")
    return len(rec)
