"""Core value types that flow between the stages: sensor configuration, frames, objects, models.

Frozen dataclasses over numpy arrays; no pydantic, no I/O. The wire messages
(``anytimefusion.io.messages``) and the recording format (``anytimefusion.io.recording``) convert to
and from these types at the boundary.

Frames (see ``geometry`` for the formulas):

* map frame: metres, ``x`` east, ``y`` north, local tangent plane at the reference lat/lon;
* vessel frame: metres, ``fwd`` (bow), ``stbd`` (starboard), ``down``; right-handed;
* relative azimuth ``psi``: degrees clockwise from the bow, in ``(-180, 180]``;
* bearing: degrees clockwise from north, in ``[0, 360)``;
* camera pixels: ``u`` column from the left, ``v`` row from the top.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
UInt8Array = npt.NDArray[np.uint8]


class CameraClass(IntEnum):
    """Per-pixel classes of the camera segmentation model."""

    SKY = 0
    SEA = 1
    LAND = 2
    SHIP = 3
    BUOY = 4


class RadarClass(IntEnum):
    """Per-cell classes of the radar segmentation model (``EMPTY`` = no return)."""

    EMPTY = 0
    LAND = 1
    OBJECT = 2
    NOISE = 3


#: ``pinhole``: OpenCV's standard camera model (``cv2.projectPoints``), including its rational
#: and thin-prism terms; ``fisheye``: OpenCV's fisheye model (``cv2.fisheye``)
LensModel = Literal["pinhole", "fisheye"]
#: distortion vector lengths each model takes (``0``: no distortion)
DIST_LENGTHS: dict[str, tuple[int, ...]] = {"pinhole": (0, 4, 5, 8, 12, 14), "fisheye": (0, 4)}


@dataclass(frozen=True)
class CameraIntrinsics:
    """Intrinsics as OpenCV defines them.

    For ``model="pinhole"`` ``dist`` is OpenCV's distortion vector of 4, 5, 8, 12 or 14
    coefficients ``(k1, k2, p1, p2[, k3[, k4, k5, k6[, s1, s2, s3, s4[, tau_x, tau_y]]]])``:
    radial-tangential, the rational model (8, what ``cv2.calibrateCamera`` gives with
    ``CALIB_RATIONAL_MODEL``), thin-prism terms (12, ``CALIB_THIN_PRISM_MODEL``) and a tilted
    sensor (14); ``()`` is an ideal pinhole. For ``model="fisheye"`` it is ``(k1, k2, k3, k4)``
    (OpenCV's fisheye model, angle polynomial
    ``theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)``).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    dist: tuple[float, ...] = ()
    model: LensModel = "pinhole"


@dataclass(frozen=True)
class CameraConfig:
    """What the algorithm is told about one camera (the truth may differ).

    ``position_m`` is ``(fwd, stbd, height_up)`` in the vessel frame; ``nominal_yaw_deg`` is the
    mounting yaw the installer wrote down (known to about +-10 deg); ``hfov_deg`` the nominal
    horizontal field of view used by the naive Eq. 2 azimuth.
    """

    name: str
    intrinsics: CameraIntrinsics
    position_m: tuple[float, float, float]
    nominal_yaw_deg: float
    hfov_deg: float


@dataclass(frozen=True)
class RadarConfig:
    """Head-up polar radar image geometry: row ``i`` covers relative azimuth
    ``[i, i+1) * 360 / n_azimuth`` deg, column ``k`` covers range ``[k, k+1) * range_m / n_range``.
    """

    range_m: float
    n_azimuth: int
    n_range: int
    beamwidth_deg: float
    scan_period_s: float
    position_m: tuple[float, float] = (0.0, 0.0)

    @property
    def cell_m(self) -> float:
        return self.range_m / self.n_range

    @property
    def row_deg(self) -> float:
        return 360.0 / self.n_azimuth


@dataclass(frozen=True)
class SensorConfig:
    """The vessel's sensors and the map frame's reference point."""

    vessel: str
    cameras: tuple[CameraConfig, ...]
    radar: RadarConfig
    ref_lat_deg: float
    ref_lon_deg: float

    def camera(self, name: str) -> CameraConfig:
        for cam in self.cameras:
            if cam.name == name:
                return cam
        raise KeyError(name)


@dataclass(frozen=True)
class NavSample:
    """Ownship navigation as the GNSS/compass reports it (noisy; no roll or pitch)."""

    stamp_ns: int
    x_m: float
    y_m: float
    heading_deg: float
    sog_mps: float = 0.0
    cog_deg: float = 0.0


@dataclass(frozen=True)
class RadarObject:
    """One object cut from the radar segmentation (class ``OBJECT`` cells, connected).

    ``contour_vessel`` is the outer contour, ``(N, 2) float64`` as ``(fwd, stbd)`` metres.
    ``range_m``/``azimuth_deg`` are the centroid in polar form (relative azimuth).
    """

    object_id: int
    range_m: float
    azimuth_deg: float
    contour_vessel: FloatArray
    area_m2: float
    class_id: int = int(RadarClass.OBJECT)


@dataclass(frozen=True)
class RadarFrame:
    stamp_ns: int
    image: UInt8Array  # (n_azimuth, n_range) RadarClass ids
    objects: tuple[RadarObject, ...]


