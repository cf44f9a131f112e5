"""Camera side of Stage III: ray columns, the first non-sea pixel per ray, IPM of those pixels.

The pixel found on each ray does not depend on the attitude being tried, so it is found and
unprojected once per frame (:func:`camera_ray_hits`); a swarm of attitudes is then one batched
rotation of those unit rays (:func:`sea_points` of the rotated rays).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares

from anytimefusion.errors import InvalidInput
from anytimefusion.method import geometry
from anytimefusion.method.frames import (
    AzimuthModel,
    CameraClass,
    CameraConfig,
    CameraIntrinsics,
    FloatArray,
    UInt8Array,
)

BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class CameraHits:
    """Per-frame camera rays: ``N`` rays of one camera image, ``(N,)`` arrays.

    ``u``/``v`` the hit in continuous pixel coordinates (pixel ``(col, row)`` covers
    ``[col, col + 1) x [row, row + 1)``): ``u`` the column centre, ``v`` the lower edge of the
    first non-sea pixel; ``dirs_optical`` ``(N, 3)`` its unit ray; ``valid`` whether the ray
    meets an obstacle; ``ray_azimuth_deg`` the azimuth model's (or Eq. 2's) azimuth of the
    column; ``horizon`` rays showing open sea up to the sky (the hit is then the horizon);
    ``calibrated`` whether the azimuths come from a Stage II model.
    """

    u: FloatArray
    v: FloatArray
    dirs_optical: FloatArray
    valid: BoolArray
    ray_azimuth_deg: FloatArray
    horizon: BoolArray
    calibrated: bool = False

    @property
    def n_valid(self) -> int:
        return int(np.count_nonzero(self.valid))

    @property
    def n_horizon(self) -> int:
        return int(np.count_nonzero(self.horizon))

    def select(self, mask: BoolArray) -> CameraHits:
        """The rays where ``mask`` holds."""
        arrays = ("u", "v", "dirs_optical", "valid", "ray_azimuth_deg", "horizon")
        return replace(self, **{name: getattr(self, name)[mask] for name in arrays})


def model_azimuth_deg(
    u: npt.ArrayLike, camera: CameraConfig, model: AzimuthModel | None
) -> FloatArray:
    """Relative azimuth (deg) of pixel columns ``u`` by the Stage II model, or Eq. 2 without one."""
    if model is None:
        return geometry.naive_azimuth_deg(
            u, camera.intrinsics.width, camera.hfov_deg, camera.nominal_yaw_deg
        )
    return model.azimuth_deg(u)


def ray_columns(
    camera: CameraConfig, model: AzimuthModel | None, n_rays: int
) -> tuple[FloatArray, FloatArray]:
    """Columns of ``n_rays`` rays equally spaced in azimuth over the calibrated field of view.

    The azimuth model is inverted numerically on a dense table over ``[0, width)``; columns
    where it is not monotonic are dropped from the table (the model is increasing left to
    right for a sane fit). Returns ``(u (N,), azimuth_deg (N,))``.
    """
    width = camera.intrinsics.width
    if n_rays < 1:
        raise InvalidInput("n_rays must be positive")
    u_table = np.linspace(0.0, width - 1.0, max(4 * width, 16))
    az = np.degrees(np.unwrap(np.radians(model_azimuth_deg(u_table, camera, model))))
    if az[-1] < az[0]:  # a mirrored model: invert on the reversed table
        u_table, az = u_table[::-1], az[::-1]
    keep = np.concatenate([[True], np.diff(az) > 0])
    keep &= az >= np.maximum.accumulate(az)
    u_table, az = u_table[keep], az[keep]
    if az.size < 2:
        raise InvalidInput(f"azimuth model of {camera.name} is not monotonic")
    step = (az[-1] - az[0]) / n_rays
    psi = az[0] + (np.arange(n_rays) + 0.5) * step
    u = np.interp(psi, az, u_table)
    return u, geometry.wrap_180(psi)


def first_obstacle_rows(
    label_image: UInt8Array, columns: npt.NDArray[np.int64], hull_rows: int = 0
) -> tuple[npt.NDArray[np.int64], BoolArray, BoolArray]:
    """Scan each column up from the bottom to the first pixel that is not sea.

    ``label_image`` ``(H, W)`` of ``CameraClass`` ids; ``columns`` ``(N,)`` integer columns.
    Returns ``(row (N,), valid (N,), horizon (N,))``: ``valid`` is false where the column shows
    sea up to the sky (nothing to range; then ``horizon`` is true), starts with a non-sea pixel
    at the bottom (no waterline seen), or is sea throughout.
    """
    if label_image.ndim != 2:
        raise InvalidInput(f"label image must be (H, W), got {label_image.shape}")
    height = label_image.shape[0] - hull_rows
    if height < 2:
        raise InvalidInput("label image has no rows left above the hull")
    sub = label_image[:height, columns]
    non_sea_up = (sub != CameraClass.SEA)[::-1]  # row 0 is the bottom
    k = np.argmax(non_sea_up, axis=0)
    found = non_sea_up[k, np.arange(sub.shape[1])]
    row = (height - 1) - k
    cls = sub[row, np.arange(sub.shape[1])]
    seen = found & (k >= 1)
    valid = seen & (cls != CameraClass.SKY)
    horizon = seen & (cls == CameraClass.SKY)
    return row.astype(np.int64), valid, horizon


def camera_ray_hits(
    label_image: UInt8Array,
    camera: CameraConfig,
    model: AzimuthModel | None,
    n_rays: int,
    hull_rows: int = 0,
    intrinsics: CameraIntrinsics | None = None,
) -> CameraHits:
    """The camera half of Eq. 6 that does not depend on the attitude (once per frame):
    ``n_rays`` rays across the field of view of the ``label_image`` ``(H, W)`` of
    ``CameraClass`` ids, their columns chosen by the Stage II ``model`` (Eq. 2 without one),
    ignoring the ``hull_rows`` bottom rows, unprojected with ``intrinsics`` (default
    ``camera.intrinsics``; see :func:`ipm_intrinsics`).
    """
    intr = intrinsics or camera.intrinsics
    if label_image.shape != (intr.height, intr.width):
        raise InvalidInput(
            f"label image of {camera.name} is {label_image.shape}, "
            f"intrinsics say {(intr.height, intr.width)}"
        )
    cols, uu, psi_col = _ray_column_table(camera, model, n_rays, intr.width)
    rows, valid, horizon = first_obstacle_rows(label_image, cols, hull_rows)
    vv = rows.astype(np.float64) + 1.0
    dirs = geometry.unproject_pixels(np.column_stack([uu, vv]), intr)
    return CameraHits(
        u=uu,
        v=vv,
        dirs_optical=dirs,
        valid=valid,
        ray_azimuth_deg=psi_col,
        horizon=horizon,
        calibrated=model is not None,
    )


@functools.lru_cache(maxsize=64)
def _ray_column_table(
    camera: CameraConfig, model: AzimuthModel | None, n_rays: int, width: int
) -> tuple[npt.NDArray[np.int64], FloatArray, FloatArray]:
    """The part of :func:`camera_ray_hits` that depends on the camera and the model only (the
    same every frame until the model changes): the pixel column of each ray, the column's
    centre ``u`` and the model's azimuth of it; read-only arrays, cached."""
    u, _ = ray_columns(camera, model, n_rays)
    cols = np.clip(np.floor(u).astype(np.int64), 0, width - 1)  # the pixel holding u
    uu = cols.astype(np.float64) + 0.5
    psi_col = np.asarray(model_azimuth_deg(uu, camera, model), dtype=np.float64)
    for a in (cols, uu, psi_col):
        a.setflags(write=False)
    return cols, uu, psi_col


