"""Whether a calibration can be true of its camera: the checks every consumer and the store
run before a Stage II azimuth model or a Stage III attitude is used or kept.

Each function takes plain values and raises :class:`~anytimefusion.errors.InvalidInput` with
the reason when the calibration cannot be right:

* **Azimuth model** (:func:`check_azimuth_model`): made for the camera's image width (and
  height, when it has row terms); strictly increasing over the image columns ``0 .. width``
  (relative azimuth grows clockwise, as the column does; with row terms at the top and the
  bottom row, which bound every row since the slope is linear in the row); an azimuth span
  ``az(width) - az(0)`` within ``[hfov / SPAN_FACTOR, min(hfov * SPAN_FACTOR, 360)]`` of the
  nominal horizontal field of view; and the centre column's azimuth within ``hfov / 2`` of the
  nominal yaw (the optical axis lies inside the nominal field of view). Without the camera's
  configuration only the width-free part is checked: monotonic, span within ``(0, 360]``.
* **Attitude** (:func:`check_attitude`): roll, pitch and yaw inside Stage III's search box
  (``method.ipm.full_bounds``; the yaw compared on the circle).
* **Version** (:func:`version_follows`): a calibration's ``version`` grows per camera and
  fingerprint; a message stamped later than the one in use must carry a larger version.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from anytimefusion.errors import InvalidInput
from anytimefusion.method import geometry
from anytimefusion.method.frames import AzimuthModel, CameraConfig

SPAN_FACTOR = 2.0
"""How far the azimuth span of a model may lie from the nominal field of view (a factor):
a nominal field of view can be off by a lens told wrong, not by a factor of two."""


def _azimuths(
    coeffs: Sequence[float], v_coeffs: Sequence[float], width: int, height: int, t: float
) -> np.ndarray:
    """Azimuth (deg) of every column ``0 .. width`` at the scaled row ``t`` (``AzimuthModel``'s
    polynomial; the row terms only when the model has them)."""
    s = 2.0 * np.arange(width + 1, dtype=np.float64) / width - 1.0
    psi = np.polyval(np.asarray(coeffs, dtype=np.float64), s)
    if v_coeffs and height > 0:
        terms = np.zeros(4)
        terms[: min(len(v_coeffs), 4)] = v_coeffs[:4]  # (c_t, c_st, c_s2t, c_t2)
        psi = psi + terms @ np.stack([np.full_like(s, t), s * t, s * s * t, np.full_like(s, t * t)])
    return np.asarray(psi, dtype=np.float64)


def check_azimuth_model(
    coeffs: Sequence[float],
    v_coeffs: Sequence[float],
    width: int,
    height: int,
    *,
    camera_width: int | None = None,
    camera_height: int | None = None,
    hfov_deg: float | None = None,
    nominal_yaw_deg: float | None = None,
) -> None:
    """Raise ``InvalidInput`` unless the model (``AzimuthModel`` fields) can be the camera's:
    see the module's bounds. The camera's values (``None``: not known) add the size, span and
    axis checks."""
    if camera_width is not None and width != camera_width:
        raise InvalidInput(f"model is for {width} px wide images, the camera's are {camera_width}")
    if camera_height is not None and v_coeffs and height not in (0, camera_height):
        raise InvalidInput(
            f"model is for {height} px high images, the camera's are {camera_height}"
        )
    rows = (-1.0, 1.0) if v_coeffs and height > 0 else (0.0,)
    spans = []
    for t in rows:
        az = _azimuths(coeffs, v_coeffs, width, height, t)
        if not np.isfinite(az).all():
            raise InvalidInput("model gives non-finite azimuths")
        steps = np.diff(az)
        if not (steps > 0).all():
            u = int(np.argmin(steps))
            raise InvalidInput(
                f"model is not increasing over the image columns (column {u}: "
                f"{az[u]:.3f} -> {az[u + 1]:.3f} deg)"
            )
        spans.append(float(az[-1] - az[0]))
    span = max(spans)
    if hfov_deg is None:
        if span > 360.0:
            raise InvalidInput(f"model spans {span:.1f} deg, more than a full turn")
        return
    lo, hi = hfov_deg / SPAN_FACTOR, min(hfov_deg * SPAN_FACTOR, 360.0)
    if not (lo <= min(spans) and span <= hi):
        raise InvalidInput(
            f"model spans {min(spans):.1f}..{span:.1f} deg over the image; a camera of "
            f"{hfov_deg:g} deg nominal field of view spans {lo:g}..{hi:g}"
        )
    if nominal_yaw_deg is not None:
        centre = _azimuths(coeffs, (), 2, 0, 0.0)[1]
        off = abs(float(geometry.wrap_180(centre - nominal_yaw_deg)))
        if off > hfov_deg / 2.0:
            raise InvalidInput(
                f"model puts the optical axis at {centre:.1f} deg, {off:.1f} deg from the "
                f"nominal yaw {nominal_yaw_deg:g} (more than half the {hfov_deg:g} deg field "
                "of view)"
            )


def check_attitude(
    roll_deg: float,
    pitch_deg: float,
    yaw_deg: float,
    lower_deg: Sequence[float],
    upper_deg: Sequence[float],
) -> None:
    """Raise ``InvalidInput`` unless ``(roll, pitch, yaw)`` lies inside the search box
    ``[lower, upper]`` (degrees, per axis; the yaw compared on the circle)."""
    values = (roll_deg, pitch_deg, yaw_deg)
    for name, value, lo, hi in zip(
        ("roll", "pitch", "yaw"), values, lower_deg, upper_deg, strict=True
    ):
        centre, half = (lo + hi) / 2.0, (hi - lo) / 2.0
        off = float(geometry.wrap_180(value - centre)) if name == "yaw" else value - centre
        if abs(off) > half + 1e-9:
            raise InvalidInput(
                f"{name} {value:.3f} deg is outside Stage III's search box [{lo:g}, {hi:g}]"
            )


def version_follows(version: int, stamp_ns: int, last: tuple[int, int] | None) -> bool:
    """Whether a calibration ``(version, stamp_ns)`` follows ``last``, the ``(version,
    stamp_ns)`` in use (``None``: none yet). ``True``: a larger version, to be used; ``False``:
    the one in use or an earlier one stamped no later, a late copy to ignore; raises
    ``InvalidInput`` for a version at or below the one in use with a later stamp."""
    if last is None or version > last[0]:
        return True
    if stamp_ns <= last[1]:
        return False
    raise InvalidInput(
        f"version {version} does not follow version {last[0]} in use (it is stamped later)"
    )


def check_model_for_camera(model: AzimuthModel, camera: CameraConfig) -> None:
    """:func:`check_azimuth_model` of ``model`` against ``camera``'s configuration."""
    intr = camera.intrinsics
    check_azimuth_model(
        model.coeffs,
        model.v_coeffs,
        model.width,
        model.height,
        camera_width=intr.width,
        camera_height=intr.height,
        hfov_deg=camera.hfov_deg,
        nominal_yaw_deg=camera.nominal_yaw_deg,
    )


def model_fits_camera(model: AzimuthModel, camera: CameraConfig) -> bool:
    """Whether :func:`check_model_for_camera` accepts ``model`` (what the calibration
    service publishes, and what the offline pipeline uses, to agree)."""
    try:
        check_model_for_camera(model, camera)
    except InvalidInput:
        return False
    return True
