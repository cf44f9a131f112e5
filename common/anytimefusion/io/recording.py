"""The on-disk recording format (see ``docs/recording-format.md``).

A recording is a directory::

    manifest.json            format + version, SensorConfig, Chart, frame count, source
    frames/000000/radar.png  radar label image (n_azimuth x n_range, uint8 RadarClass ids)
    frames/000000/cam_<name>.png   camera label image (height x width, uint8 CameraClass ids)
    frames/000000/frame.json stamp, nav, radar objects (with contours), camera objects
    groundtruth.json         optional; only ``read_truth`` opens it

Real data is written the same way as simulated data; ground truth lives in its own file so
nothing that reads a :class:`Recording` can see it. Everything read is validated (the sensors
and the chart by the wire message models, ``frame.json`` by the models below):
:class:`~anytimefusion.errors.RecordingError` names the frame and the field.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, Literal, TypeVar

import cv2
import numpy as np
from pydantic import BaseModel, TypeAdapter, ValidationError

from anytimefusion.errors import InvalidInput, RecordingError
from anytimefusion.io.chart import check_land_polygons
from anytimefusion.io.messages.convert import (
    chart_to_msg,
    sensor_config_from_msg,
    sensor_config_to_msg,
)
from anytimefusion.io.messages.models import (
    F64,
    CameraObjectMsg,
    ChartMsg,
    Count,
    Header,
    Int,
    SensorConfigMsg,
    WireModel,
)
from anytimefusion.io.messages.png import encode_label_png
from anytimefusion.io.truth import CameraTruth, FrameTruth, GroundTruth, PhysicalObject
from anytimefusion.method.frames import (
    CameraClass,
    CameraFrame,
    CameraObject,
    Chart,
    ChartBuoy,
    Frame,
    NavSample,
    RadarClass,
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

T = TypeVar("T")
M = TypeVar("M", bound=BaseModel)
_HEADER = set(Header.model_fields)
_SENSORS_ORDER = ("vessel", "ref_lat_deg", "ref_lon_deg", "cameras", "radar")
_TRUTH = TypeAdapter(GroundTruth)


# ----------------------------------------------------------------------------- validation
def _checked(validate: Callable[[Any], T], data: Any, where: str) -> T:
    """``validate(data)``, a validation error becoming ``RecordingError("where: field: why")``."""
    try:
        return validate(data)
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        *path, last = err["loc"] or ("content",)
        field = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path).lstrip(".")
        field = f"{field}[{last}]" if isinstance(last, int) else f"{field}: {last}".lstrip(": ")
        why = "missing" if err["type"] == "missing" else err["msg"]
        raise RecordingError(f"{where}: {field}: {why}") from exc


def _section(model: type[M], d: Any, where: str) -> M:
    """A manifest section validated as the wire message ``model`` (header fields filled in)."""
    if not isinstance(d, dict):
        raise RecordingError(f"{where}: expected an object, got {type(d).__name__}")
    return _checked(model.model_validate, {**d, "source": FORMAT_NAME, "stamp_ns": 0}, where)


class _Manifest(BaseModel):
    format: Literal["anytimefusion-recording"]
    version: Literal[1]
    frame_count: Count
    complete: bool = True
    sensors: dict[str, Any]
    chart: dict[str, Any]


class _NavJson(WireModel):
    stamp_ns: Int
    x_m: F64
    y_m: F64
    heading_deg: F64
    sog_mps: F64 = 0.0
    cog_deg: F64 = 0.0


class _RadarObjectJson(WireModel):
    object_id: Int
    range_m: F64
    azimuth_deg: F64
    area_m2: F64
    class_id: Int = int(RadarClass.OBJECT)
    contour_vessel: tuple[tuple[F64, F64], ...]


class _RadarJson(WireModel):
    stamp_ns: Int | None = None
    objects: tuple[_RadarObjectJson, ...]


class _CameraJson(WireModel):
    stamp_ns: Int | None = None
    objects: tuple[CameraObjectMsg, ...]


class _FrameJson(WireModel):
    """``frame.json``."""

    index: Int
    stamp_ns: Int
    nav: _NavJson
    radar: _RadarJson
    cameras: dict[str, _CameraJson]


# ----------------------------------------------------------------------------- sections
def sensors_to_dict(sensors: SensorConfig) -> dict[str, Any]:
    """JSON-able dict of a :class:`SensorConfig` (the fields of ``SensorConfigMsg``)."""
    msg = sensor_config_to_msg(sensors, source=FORMAT_NAME, stamp_ns=0)
    d = msg.model_dump(mode="json", exclude=_HEADER)
    return {k: d[k] for k in _SENSORS_ORDER}


def sensors_from_dict(d: Any, where: str = "sensors") -> SensorConfig:
    """Inverse of :func:`sensors_to_dict`; raises ``RecordingError`` naming the field."""
    return sensor_config_from_msg(_section(SensorConfigMsg, d, where))


def chart_to_dict(chart: Chart) -> dict[str, Any]:
    """JSON-able dict of a :class:`Chart` (buoys and land polygons, map frame)."""
    msg = chart_to_msg(chart, source=FORMAT_NAME, stamp_ns=0)
    return msg.model_dump(mode="json", include={"buoys", "land_polygons_map"})


def chart_from_dict(d: Any, where: str = "chart") -> Chart:
    """Inverse of :func:`chart_to_dict`; raises ``RecordingError`` naming the field (also for
    a land polygon that is not valid, see :func:`~anytimefusion.io.chart.check_land_polygons`)."""
    msg = _section(ChartMsg, d, where)
    polygons = tuple(np.array(p, dtype=np.float64).reshape(-1, 2) for p in msg.land_polygons_map)
    try:
        check_land_polygons(polygons)
    except InvalidInput as exc:
        raise RecordingError(f"{where}: land_polygons_map: {exc}") from exc
    buoys = tuple(ChartBuoy(b.buoy_id, b.x_m, b.y_m) for b in msg.buoys)
    return Chart(buoys=buoys, land_polygons_map=polygons)


# ----------------------------------------------------------------------------- frame
def frame_to_dict(frame: Frame) -> dict[str, Any]:
    """``frame.json`` content of a frame (images are written separately)."""
    nav = frame.nav
    return {
        "index": int(frame.index),
        "stamp_ns": int(frame.stamp_ns),
        "nav": {
            "stamp_ns": int(nav.stamp_ns),
            "x_m": float(nav.x_m),
            "y_m": float(nav.y_m),
            "heading_deg": float(nav.heading_deg),
            "sog_mps": float(nav.sog_mps),
            "cog_deg": float(nav.cog_deg),
        },
        "radar": {
            "stamp_ns": int(frame.radar.stamp_ns),
            "objects": [
                {
                    "object_id": int(o.object_id),
                    "range_m": float(o.range_m),
                    "azimuth_deg": float(o.azimuth_deg),
                    "area_m2": float(o.area_m2),
                    "class_id": int(o.class_id),
                    "contour_vessel": np.round(
                        np.asarray(o.contour_vessel, float), CONTOUR_DECIMALS
                    ).tolist(),
                }
                for o in frame.radar.objects
            ],
        },
        "cameras": {
            name: {
                "stamp_ns": int(cf.stamp_ns),
                "objects": [
                    {
                        "object_id": int(o.object_id),
                        "box_uv": [float(x) for x in o.box_uv],
                        "class_id": int(o.class_id),
                        "score": float(o.score),
                    }
                    for o in cf.objects
                ],
            }
            for name, cf in frame.cameras.items()
        },
    }


def truth_to_dict(truth: GroundTruth) -> dict[str, Any]:
    """JSON-able dict of a :class:`GroundTruth` (``groundtruth.json``)."""
    header = {"format": FORMAT_NAME + "-truth", "version": FORMAT_VERSION}
    return header | _TRUTH.dump_python(truth, mode="json")


def _write_png(path: Path, image: np.ndarray) -> None:
    # the wire's encoding: ingest sends a recording's PNG files as they are
    try:
        path.write_bytes(encode_label_png(image, 3))
    except InvalidInput as exc:
        raise RecordingError(f"{path}: cannot encode PNG ({exc})") from exc


def _read_png(path: Path, where: str, shape: tuple[int, int], n_classes: int) -> np.ndarray:
    where = f"{where}: {path.name}"
    if not path.is_file():
        raise RecordingError(f"{where}: missing")
    data = np.frombuffer(path.read_bytes(), dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise RecordingError(f"{where}: not a decodable PNG")
    if img.dtype != np.uint8:
        raise RecordingError(f"{where}: dtype {img.dtype} != uint8")
    if img.shape != shape:
        raise RecordingError(f"{where}: shape {img.shape} != {shape}")
    if int(img.max(initial=0)) >= n_classes:
        raise RecordingError(f"{where}: class id {int(img.max())} out of range [0, {n_classes})")
    return np.asarray(img)


def _check_ids(objects: Sequence[Any], where: str) -> None:
    ids = [o.object_id for o in objects]
    if len(set(ids)) != len(ids):
        raise RecordingError(f"{where}: object ids repeat: {ids}")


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
        fdir = self.dir / FRAMES_DIR / frame_dir_name(index)
        path = fdir / "frame.json"
        if not path.is_file():
            raise RecordingError(f"{where}: frame.json: missing")
        where_json = f"{where}: frame.json"
        meta = _checked(_FrameJson.model_validate_json, path.read_bytes(), where_json)
        if meta.index != index:
            raise RecordingError(f"{where_json}: index: {meta.index} != {index}")
        radar_cfg = self.sensors.radar
        _check_ids(meta.radar.objects, f"{where_json}: radar.objects")
        radar = RadarFrame(
            stamp_ns=meta.stamp_ns if meta.radar.stamp_ns is None else meta.radar.stamp_ns,
            image=_read_png(
                fdir / "radar.png", where, (radar_cfg.n_azimuth, radar_cfg.n_range), len(RadarClass)
            ),
            objects=tuple(
                RadarObject(
                    **o.model_dump(exclude={"contour_vessel"}),
                    contour_vessel=np.array(o.contour_vessel, dtype=np.float64).reshape(-1, 2),
                )
                for o in meta.radar.objects
            ),
        )
        cams: dict[str, CameraFrame] = {}
        for cam in self.sensors.cameras:
            cm = meta.cameras.get(cam.name)
            field = f"{where_json}: cameras.{cam.name}"
            if cm is None:
                raise RecordingError(f"{field}: missing")
            w, h = cam.intrinsics.width, cam.intrinsics.height
            _check_ids(cm.objects, f"{field}.objects")
            for k, o in enumerate(cm.objects):
                u0, v0, u1, v1 = o.box_uv
                if not (0 <= u0 < u1 <= w and 0 <= v0 < v1 <= h):
                    raise RecordingError(
                        f"{field}.objects[{k}]: box_uv: {list(o.box_uv)} not inside a {w}x{h} "
                        "image with u0<u1, v0<v1"
                    )
                if not 0 <= o.class_id < len(CameraClass):
                    raise RecordingError(
                        f"{field}.objects[{k}]: class_id: {o.class_id} is not a CameraClass"
                    )
            cams[cam.name] = CameraFrame(
                camera=cam.name,
                stamp_ns=meta.stamp_ns if cm.stamp_ns is None else cm.stamp_ns,
                image=_read_png(fdir / f"cam_{cam.name}.png", where, (h, w), len(CameraClass)),
                objects=tuple(CameraObject(**o.model_dump()) for o in cm.objects),
            )
        nav = NavSample(**meta.nav.model_dump())
        return Frame(index=index, stamp_ns=meta.stamp_ns, nav=nav, radar=radar, cameras=cams)

    def __iter__(self) -> Iterator[Frame]:
        for i in range(self._count):
            yield self.frame(i)


def open_recording(directory: str | os.PathLike[str]) -> Recording:
    """Open a recording directory; validates the manifest now and each frame when read."""
    d = Path(directory)
    path = d / MANIFEST
    if not path.is_file():
        raise RecordingError(f"{d}: not a recording ({MANIFEST} missing)")
    raw = path.read_bytes()
    manifest = _checked(_Manifest.model_validate_json, raw, MANIFEST)
    if not manifest.complete:
        raise RecordingError(
            f"{MANIFEST}: complete: recording was not closed (writer interrupted?)"
        )
    return Recording(d, json.loads(raw))


def read_truth(directory: str | os.PathLike[str]) -> GroundTruth | None:
    """The recording's ground truth, or ``None`` when it has none (real data)."""
    path = Path(directory) / TRUTH_FILE
    if not path.is_file():
        return None
    return _checked(_TRUTH.validate_json, path.read_bytes(), TRUTH_FILE)


def validate_recording(directory: str | os.PathLike[str]) -> int:
    """Read every frame (and the truth, if any); returns the frame count or raises."""
    rec = open_recording(directory)
    for _ in rec:
        pass
    truth = read_truth(directory)
    if truth is not None and len(truth.frames) != len(rec):
        raise RecordingError(f"{TRUTH_FILE}: frames: {len(truth.frames)} != {len(rec)} frames")
    return len(rec)
