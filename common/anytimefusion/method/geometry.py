"""Conventions in code: angles, frames, radar polar image, WGS-84, camera projection, IPM.

Frames
------
* map: ``x`` east, ``y`` north (metres) on a local tangent plane at ``(ref_lat, ref_lon)``;
* vessel: ``fwd`` (bow), ``stbd`` (starboard), ``down`` (metres); origin at the radar, on the
  waterline; right-handed, as an aircraft body frame;
* camera (OpenCV optical): ``x`` right, ``y`` down, ``z`` along the optical axis.

Angles
------
* bearing: degrees clockwise from north, ``[0, 360)``;
* relative azimuth: degrees clockwise from the bow, ``(-180, 180]``;
* camera attitude ``(roll, pitch, yaw)`` (degrees): ``yaw`` turns the optical axis to starboard,
  ``pitch`` positive tilts it up, ``roll`` positive lowers the starboard side of the image;
  ``vessel_from_camera = Rz(yaw) Ry(pitch) Rx(roll) B`` with ``B`` the fixed optical-to-body
  axis swap.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from anytimefusion.errors import InvalidInput
from anytimefusion.method.frames import DIST_LENGTHS, CameraIntrinsics, FloatArray, RadarConfig

# WGS-84
_A = 6378137.0
_F = 1.0 / 298.257223563
_E2 = _F * (2.0 - _F)

# optical (x right, y down, z forward) -> body (x fwd, y stbd, z down)
BODY_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


# ----------------------------------------------------------------------------- angles
def wrap_180(deg: npt.ArrayLike) -> FloatArray:
    """Wrap degrees into ``(-180, 180]``."""
    a = np.asarray(deg, dtype=np.float64)
    w = np.mod(a + 180.0, 360.0) - 180.0
    return np.where(w == -180.0, 180.0, w)


def wrap_360(deg: npt.ArrayLike) -> FloatArray:
    """Wrap degrees into ``[0, 360)``."""
    w = np.mod(np.asarray(deg, dtype=np.float64), 360.0)
    return np.where(w >= 360.0, 0.0, w)


def angle_diff(a_deg: npt.ArrayLike, b_deg: npt.ArrayLike) -> FloatArray:
    """Signed smallest difference ``a - b`` in ``(-180, 180]`` degrees (broadcasts)."""
    return wrap_180(np.asarray(a_deg, dtype=np.float64) - np.asarray(b_deg, dtype=np.float64))


def bearing_deg(east: npt.ArrayLike, north: npt.ArrayLike) -> FloatArray:
    """Bearing of the vector ``(east, north)``, clockwise from north, ``[0, 360)`` (Eq. 3 with
    ``atan2``)."""
    return wrap_360(np.degrees(np.arctan2(east, north)))


def relative_azimuth(bearing: npt.ArrayLike, heading_deg: npt.ArrayLike) -> FloatArray:
    """Relative azimuth (clockwise from the bow) of a bearing seen from a heading."""
    return angle_diff(bearing, heading_deg)


# ----------------------------------------------------------------------------- frames
def vessel_to_map(
    fwd: npt.ArrayLike, stbd: npt.ArrayLike, x0: float, y0: float, heading_deg: float
) -> tuple[FloatArray, FloatArray]:
    """Vessel ``(fwd, stbd)`` -> map ``(x east, y north)`` for ownship at ``(x0, y0)``."""
    h = np.radians(heading_deg)
    f = np.asarray(fwd, dtype=np.float64)
    s = np.asarray(stbd, dtype=np.float64)
    x = x0 + f * np.sin(h) + s * np.cos(h)
    y = y0 + f * np.cos(h) - s * np.sin(h)
    return x, y


def map_to_vessel(
    x: npt.ArrayLike, y: npt.ArrayLike, x0: float, y0: float, heading_deg: float
) -> tuple[FloatArray, FloatArray]:
    """Map ``(x, y)`` -> vessel ``(fwd, stbd)``; inverse of :func:`vessel_to_map`."""
    h = np.radians(heading_deg)
    dx = np.asarray(x, dtype=np.float64) - x0
    dy = np.asarray(y, dtype=np.float64) - y0
    fwd = dx * np.sin(h) + dy * np.cos(h)
    stbd = dx * np.cos(h) - dy * np.sin(h)
    return fwd, stbd


def polar_to_vessel(
    range_m: npt.ArrayLike, azimuth_deg: npt.ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Range and relative azimuth -> vessel ``(fwd, stbd)``."""
    r = np.asarray(range_m, dtype=np.float64)
    a = np.radians(np.asarray(azimuth_deg, dtype=np.float64))
    return r * np.cos(a), r * np.sin(a)


