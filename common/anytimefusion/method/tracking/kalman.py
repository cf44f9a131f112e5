"""Vectorised constant-velocity Kalman filter over all tracks at once, map frame.

State per track: ``(x_east_m, y_north_m, vx_east_mps, vy_north_mps)``; covariance ``(4, 4)``.
Every function works on stacks: ``T`` tracks, ``D`` detections, ``K`` assigned pairs.

Measurement models
------------------
* position: ``z = H s``, ``H = [I2 0]``, with the first-order converted covariance of a polar
  measurement (range ``sigma_r``, bearing ``sigma_b``) at range ``r``, bearing ``b`` from
  ownship (Bar-Shalom, Li & Kirubarajan, sec. 10.4)::

      R = sigma_r^2 u u^T + (r sigma_b)^2 t t^T,   u = (sin b, cos b),  t = (cos b, -sin b)

* bearing only: ``z = atan2(dx, dy)`` linearised at the prediction (EKF),
  ``H = (dy, -dx, 0, 0) / r^2``.
"""

from __future__ import annotations

import numpy as np

from anytimefusion.method.frames import FloatArray

_POS = slice(0, 2)
_EYE4 = np.eye(4)[None]
_EYE4.setflags(write=False)


def transition_matrix(dt_s: float) -> FloatArray:
    """Constant-velocity transition ``F`` for a step of ``dt_s`` seconds, ``(4, 4)``."""
    f = np.eye(4)
    f[0, 2] = f[1, 3] = dt_s
    return f


def process_noise(dt_s: float, accel_psd_m2ps3: float) -> FloatArray:
    """Continuous white-noise acceleration process noise ``Q`` over ``dt_s``, ``(4, 4)``.

    ``accel_psd_m2ps3`` is the power spectral density ``q`` of the acceleration (m^2/s^3); the
    velocity then random-walks by ``sqrt(q dt)`` m/s per step.
    """
    q = accel_psd_m2ps3
    d3, d2 = dt_s**3 / 3.0, dt_s**2 / 2.0
    out = np.zeros((4, 4))
    out[0, 0] = out[1, 1] = q * d3
    out[0, 2] = out[2, 0] = out[1, 3] = out[3, 1] = q * d2
    out[2, 2] = out[3, 3] = q * dt_s
    return out


def predict(
    states: FloatArray, covs: FloatArray, dt_s: float, accel_psd_m2ps3: float
) -> tuple[FloatArray, FloatArray]:
    """Predict ``(T, 4)`` states and ``(T, 4, 4)`` covariances ``dt_s`` seconds ahead."""
    if dt_s <= 0.0 or states.shape[0] == 0:
        return states.copy(), covs.copy()
    f = transition_matrix(dt_s)
    q = process_noise(dt_s, accel_psd_m2ps3)
    new_states = states @ f.T
    new_covs = np.einsum("ij,tjk,lk->til", f, covs, f) + q
    return new_states, new_covs


def converted_covariance(
    range_m: FloatArray,
    bearing_rad: FloatArray,
    sigma_range_m: FloatArray,
    sigma_bearing_rad: FloatArray,
) -> FloatArray:
    """Map-frame covariance ``(D, 2, 2)`` (east, north) of polar measurements (see module doc).

    Parameters
    ----------
    range_m, bearing_rad : (D,) float64
        Range from ownship and bearing (clockwise from north, radians) of each measurement.
    sigma_range_m, sigma_bearing_rad : (D,) float64
        One-sigma range and bearing errors.
    """
    sin_b, cos_b = np.sin(bearing_rad), np.cos(bearing_rad)
    u = np.stack([sin_b, cos_b], axis=-1)
    t = np.stack([cos_b, -sin_b], axis=-1)
    var_r = np.asarray(sigma_range_m, dtype=np.float64) ** 2
    var_t = (np.asarray(range_m, dtype=np.float64) * sigma_bearing_rad) ** 2
    return (
        var_r[:, None, None] * u[:, :, None] * u[:, None, :]
        + var_t[:, None, None] * t[:, :, None] * t[:, None, :]
    )


