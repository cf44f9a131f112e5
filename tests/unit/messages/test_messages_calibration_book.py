"""What a consumer accepts of the calibration on the bus: its camera's fingerprint, plausible,
in version order; a rejected message leaves the model in use in place."""

from __future__ import annotations

from dataclasses import replace

import pytest
from anytimefusion.errors import InvalidInput
from anytimefusion.io.calibration import CalibrationBook
from anytimefusion.io.messages import AzimuthModelMsg, IpmParamsMsg
from anytimefusion.method.calibration import sensor_fingerprints
from anytimefusion.method.frames import CameraConfig, CameraIntrinsics, RadarConfig, SensorConfig

LEFT = CameraConfig(
    "left", CameraIntrinsics(960, 540, 500.0, 500.0, 480.0, 270.0), (0.0, -1.0, 6.0), -50.0, 120.0
)
SENSORS = SensorConfig("ownship", (LEFT,), RadarConfig(1500.0, 1024, 512, 1.0, 2.5), 58.0, 11.0)
FP = sensor_fingerprints(SENSORS)["left"]


def _model(
    version: int, coeffs: tuple[float, ...] = (60.0, -48.0), **kw: object
) -> AzimuthModelMsg:
    fields = dict(source="cal", stamp_ns=1000 + version, camera="left", fingerprint=FP, width=960)
    return AzimuthModelMsg(version=version, coeffs=coeffs, **{**fields, **kw})


def _book() -> CalibrationBook:
    book = CalibrationBook()
    book.set_sensors(SENSORS)
    return book


def test_models_before_the_sensors_wait_for_them() -> None:
    book = CalibrationBook()
    assert not book.offer(_model(1))
    assert not book.offer(_model(2, (0.0, 90.0)))  # the newest waits
    changed, errors = book.set_sensors(SENSORS)
    assert changed == ["left"]
    assert len(errors) == 1 and "not increasing" in str(errors[0])
    assert book.azimuth == {} and book.rejected == 1


def test_the_poisoned_model_leaves_the_good_one_in_use() -> None:
    book = _book()
    assert book.offer(_model(7))
    good = book.azimuth["left"]
    poison = _model(1_000_000, (0.0, 90.0), source="evil-client")
    with pytest.raises(InvalidInput, match="azimuth of left: model is not increasing"):
        book.offer(poison)
    assert book.azimuth["left"] is good
    assert book.versions() == {"v_azimuth_left": 7}
    assert book.rejected == 1 and "not increasing" in book.last_reason
    assert book.offer(_model(8))  # the real calibration carries on


def test_another_cameras_model_is_never_applied() -> None:
    book = _book()
    with pytest.raises(InvalidInput, match="fingerprint"):
        book.offer(_model(1, fingerprint="0" * 16))
    other = replace(SENSORS, vessel="othership")
    assert sensor_fingerprints(other)["left"] != FP
    with pytest.raises(InvalidInput, match="no such camera"):
        book.offer(_model(1, camera="bow"))
    assert book.azimuth == {}


def test_a_changed_camera_loses_its_model() -> None:
    book = _book()
    assert book.offer(_model(3))
    moved = replace(SENSORS, cameras=(replace(LEFT, nominal_yaw_deg=-40.0),))
    changed, _ = book.set_sensors(moved)
    assert changed == ["left"] and book.azimuth == {}
    with pytest.raises(InvalidInput, match="fingerprint"):
        book.offer(_model(4))  # learned on the camera as it was


def test_version_order_and_late_copies() -> None:
    book = _book()
    assert book.offer(_model(5))
    assert not book.offer(_model(5))  # the same again
    assert not book.offer(_model(4))  # an older one, late
    with pytest.raises(InvalidInput, match="does not follow"):
        book.offer(_model(4, stamp_ns=10_000))


def test_attitude_outside_the_search_box_is_rejected() -> None:
    book = _book()
    fields = dict(source="ipm", camera="left", fingerprint=FP, roll_deg=0.0, pitch_deg=0.0)
    assert book.offer(IpmParamsMsg(version=1, stamp_ns=1, yaw_deg=-47.0, **fields))
    with pytest.raises(InvalidInput, match="yaw"):
        book.offer(IpmParamsMsg(version=2, stamp_ns=2, yaw_deg=40.0, **fields))
    assert book.ipm["left"].yaw_deg == -47.0
