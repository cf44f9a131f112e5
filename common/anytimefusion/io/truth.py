"""Ground truth of a simulated (or annotated) recording.

Only evaluation reads this. It lives in its own file of a recording and its own module, so an
algorithm cannot pick it up by accident: nothing under ``calibration``, ``ipm``, ``fusion`` or
``tracking`` may import this module (a test walks the imports).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from anytimefusion.method.frames import CameraIntrinsics

ObjectKind = Literal["ship", "buoy", "pier", "other"]


@dataclass(frozen=True)
class PhysicalObject:
    """A real thing in the world. ``small`` is the Table I 'small objects' column (buoys and
    boats under ~5 m); ``dynamic`` the 'dynamic' column (it moves during the run)."""

    object_id: int
    kind: ObjectKind
    length_m: float
    beam_m: float
    height_m: float
    dynamic: bool
    small: bool


@dataclass(frozen=True)
class ObjectState:
    object_id: int
    x_m: float
    y_m: float
    heading_deg: float
    speed_mps: float


@dataclass(frozen=True)
class CameraObjectTruth:
    """What a camera detection really is: the physical object (``None`` for a false
    detection), its true relative azimuth and range from the radar origin."""

    physical_id: int | None
    azimuth_deg: float
    range_m: float


@dataclass(frozen=True)
class OwnshipTruth:
    x_m: float
    y_m: float
    heading_deg: float
    roll_deg: float
    pitch_deg: float


@dataclass(frozen=True)
class FrameTruth:
    index: int
    stamp_ns: int
    ownship: OwnshipTruth
    objects: tuple[ObjectState, ...]
    # camera name -> camera object_id -> truth
    camera_objects: dict[str, dict[int, CameraObjectTruth]] = field(default_factory=dict)
    # radar object_id -> physical object id, or None for clutter / land fragments
    radar_objects: dict[int, int | None] = field(default_factory=dict)
    # camera name -> physical ids the true camera imaged (>= 1 pixel) before the segmentation
    # model's errors; with ``camera_objects`` this measures missed objects
    camera_visible: dict[str, tuple[int, ...]] = field(default_factory=dict)
    # simulator counters, e.g. ``radar_object_cells`` (detected cells whose echo is an object)
    # and ``radar_object_cells_labelled_land`` (of those, the ones segmented as land)
    counters: dict[str, int] = field(default_factory=dict)

    def gt_pairs(self, camera: str) -> list[tuple[int, int]]:
        """(camera object_id, radar object_id) pairs that are the same physical object.

        Where one physical object has several radar objects (a split return), the pair with the
        lowest radar id is the ground-truth pair and the others count as the same object for
        success (see ``evaluation``)."""
        by_physical: dict[int, int] = {}
        for rid, pid in sorted(self.radar_objects.items()):
            if pid is not None and pid not in by_physical:
                by_physical[pid] = rid
        pairs = []
        for cid, t in sorted(self.camera_objects.get(camera, {}).items()):
            if t.physical_id is not None and t.physical_id in by_physical:
                pairs.append((cid, by_physical[t.physical_id]))
        return pairs


@dataclass(frozen=True)
class CameraTruth:
    """The true lens and mounting of a camera (the algorithm is told something else)."""

    name: str
    intrinsics: CameraIntrinsics
    roll_deg: float
    pitch_deg: float
    yaw_deg: float


@dataclass(frozen=True)
class GroundTruth:
    objects: tuple[PhysicalObject, ...]
    cameras: tuple[CameraTruth, ...]
    frames: tuple[FrameTruth, ...]

    def camera(self, name: str) -> CameraTruth:
        for cam in self.cameras:
            if cam.name == name:
                return cam
        raise KeyError(name)