def sea_points(
    fwd: npt.NDArray[Any],
    stbd: npt.NDArray[Any],
    down: npt.NDArray[Any],
    position_m: tuple[float, float, float],
    with_range: bool = True,
) -> dict[str, npt.NDArray[Any]]:
    """Where vessel-frame unit rays ``(fwd, stbd, down)`` from a camera at ``position_m`` meet
    the sea, seen from the radar origin, ``(P, N)`` arrays in the rays' own dtype: ``range_m``
    (``inf`` above the horizon; only ``with_range``), ``cos_az``/``sin_az`` and ``azimuth`` (rad)
    of the IPM point from the radar origin (of the direction above the horizon), ``depression``
    of the ray, and ``fwd``/``stbd`` of the unit vessel-frame direction."""
    cam_f, cam_s, height = position_m
    meets_sea = down > 1e-9
    if meets_sea.all():
        t = height / down
        p_f = cam_f + t * fwd
        p_s = cam_s + t * stbd
    else:
        t = height / np.where(meets_sea, down, 1.0)
        p_f = np.where(meets_sea, cam_f + t * fwd, fwd)
        p_s = np.where(meets_sea, cam_s + t * stbd, stbd)
    hyp = np.sqrt(p_f * p_f + p_s * p_s)
    positive = hyp > 0
    safe = hyp if positive.all() else np.where(positive, hyp, 1.0)
    out = {
        "cos_az": p_f / safe,
        "sin_az": p_s / safe,
        "azimuth": np.arctan2(p_s, p_f),
        "depression": np.arcsin(np.clip(down, -1.0, 1.0)),
        "fwd": fwd,
        "stbd": stbd,
    }
    if with_range:
        out["range_m"] = np.where(meets_sea, hyp, np.inf)
    return out


