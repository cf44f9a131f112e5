"""The plausibility checks of a calibration: monotonic, physical bounds, version order."""

from __future__ import annotations

import numpy as np
import pytest
from anytimefusion.errors import InvalidInput
from anytimefusion.method import calibration, ipm
from anytimefusion.method.calibration.plausibility import (
    SPAN_FACTOR,
    check_attitude,
    check_azimuth_model,
    check_model_for_camera,
    version_follows,
)
from anytimefusion.method.frames import AzimuthModel, CameraConfig, CameraIntrinsics
from hypothesis import given, settings
from hypothesis import strategies as st


def _camera(width: int = 960, hfov: float = 120.0, yaw: float = -50.0) -> CameraConfig:
    intr = CameraIntrinsics(width, width * 9 // 16, 500.0, 500.0, width / 2, width * 9 / 32)
    return CameraConfig("left", intr, (0.0, -1.0, 6.0), yaw, hfov)


def _check(coeffs: tuple[float, ...], cam: CameraConfig, v_coeffs: tuple[float, ...] = ()) -> None:
    """A model of ``coeffs`` made for ``cam``'s image size, checked against ``cam``."""
    intr = cam.intrinsics
    model = AzimuthModel(cam.name, intr.width, coeffs, height=intr.height, v_coeffs=v_coeffs)
    check_model_for_camera(model, cam)


@settings(max_examples=60, deadline=None)
@given(
    width=st.integers(64, 4096),
    hfov=st.floats(20.0, 180.0),
    yaw=st.floats(-180.0, 180.0),
    scale=st.floats(1.001 / SPAN_FACTOR, 0.999 * SPAN_FACTOR),
    shift=st.floats(-0.49, 0.49),
)
def test_a_camera_like_model_is_plausible(
    width: int, hfov: float, yaw: float, scale: float, shift: float
) -> None:
    """Eq. 2 of any camera, its span scaled within the factor and its axis moved within
    half the field of view, passes."""
    cam = _camera(width, hfov, yaw)
    a, b = calibration.naive_model(cam).coeffs
    span = min(a * scale, 180.0)
    _check((span, b + shift * hfov), cam)


def test_the_poisoned_model_is_rejected() -> None:
    """Every column mapped to 90 deg: not increasing."""
    with pytest.raises(InvalidInput, match="not increasing"):
        _check((0.0, 90.0), _camera())


@pytest.mark.parametrize(
    ("coeffs", "reason"),
    [
        ((-60.0, -50.0), "not increasing"),  # mirrored
        ((1.0, 0.0, -60.0, -50.0), "not increasing"),  # turns back inside the image
        ((20.0, -50.0), "spans"),  # 40 deg of a 120 deg lens
        ((130.0, -50.0), "spans"),  # 260 deg
        ((60.0, 20.0), "optical axis"),  # looking 70 deg away from the nominal yaw
        ((60.0, float("nan")), "non-finite"),
    ],
)
def test_implausible_models_are_rejected(coeffs: tuple[float, ...], reason: str) -> None:
    with pytest.raises(InvalidInput, match=reason):
        _check(coeffs, _camera())


def test_a_model_for_another_image_size_is_rejected() -> None:
    with pytest.raises(InvalidInput, match="wide images"):
        check_azimuth_model((60.0, -50.0), (), 1280, 0, camera_width=960)


def test_row_terms_are_checked_at_the_top_and_the_bottom_row() -> None:
    cam = _camera()
    _check((60.0, -50.0), cam, v_coeffs=(1.0, 10.0, 0.0, 0.0))
    with pytest.raises(InvalidInput, match="not increasing"):  # slope 60 - 70 < 0 at t = -1
        _check((60.0, -50.0), cam, v_coeffs=(0.0, 70.0, 0.0, 0.0))


def test_without_the_camera_only_monotonic_and_a_turn_are_checked() -> None:
    check_azimuth_model((20.0, 170.0), (), 960, 0)
    with pytest.raises(InvalidInput, match="full turn"):
        check_azimuth_model((200.0, 0.0), (), 960, 0)
    with pytest.raises(InvalidInput, match="not increasing"):
        check_azimuth_model((0.0, 90.0), (), 960, 0)


def test_attitude_inside_stage_iii_box() -> None:
    cam = _camera(yaw=178.0)
    lower, upper = ipm.full_bounds(cam, ipm.IpmParamsConfig())
    box = (lower.tolist(), upper.tolist())
    check_attitude(0.0, 0.0, 178.0, *box)
    check_attitude(1.0, -1.0, -175.0, *box)  # across +-180 from the nominal yaw
    with pytest.raises(InvalidInput, match="yaw"):
        check_attitude(0.0, 0.0, 178.0 - float(upper[2] - lower[2]), *box)
    with pytest.raises(InvalidInput, match="roll"):
        check_attitude(float(upper[0]) + 0.1, 0.0, 178.0, *box)
    with pytest.raises(InvalidInput, match="pitch"):
        check_attitude(0.0, float(lower[1]) - 0.1, 178.0, *box)


def test_version_order() -> None:
    assert version_follows(1, 10, None)
    assert version_follows(5, 10, (4, 20))  # a larger version, whatever its stamp
    assert not version_follows(4, 20, (4, 20))  # the one in use again
    assert not version_follows(3, 15, (4, 20))  # an earlier one, late
    with pytest.raises(InvalidInput, match="does not follow"):
        version_follows(3, 25, (4, 20))
    with pytest.raises(InvalidInput, match="does not follow"):
        version_follows(4, 25, (4, 20))


def test_the_check_costs_little_on_a_wide_image() -> None:
    """Every column of the widest image a message may describe is evaluated."""
    cam = _camera(width=1 << 16)
    _check(tuple(np.polyfit([-1, 0, 1], [-110.0, -50.0, 10.0], 2)), cam)