@dataclass(frozen=True)
class CameraObject:
    """One object cut from a camera segmentation: box ``(u0, v0, u1, v1)`` in pixels,
    ``u1``/``v1`` exclusive; ``class_id`` a ``CameraClass`` (``SHIP`` or ``BUOY``)."""

    object_id: int
    box_uv: tuple[float, float, float, float]
    class_id: int
    score: float = 1.0


@dataclass(frozen=True)
class CameraFrame:
    camera: str
    stamp_ns: int
    image: UInt8Array  # (height, width) CameraClass ids
    objects: tuple[CameraObject, ...]


@dataclass(frozen=True)
class Frame:
    """One bundle per radar scan: the scan, each camera's nearest image, and navigation."""

    index: int
    stamp_ns: int
    nav: NavSample
    radar: RadarFrame
    cameras: dict[str, CameraFrame] = field(default_factory=dict)


@dataclass(frozen=True)
class ChartBuoy:
    buoy_id: str
    x_m: float
    y_m: float


@dataclass(frozen=True)
class Chart:
    """Nautical chart as the vessel has it: buoy positions (with chart error) and land."""

    buoys: tuple[ChartBuoy, ...]
    land_polygons_map: tuple[FloatArray, ...] = ()  # each (M, 2) x east, y north

    def buoy_xy(self) -> FloatArray:
        if not self.buoys:
            return np.zeros((0, 2))
        return np.array([[b.x_m, b.y_m] for b in self.buoys], dtype=np.float64)


@dataclass(frozen=True)
class AzimuthModel:
    """Stage II output: polynomial ``u -> relative azimuth (deg)``.

    ``coeffs`` are highest power first (``numpy.polyval`` order) in the scaled variable
    ``s = 2 u / width - 1``. ``v_coeffs`` optionally adds a row term for the ``(u, v)`` model.
    """

    camera: str
    width: int
    coeffs: tuple[float, ...]
    inliers: int = 0
    outliers: int = 0
    converged: bool = False
    rmse_deg: float = float("nan")
    height: int = 0
    v_coeffs: tuple[float, ...] = ()

    def azimuth_deg(self, u: npt.ArrayLike, v: npt.ArrayLike | None = None) -> FloatArray:
        s = 2.0 * np.asarray(u, dtype=np.float64) / self.width - 1.0
        psi = np.polyval(np.asarray(self.coeffs), s)
        if self.v_coeffs and v is not None and self.height > 0:
            t = 2.0 * np.asarray(v, dtype=np.float64) / self.height - 1.0
            # bilinear correction terms: v_coeffs = (c_t, c_st, c_s2t, c_t2)
            basis = [t, s * t, s * s * t, t * t]
            psi = psi + sum(c * b for c, b in zip(self.v_coeffs, basis, strict=False))
        return np.asarray(psi, dtype=np.float64)


@dataclass(frozen=True)
class IpmParams:
    """Stage III output: effective camera attitude for IPM, degrees (see ``geometry``).
    ``sigma_deg``: how far in depression the fit's rays scatter about the radar's returns
    (NaN: unknown), the least a box's IPM range is uncertain by."""

    camera: str
    roll_deg: float
    pitch_deg: float
    yaw_deg: float
    cost: float = float("nan")
    n_rays: int = 0
    stamp_ns: int = 0
    sigma_deg: float = float("nan")


class FusedObject(NamedTuple):
    """Stage IV output. ``kind`` says which sensors saw it.

    Position is in the vessel frame (``fwd``, ``stbd``) and the map frame (``x``, ``y``).
    ``camera_refs``/``radar_id`` name the source objects (``(camera, object_id)``), ``score`` the
    Eq. 9 score for fused pairs. ``outline_map`` is the error polygon (fused, camera-only) or
    radar contour (radar-only) as a closed counter-clockwise ring of ``(x_m, y_m)`` in the map
    frame (``fusion.outline``); ``()`` when unknown. A named tuple: Stage IV makes many per frame.
    """

    kind: Literal["fused", "camera_only", "radar_only"]
    fwd_m: float
    stbd_m: float
    x_m: float
    y_m: float
    range_m: float
    azimuth_deg: float
    class_id: int
    camera_refs: tuple[tuple[str, int], ...] = ()
    radar_id: int | None = None
    score: float = 0.0
    outline_map: tuple[tuple[float, float], ...] = ()


TrackStatus = Literal["tentative", "confirmed", "coasting"]
TrackSensors = Literal["fused", "radar_only", "camera_only", "none"]


@dataclass(frozen=True)
class Track:
    """A tracked object in the map frame (the product other apps subscribe to).

    ``course_deg`` is course over ground (bearing convention), ``speed_mps`` speed over ground;
    ``cpa_m``/``tcpa_s`` the closest point of approach to ownship and the time to it (negative
    when it is past). ``sensors`` says which sensors updated the track at the last scan.
    """

    track_id: int
    status: TrackStatus
    sensors: TrackSensors
    class_id: int
    x_m: float
    y_m: float
    course_deg: float
    speed_mps: float
    range_m: float
    bearing_deg: float
    cpa_m: float
    tcpa_s: float
    position_sigma_m: float
    hits: int
    age_scans: int
    stamp_ns: int