@functools.lru_cache(maxsize=64)
def fit_lens_to_azimuth_model(
    camera: CameraConfig, model: AzimuthModel
) -> tuple[CameraIntrinsics, bool]:
    """Intrinsics whose horizontal angle profile reproduces the Stage II model (the paper's
    "calibrated" field of view, used for IPM in place of the given lens), and whether the fit
    is good enough to use.

    A wrong focal length or too weak a distortion biases every IPM azimuth and depression; the
    Stage II model measures the true column-to-azimuth profile, so an OpenCV fisheye lens
    ``u = cx + fx theta (1 + k1 theta^2 + k2 theta^4)``, ``theta = psi(u) - yaw0``, is fitted to
    it (robust loss). The principal point stays the given one: a column-to-azimuth profile
    cannot tell a shifted ``cx`` from a turned ``yaw0`` (exactly so for an equidistant lens), and
    a free ``cx`` wanders hundreds of pixels on wide fisheyes, bending every depression away
    from the image centre. ``fy`` keeps the given aspect ratio. The fit is used when its median
    column residual is under 2 px and nine in ten are within 6 px; otherwise the given
    intrinsics are returned with ``False``.
    """
    intr = camera.intrinsics
    u = np.linspace(0.0, intr.width - 1.0, 200)
    psi = np.unwrap(np.radians(model.azimuth_deg(u)))
    if not np.all(np.diff(psi) > 0):
        return intr, False
    half_w = 0.5 * intr.width
    fx0 = intr.width / float(psi[-1] - psi[0])

    def residual(p: FloatArray) -> FloatArray:
        fx, k1, k2, yaw0 = p
        th = psi - yaw0
        t2 = th * th
        return np.asarray((intr.cx + fx * th * (1 + k1 * t2 + k2 * t2 * t2) - u) / half_w)

    p0 = np.array([fx0, 0.0, 0.0, float(np.interp(intr.cx, u, psi))])
    try:
        fit = least_squares(residual, p0, loss="soft_l1", f_scale=1.0 / half_w, max_nfev=2000)
    except ValueError:
        return intr, False
    fx, k1, k2, yaw0 = fit.x
    t = np.linspace(0.0, float(np.max(np.abs(psi - yaw0))), 64)
    monotonic = bool(np.all(np.diff(t * (1 + k1 * t**2 + k2 * t**4)) > 0))
    res_px = np.abs(residual(fit.x)) * half_w
    good = _columns_fit(res_px)
    if not (fit.success and fx > 0 and monotonic and good):
        return intr, False
    lens = CameraIntrinsics(
        width=intr.width,
        height=intr.height,
        fx=float(fx),
        fy=float(fx * intr.fy / intr.fx),
        cx=intr.cx,
        cy=intr.cy,
        dist=(float(k1), float(k2), 0.0, 0.0),
        model="fisheye",
    )
    return lens, True


def _columns_fit(res_px: FloatArray) -> bool:
    """Whether a lens puts the model's columns where they are: median residual under 2 px and
    nine in ten within 6 px."""
    return bool(np.median(res_px) < 2.0 and np.quantile(res_px, 0.9) < 6.0)


@functools.lru_cache(maxsize=64)
def reproduces_model(intr: CameraIntrinsics, model: AzimuthModel) -> bool:
    """Whether the lens ``intr`` already gives the Stage II model's azimuths along the image's
    middle row, at the mounting that fits them best, by the criterion
    :func:`fit_lens_to_azimuth_model` holds its own fit to (median column residual under 2 px,
    nine in ten within 6 px). The mounting is free: a tilted camera bends that row's azimuth
    profile, which a lens fitted to the profile would take for distortion."""
    u = np.linspace(0.0, intr.width - 1.0, 200)
    uv = np.column_stack([u, np.full_like(u, intr.cy)])
    psi = np.radians(model.azimuth_deg(u, uv[:, 1]))
    rays = geometry.unproject_pixels(uv, intr)
    theta = np.unwrap(np.arctan2(rays[:, 0], rays[:, 2]))
    if not np.all(np.diff(theta) > 0):
        return False
    px_per_rad = np.gradient(u, theta)

    def residual(att_deg: FloatArray) -> FloatArray:
        d = rays @ geometry.vessel_from_camera(*att_deg).T
        az = np.arctan2(d[:, 1], d[:, 0])
        return np.asarray(np.angle(np.exp(1j * (az - psi))) * px_per_rad)

    yaw0 = float(np.degrees(np.median(np.angle(np.exp(1j * (psi - theta))))))
    fit = least_squares(residual, np.array([0.0, 0.0, yaw0]), max_nfev=200)
    res_px = np.abs(fit.fun)
    return _columns_fit(res_px)


def ipm_intrinsics(
    camera: CameraConfig, model: AzimuthModel | None, from_model: bool = True
) -> CameraIntrinsics:
    """The lens IPM uses for ``camera`` (:func:`ipm_lens`); Stage IV unprojects with it too."""
    return ipm_lens(camera, model, from_model)[0]


def ipm_lens(
    camera: CameraConfig, model: AzimuthModel | None, from_model: bool = True
) -> tuple[CameraIntrinsics, bool]:
    """With a converged Stage II model (and ``from_model``): the given intrinsics when they
    reproduce the model (:func:`reproduces_model`), else a lens fitted to the model when that
    fit is good; otherwise the given intrinsics. And whether the lens agrees with the model,
    which is when the cost may compare ray azimuths with the model's (the yaw term). A model
    that has not converged is not trusted with the lens: its profile rests on too few
    observations, and the yaw term would pull roll and pitch after its errors."""
    if model is None or not from_model or not model.converged:
        return camera.intrinsics, False
    if reproduces_model(camera.intrinsics, model):
        return camera.intrinsics, True
    return fit_lens_to_azimuth_model(camera, model)