def inv_det_2x2(m: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Inverse and determinant of a stack ``(..., 2, 2)`` of symmetric positive matrices."""
    a, b, c, d = m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1]
    det = a * d - b * c
    inv = np.empty_like(m)
    inv[..., 0, 0] = d / det
    inv[..., 0, 1] = -b / det
    inv[..., 1, 0] = -c / det
    inv[..., 1, 1] = a / det
    return inv, det


def position_gating(
    states: FloatArray, covs: FloatArray, z_m: FloatArray, r_m2: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Squared Mahalanobis distances and ``log det S`` for every (track, detection) pair.

    Returns two ``(T, D)`` arrays: ``d2[t, d] = nu^T S^-1 nu`` with ``nu = z_d - H s_t`` and
    ``S = H P_t H^T + R_d``, and ``log det S`` (for a likelihood-based assignment cost).
    """
    nu = z_m[None, :, :] - states[:, None, _POS]
    s = covs[:, None, _POS, _POS] + r_m2[None, :, :, :]
    s_inv, det = inv_det_2x2(s)
    d2 = np.einsum("tdi,tdij,tdj->td", nu, s_inv, nu)
    return d2, np.log(det)


def update_position(
    states: FloatArray, covs: FloatArray, z_m: FloatArray, r_m2: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Kalman update of ``K`` states ``(K, 4)`` with position measurements ``(K, 2)``, ``R``
    ``(K, 2, 2)``; Joseph form so the covariance stays symmetric positive definite."""
    if states.shape[0] == 0:
        return states.copy(), covs.copy()
    nu = z_m - states[:, _POS]
    s_inv, _ = inv_det_2x2(covs[:, _POS, _POS] + r_m2)
    gain = np.einsum("kij,kjl->kil", covs[:, :, _POS], s_inv)  # (K, 4, 2)
    new_states = states + np.einsum("kij,kj->ki", gain, nu)
    i_kh = np.repeat(_EYE4, states.shape[0], axis=0)  # (K, 4, 4) identities, writable
    i_kh[:, :, _POS] -= gain
    new_covs = np.einsum("kij,kjl,kml->kim", i_kh, covs, i_kh) + np.einsum(
        "kij,kjl,kml->kim", gain, r_m2, gain
    )
    return new_states, 0.5 * (new_covs + np.swapaxes(new_covs, 1, 2))


def bearing_jacobian(states: FloatArray, own_xy_m: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Predicted bearing (rad, clockwise from north) ``(T,)`` and its Jacobian ``(T, 4)``."""
    dx = states[:, 0] - own_xy_m[0]
    dy = states[:, 1] - own_xy_m[1]
    r2 = np.maximum(dx * dx + dy * dy, 1.0)
    h = np.zeros((states.shape[0], 4))
    h[:, 0] = dy / r2
    h[:, 1] = -dx / r2
    return np.arctan2(dx, dy), h


def update_bearing(
    states: FloatArray,
    covs: FloatArray,
    bearing_rad: FloatArray,
    sigma_bearing_rad: FloatArray,
    own_xy_m: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """EKF update of ``K`` states with bearing-only measurements ``(K,)`` from ``own_xy_m``."""
    if states.shape[0] == 0:
        return states.copy(), covs.copy()
    pred, h = bearing_jacobian(states, own_xy_m)
    nu = np.angle(np.exp(1j * (bearing_rad - pred)))
    ph = np.einsum("kij,kj->ki", covs, h)  # (K, 4)
    s = np.einsum("ki,ki->k", h, ph) + sigma_bearing_rad**2
    gain = ph / s[:, None]
    new_states = states + gain * nu[:, None]
    i_kh = np.eye(4)[None] - gain[:, :, None] * h[:, None, :]
    new_covs = np.einsum("kij,kjl,kml->kim", i_kh, covs, i_kh) + (
        gain[:, :, None] * gain[:, None, :] * (sigma_bearing_rad**2)[:, None, None]
    )
    return new_states, 0.5 * (new_covs + np.swapaxes(new_covs, 1, 2))


def bearing_gating(
    states: FloatArray,
    covs: FloatArray,
    bearing_rad: FloatArray,
    sigma_bearing_rad: FloatArray,
    own_xy_m: FloatArray,
) -> FloatArray:
    """Squared normalised bearing innovations ``(T, B)`` for every (track, bearing) pair."""
    pred, h = bearing_jacobian(states, own_xy_m)
    var_pred = np.einsum("ti,tij,tj->t", h, covs, h)
    nu = np.angle(np.exp(1j * (bearing_rad[None, :] - pred[:, None])))
    return nu**2 / (var_pred[:, None] + sigma_bearing_rad[None, :] ** 2)