def vessel_to_polar(fwd: npt.ArrayLike, stbd: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Vessel ``(fwd, stbd)`` -> range (m) and relative azimuth (deg, ``(-180, 180]``)."""
    f = np.asarray(fwd, dtype=np.float64)
    s = np.asarray(stbd, dtype=np.float64)
    return np.hypot(f, s), wrap_180(np.degrees(np.arctan2(s, f)))


def radar_cell_to_polar(
    row: npt.ArrayLike, col: npt.ArrayLike, radar: RadarConfig
) -> tuple[FloatArray, FloatArray]:
    """Radar image cell (centre, or fractional index) -> range (m), relative azimuth (deg)."""
    r = (np.asarray(col, dtype=np.float64) + 0.5) * radar.cell_m
    a = wrap_180((np.asarray(row, dtype=np.float64) + 0.5) * radar.row_deg)
    return r, a


def polar_to_radar_cell(
    range_m: npt.ArrayLike, azimuth_deg: npt.ArrayLike, radar: RadarConfig
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Range and relative azimuth -> integer ``(row, col)`` of the containing cell.
    ``col`` may fall outside ``[0, n_range)`` for ranges beyond the image; callers mask it."""
    row = np.floor(wrap_360(azimuth_deg) / radar.row_deg).astype(np.int64) % radar.n_azimuth
    col = np.floor(np.asarray(range_m, dtype=np.float64) / radar.cell_m).astype(np.int64)
    return row, col


# ----------------------------------------------------------------------------- WGS-84
def _radii(ref_lat_deg: float) -> tuple[float, float, float]:
    """Reference latitude (rad), prime-vertical and meridian radii (m) there."""
    phi0 = np.radians(ref_lat_deg)
    s = np.sin(phi0)
    w = np.sqrt(1.0 - _E2 * s * s)
    return phi0, _A / w, _A * (1.0 - _E2) / w**3


def wgs84_to_map(
    lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike, ref_lat_deg: float, ref_lon_deg: float
) -> tuple[FloatArray, FloatArray]:
    """Latitude/longitude -> local tangent plane ``(x east, y north)`` metres.

    Uses the WGS-84 meridian and prime-vertical radii at the reference latitude; the error is
    below a centimetre within a few kilometres of the reference, which covers a radar picture.
    """
    phi0, r_n, r_m = _radii(ref_lat_deg)
    dlat = np.radians(np.asarray(lat_deg, dtype=np.float64) - ref_lat_deg)
    dlon = np.radians(wrap_180(np.asarray(lon_deg, dtype=np.float64) - ref_lon_deg))
    return dlon * r_n * np.cos(phi0), dlat * r_m


def map_to_wgs84(
    x: npt.ArrayLike, y: npt.ArrayLike, ref_lat_deg: float, ref_lon_deg: float
) -> tuple[FloatArray, FloatArray]:
    """Inverse of :func:`wgs84_to_map`: ``(lat, lon)`` in degrees."""
    phi0, r_n, r_m = _radii(ref_lat_deg)
    lat = ref_lat_deg + np.degrees(np.asarray(y, dtype=np.float64) / r_m)
    lon = ref_lon_deg + np.degrees(np.asarray(x, dtype=np.float64) / (r_n * np.cos(phi0)))
    return lat, wrap_180(lon)


# ----------------------------------------------------------------------------- rotations
def rot_x(deg: float) -> FloatArray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(deg: float) -> FloatArray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(deg: float) -> FloatArray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def body_from_attitude(roll_deg: float, pitch_deg: float, yaw_deg: float) -> FloatArray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` with the conventions of this module.

    Note ``Ry`` about the ``stbd`` axis with ``down`` as third axis: a positive angle raises
    the ``fwd`` axis (nose up)."""
    return rot_z(yaw_deg) @ rot_y(pitch_deg) @ rot_x(roll_deg)


def vessel_from_camera(roll_deg: float, pitch_deg: float, yaw_deg: float) -> FloatArray:
    """Rotation taking optical-frame directions to vessel-frame directions, ``(3, 3)``."""
    return body_from_attitude(roll_deg, pitch_deg, yaw_deg) @ BODY_FROM_OPTICAL


def vessel_from_camera_batch(attitudes_deg: npt.ArrayLike) -> FloatArray:
    """Vectorised :func:`vessel_from_camera` for ``(P, 3)`` ``(roll, pitch, yaw)`` rows."""
    att = np.radians(np.atleast_2d(np.asarray(attitudes_deg, dtype=np.float64)))
    cr, sr = np.cos(att[:, 0]), np.sin(att[:, 0])
    cp, sp = np.cos(att[:, 1]), np.sin(att[:, 1])
    cy, sy = np.cos(att[:, 2]), np.sin(att[:, 2])
    r = np.empty((att.shape[0], 3, 3))
    r[:, 0, 0] = cy * cp
    r[:, 0, 1] = cy * sp * sr - sy * cr
    r[:, 0, 2] = cy * sp * cr + sy * sr
    r[:, 1, 0] = sy * cp
    r[:, 1, 1] = sy * sp * sr + cy * cr
    r[:, 1, 2] = sy * sp * cr - cy * sr
    r[:, 2, 0] = -sp
    r[:, 2, 1] = cp * sr
    r[:, 2, 2] = cp * cr
    return np.asarray(r @ BODY_FROM_OPTICAL)


# ----------------------------------------------------------------------------- camera
def _check_points(a: FloatArray, cols: int, name: str) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != cols:
        raise InvalidInput(f"{name} must be (N, {cols}), got {arr.shape}")
    return arr


def _opencv_dist(intr: CameraIntrinsics) -> FloatArray:
    """OpenCV's distortion vector of a pinhole lens (``DIST_LENGTHS`` checked)."""
    if len(intr.dist) not in DIST_LENGTHS["pinhole"]:
        raise InvalidInput(
            f"a pinhole lens takes {DIST_LENGTHS['pinhole'][1:]} distortion coefficients, "
            f"got {len(intr.dist)}"
        )
    return np.asarray(intr.dist if intr.dist else (0.0, 0.0, 0.0, 0.0), dtype=np.float64)


def distort_normalized(xy: FloatArray, intr: CameraIntrinsics) -> FloatArray:
    """Apply the lens model to normalised pinhole coordinates ``(N, 2)`` -> ``(N, 2)``.

    ``pinhole`` is OpenCV's standard model with the whole distortion vector (radial-tangential,
    rational and thin-prism terms, ``cv2.projectPoints``). For ``fisheye`` the input must be the
    pinhole projection ``(x/z, y/z)`` of rays in front of the camera; use
    :func:`project_directions` for rays up to and beyond 90 deg.
    """
    xy = _check_points(xy, 2, "xy")
    if intr.model == "fisheye":
        r = np.hypot(xy[:, 0], xy[:, 1])
        theta_d = fisheye_theta_d(np.arctan(r), intr.dist)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(r > 1e-12, theta_d / np.maximum(r, 1e-300), 1.0)
        return np.asarray(xy * scale[:, None])
    if xy.shape[0] == 0:
        return np.zeros((0, 2))
    import cv2  # on first use: only a pinhole lens needs OpenCV

    pts = np.column_stack([xy, np.ones(len(xy))]).reshape(-1, 1, 3)
    zero = np.zeros(3)
    out, _ = cv2.projectPoints(pts, zero, zero, np.eye(3), _opencv_dist(intr))
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def fisheye_theta_d(theta_rad: FloatArray, dist: tuple[float, ...]) -> FloatArray:
    """OpenCV fisheye angle polynomial ``theta (1 + k1 t^2 + k2 t^4 + k3 t^6 + k4 t^8)``."""
    k = list(dist) + [0.0] * (4 - len(dist))
    t2 = theta_rad * theta_rad
    return np.asarray(theta_rad * (1.0 + k[0] * t2 + k[1] * t2**2 + k[2] * t2**3 + k[3] * t2**4))


def project_directions(
    dirs_cam: FloatArray, intr: CameraIntrinsics
) -> tuple[FloatArray, FloatArray]:
    """Project optical-frame ray directions ``(N, 3)`` to pixels.

    Returns ``(uv (N, 2), valid (N,) bool)``; ``valid`` is false for rays the lens cannot image
    (behind a pinhole camera, beyond 90 deg of a fisheye angle polynomial's monotonic range) or
    that land outside the image.
    """
    d = _check_points(dirs_cam, 3, "dirs_cam")
    if intr.model == "fisheye":
        r = np.hypot(d[:, 0], d[:, 1])
        theta = np.arctan2(r, d[:, 2])
        unit_xy = np.zeros((d.shape[0], 2))
        nz = r > 1e-12
        unit_xy[nz] = d[nz, :2] / r[nz, None]
        xy = unit_xy * fisheye_theta_d(theta, intr.dist)[:, None]
        valid = theta < np.radians(95.0)
    else:
        valid = d[:, 2] > 1e-9
        z = np.where(valid, d[:, 2], 1.0)
        xy = distort_normalized(d[:, :2] / z[:, None], intr)
    uv = np.column_stack([intr.fx * xy[:, 0] + intr.cx, intr.fy * xy[:, 1] + intr.cy])
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < intr.width) & (uv[:, 1] >= 0) & (uv[:, 1] < intr.height)
    return uv, valid & inside


def unproject_pixels(uv: FloatArray, intr: CameraIntrinsics) -> FloatArray:
    """Pixels ``(N, 2)`` -> unit ray directions in the optical frame ``(N, 3)``.

    Undistortion is OpenCV's (``cv2.undistortPoints`` / ``cv2.fisheye.undistortPoints``)
    refined by Newton steps for the fisheye angle, so rays near 90 deg off-axis stay right.
    """
    uv = _check_points(uv, 2, "uv")
    if uv.shape[0] == 0:
        return np.zeros((0, 3))
    xd = (uv[:, 0] - intr.cx) / intr.fx
    yd = (uv[:, 1] - intr.cy) / intr.fy
    if intr.model == "fisheye":
        theta_d = np.hypot(xd, yd)
        k = list(intr.dist) + [0.0] * (4 - len(intr.dist))
        theta = theta_d.copy()
        for _ in range(20):  # Newton on theta (1 + k1 t^2 + ...) = theta_d
            t2 = theta * theta
            f = theta * (1 + k[0] * t2 + k[1] * t2**2 + k[2] * t2**3 + k[3] * t2**4) - theta_d
            df = 1 + 3 * k[0] * t2 + 5 * k[1] * t2**2 + 7 * k[2] * t2**3 + 9 * k[3] * t2**4
            theta = theta - f / np.where(np.abs(df) < 1e-9, 1e-9, df)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(theta_d > 1e-12, np.sin(theta) / np.maximum(theta_d, 1e-300), 1.0)
        dirs = np.column_stack([xd * scale, yd * scale, np.cos(theta)])
    else:
        und = _undistort_pinhole(uv, np.column_stack([xd, yd]), intr)
        dirs = np.column_stack([und, np.ones(len(und))])
    return np.asarray(dirs / np.linalg.norm(dirs, axis=1, keepdims=True))


def _radial_start(target: FloatArray, intr: CameraIntrinsics) -> FloatArray:
    """Undistorted points along each distorted point's own radius, from the lens's radial
    profile (sampled along ``x`` up to its first fold): a start for Newton's method."""
    r = np.tan(np.radians(np.linspace(0.0, 89.0, 2000)))
    rd = distort_normalized(np.column_stack([r, np.zeros_like(r)]), intr)[:, 0]
    folds = np.nonzero(np.diff(rd) <= 0.0)[0]
    n = folds[0] + 1 if folds.size else len(r)
    r_t = np.hypot(target[:, 0], target[:, 1])
    r0 = np.interp(r_t, rd[:n], r[:n])
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(r_t > 1e-12, r0 / r_t, 1.0)
    return np.asarray(target * scale[:, None])


def _undistort_pinhole(uv: FloatArray, target: FloatArray, intr: CameraIntrinsics) -> FloatArray:
    """Normalised undistorted ``(x, y)`` of pixels ``uv`` (distorted normalised ``target``).

    ``cv2.undistortPointsIter``; the points it left off by more than 1e-10 (its fixed-point
    iteration stalls or diverges near the corners of strongly distorted, e.g. rational, lenses)
    start again from the lens's radial profile and take Newton steps (``cv2.projectPoints``'s
    Jacobian)."""
    import cv2  # on first use: only a pinhole lens needs OpenCV

    k_mat = np.array([[intr.fx, 0, intr.cx], [0, intr.fy, intr.cy], [0, 0, 1.0]])
    dist = _opencv_dist(intr)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)
    eye = np.eye(3)
    pts = uv.reshape(-1, 1, 2).astype(np.float64)
    und = np.asarray(
        cv2.undistortPointsIter(pts, k_mat, dist, eye, eye, crit), dtype=np.float64
    ).reshape(-1, 2)
    with np.errstate(invalid="ignore", over="ignore"):
        res = distort_normalized(und, intr) - target
        bad = ~(np.abs(res).max(axis=1) <= 1e-10)
        if bad.any():
            und[bad] = _radial_start(target[bad], intr)
        zero = np.zeros(3)
        for _ in range(30):
            idx = np.nonzero(bad)[0]
            if idx.size == 0:
                break
            xyz = np.column_stack([und[idx], np.ones(idx.size)]).reshape(-1, 1, 3)
            proj, jac = cv2.projectPoints(xyz, zero, zero, eye, dist)
            r = proj.reshape(-1, 2) - target[idx]
            j = np.asarray(jac, dtype=np.float64)[:, 3:5].reshape(
                -1, 2, 2
            )  # d(projection)/d(tvec x, y) = d/d(x, y) here
            und[idx] -= np.linalg.solve(j, r[..., None])[..., 0]
            bad[idx] = ~(np.abs(r).max(axis=1) <= 1e-12)
    return und


def project_vessel_points(
    points_vessel: FloatArray,
    intr: CameraIntrinsics,
    camera_position_m: tuple[float, float, float],
    vessel_from_cam: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Project vessel-frame points ``(N, 3)`` (``fwd, stbd, down``) into a camera.

    ``camera_position_m`` is ``(fwd, stbd, height_up)``. Returns ``(uv, valid)`` as
    :func:`project_directions`.
    """
    p = _check_points(points_vessel, 3, "points_vessel")
    cam = np.array([camera_position_m[0], camera_position_m[1], -camera_position_m[2]])
    dirs_cam = (p - cam) @ vessel_from_cam  # row-vector form of R^T (p - c)
    return project_directions(dirs_cam, intr)


def naive_azimuth_deg(u: npt.ArrayLike, width: int, hfov_deg: float, yaw_deg: float) -> FloatArray:
    """Eq. 2: ``yaw - FOV/2 + (u / width) FOV``, wrapped to ``(-180, 180]``."""
    uu = np.asarray(u, dtype=np.float64)
    return wrap_180(yaw_deg - hfov_deg / 2.0 + uu / width * hfov_deg)


def lens_azimuth_coeffs(
    intr: CameraIntrinsics, yaw_deg: float, degree: int = 5
) -> tuple[float, ...]:
    """The azimuth (deg, relative, unwrapped around ``yaw_deg``) of the horizon row through a
    level camera with lens ``intr`` at ``yaw_deg``, as a polynomial in ``s = 2 u / width - 1``
    of ``degree`` (highest first, as ``AzimuthModel``): what the camera's description says of
    each column, where Eq. 2 only spreads the field of view evenly. Columns past where the
    lens model stops being monotonic (a rational model folding back) are left out; with too
    few left, ``()`` (the caller falls back to Eq. 2)."""
    u = np.linspace(0.5, intr.width - 0.5, 96)
    d = unproject_pixels(np.column_stack([u, np.full(u.size, intr.cy)]), intr)
    psi = np.degrees(np.arctan2(d[:, 0], d[:, 2]))
    ok = np.isfinite(psi)
    mid = int(np.argmin(np.abs(u - intr.cx)))
    rising = np.diff(psi) > 0
    lo, hi = mid, mid
    while lo > 0 and ok[lo - 1] and rising[lo - 1]:
        lo -= 1
    while hi < u.size - 1 and ok[hi + 1] and rising[hi]:
        hi += 1
    s = 2.0 * u / intr.width - 1.0
    if hi - lo < 2 * degree or not ok[mid]:
        return ()
    coeffs = np.polyfit(s[lo : hi + 1], psi[lo : hi + 1] + yaw_deg, degree)
    return tuple(float(c) for c in coeffs)


def ray_sea_intersection(
    dirs_vessel: FloatArray, height_m: float, max_range_m: float = np.inf
) -> tuple[FloatArray, FloatArray]:
    """Intersect rays from a camera ``height_m`` above the sea with the sea plane.

    ``dirs_vessel`` is ``(..., 3)`` (``fwd, stbd, down``), any leading shape. Returns
    ``(points (..., 2) fwd/stbd offsets from the camera foot, valid (...))``; rays at or above
    the horizon, or beyond ``max_range_m``, are invalid (their points are NaN).
    """
    d = np.asarray(dirs_vessel, dtype=np.float64)
    down = d[..., 2]
    ok = down > 1e-9
    t = np.where(ok, height_m / np.where(ok, down, 1.0), np.nan)
    pts = d[..., :2] * t[..., None]
    rng = np.hypot(pts[..., 0], pts[..., 1])
    valid = ok & (rng <= max_range_m)
    pts = np.where(valid[..., None], pts, np.nan)
    return pts, valid


def ipm_pixels(
    uv: FloatArray,
    intr: CameraIntrinsics,
    camera_position_m: tuple[float, float, float],
    roll_deg: float,
    pitch_deg: float,
    yaw_deg: float,
    max_range_m: float = np.inf,
) -> tuple[FloatArray, FloatArray]:
    """Inverse perspective mapping of pixels onto the sea plane.

    Returns ``(points_vessel (N, 2) fwd/stbd, valid (N,))`` in the vessel frame (radar origin).
    """
    dirs = unproject_pixels(uv, intr) @ vessel_from_camera(roll_deg, pitch_deg, yaw_deg).T
    pts, valid = ray_sea_intersection(dirs, camera_position_m[2], max_range_m)
    pts = pts + np.array([camera_position_m[0], camera_position_m[1]])
    return pts, valid
