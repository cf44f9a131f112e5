"""Recording round trip and validation errors that name the frame and the field."""

import json

import cv2
import numpy as np
import pytest
from anytimefusion.errors import RecordingError
from anytimefusion.io import recording as rec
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
    CameraConfig,
    CameraFrame,
    CameraIntrinsics,
    CameraObject,
    Chart,
    ChartBuoy,
    Frame,
    NavSample,
    RadarConfig,
    RadarFrame,
    RadarObject,
    SensorConfig,
)


def _sensors() -> SensorConfig:
    intr = CameraIntrinsics(64, 32, 20.0, 20.0, 32.0, 16.0, (0.01, 0.0, 0.0, 0.0), "fisheye")
    cams = (
        CameraConfig("left", intr, (1.0, -0.5, 6.0), -55.0, 130.0),
        CameraConfig("right", intr, (1.0, 0.5, 6.0), 55.0, 130.0),
    )
    return SensorConfig("test", cams, RadarConfig(500.0, 64, 16, 1.5, 2.0), 35.5, 129.4)


def _frame(i: int, sensors: SensorConfig) -> Frame:
    rng = np.random.default_rng(i)
    radar_img = rng.integers(0, 4, (64, 16), dtype=np.uint8)
    contour = np.array([[10.0, 1.0], [11.0, 1.0], [11.0, 2.123456]])
    robj = RadarObject(3, 10.5, 5.0, contour, 2.0)
    cams = {}
    for c in sensors.cameras:
        img = rng.integers(0, 5, (32, 64), dtype=np.uint8)
        cams[c.name] = CameraFrame(c.name, 1000 + i, img, (CameraObject(1, (2, 3, 10, 12), 3),))
    nav = NavSample(1000 + i, 1.0, 2.0, 45.0, 1.5, 44.0)
    return Frame(i, 1000 + i, nav, RadarFrame(1000 + i, radar_img, (robj,)), cams)


def _truth(n: int) -> GroundTruth:
    intr = CameraIntrinsics(64, 32, 21.0, 21.0, 32.0, 16.0, (0.02, 0.0, 0.0, 0.0), "fisheye")
    frames = tuple(
        FrameTruth(
            i,
            1000 + i,
            OwnshipTruth(1.0, 2.0, 45.0, 1.0, -0.5),
            (ObjectState(7, 100.0, 50.0, 10.0, 2.0),),
            {"left": {1: CameraObjectTruth(7, -40.0, 110.0)}, "right": {}},
            {3: 7},
        )
        for i in range(n)
    )
    return GroundTruth(
        (PhysicalObject(7, "ship", 20.0, 5.0, 6.0, True, False),),
        (CameraTruth("left", intr, 1.0, 0.5, -52.0), CameraTruth("right", intr, -1.0, 0.2, 57.0)),
        frames,
    )


@pytest.fixture
def written(tmp_path):
    sensors = _sensors()
    chart = Chart((ChartBuoy("b1", 10.0, 20.0),), (np.array([[0.0, 0], [1, 0], [1, 1]]),))
    frames = [_frame(i, sensors) for i in range(3)]
    n = rec.write_recording(tmp_path / "r", sensors, chart, frames, _truth(3), source="unit")
    assert n == 3
    return tmp_path / "r", sensors, chart, frames


def test_round_trip(written):
    path, sensors, chart, frames = written
    r = rec.open_recording(path)
    assert len(r) == 3
    assert r.sensors == sensors
    assert r.chart.buoys == chart.buoys
    assert not hasattr(r, "truth")
    for a, b in zip(frames, r, strict=True):
        assert a.nav == b.nav and a.stamp_ns == b.stamp_ns
        np.testing.assert_array_equal(a.radar.image, b.radar.image)
        np.testing.assert_allclose(
            a.radar.objects[0].contour_vessel, b.radar.objects[0].contour_vessel, atol=1e-3
        )
        for name in a.cameras:
            np.testing.assert_array_equal(a.cameras[name].image, b.cameras[name].image)
            assert a.cameras[name].objects == b.cameras[name].objects
    truth = rec.read_truth(path)
    assert truth == _truth(3)
    assert rec.validate_recording(path) == 3


def test_no_truth_is_none(tmp_path):
    sensors = _sensors()
    rec.write_recording(tmp_path / "r", sensors, Chart(()), [_frame(0, sensors)])
    assert rec.read_truth(tmp_path / "r") is None
    assert json.loads((tmp_path / "r" / "manifest.json").read_text())["has_truth"] is False


def test_bad_radar_shape_names_frame_and_field(written):
    path = written[0]
    cv2.imwrite(str(path / "frames" / "000002" / "radar.png"), np.zeros((64, 15), np.uint8))
    r = rec.open_recording(path)
    r.frame(1)
    with pytest.raises(RecordingError, match=r"frame 2: radar.png: shape \(64, 15\) != \(64, 16\)"):
        r.frame(2)


def test_bad_box_names_frame_and_field(written):
    path = written[0]
    p = path / "frames" / "000001" / "frame.json"
    d = json.loads(p.read_text())
    d["cameras"]["right"]["objects"][0]["box_uv"] = [2, 3, 100, 12]
    p.write_text(json.dumps(d))
    with pytest.raises(RecordingError, match=r"frame 1: .*cameras.right.objects\[0\]: box_uv"):
        rec.open_recording(path).frame(1)


def test_missing_field_and_image(written):
    path = written[0]
    p = path / "frames" / "000000" / "frame.json"
    d = json.loads(p.read_text())
    del d["nav"]["heading_deg"]
    p.write_text(json.dumps(d))
    with pytest.raises(RecordingError, match=r"frame 0: frame.json: nav: heading_deg: missing"):
        rec.open_recording(path).frame(0)
    (path / "frames" / "000001" / "cam_left.png").unlink()
    with pytest.raises(RecordingError, match=r"frame 1: cam_left.png: missing"):
        rec.open_recording(path).frame(1)


def test_bad_class_and_manifest(written):
    path = written[0]
    cv2.imwrite(str(path / "frames" / "000001" / "cam_left.png"), np.full((32, 64), 9, np.uint8))
    with pytest.raises(RecordingError, match=r"frame 1: cam_left.png: class id 9"):
        rec.open_recording(path).frame(1)
    m = json.loads((path / "manifest.json").read_text())
    m["version"] = 99
    (path / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(RecordingError, match=r"manifest.json: version"):
        rec.open_recording(path)


def test_writer_incomplete_is_rejected(tmp_path):
    sensors = _sensors()
    w = rec.RecordingWriter(tmp_path / "r", sensors, Chart(()))
    w.add(_frame(0, sensors))
    with pytest.raises(RecordingError, match="complete"):
        rec.open_recording(tmp_path / "r")
    w.close()
    assert len(rec.open_recording(tmp_path / "r")) == 1


def test_sensors_chart_dict_helpers():
    s = _sensors()
    assert rec.sensors_from_dict(json.loads(json.dumps(rec.sensors_to_dict(s)))) == s
    d = rec.sensors_to_dict(s)
    d["cameras"][0]["intrinsics"]["model"] = "weird"
    with pytest.raises(RecordingError, match=r"cameras\[0\]\.intrinsics: model"):
        rec.sensors_from_dict(d)


@pytest.mark.parametrize("n", [0, 4, 5, 8, 12, 14])
def test_pinhole_lenses_take_opencvs_distortion_vectors(n):
    s = _sensors()
    intr = CameraIntrinsics(64, 32, 20.0, 20.0, 32.0, 16.0, tuple(0.01 * k for k in range(n)))
    s = SensorConfig(
        s.vessel,
        (CameraConfig("c", intr, (1.0, 0.0, 6.0), 0.0, 90.0),),
        s.radar,
        s.ref_lat_deg,
        s.ref_lon_deg,
    )
    assert rec.sensors_from_dict(json.loads(json.dumps(rec.sensors_to_dict(s)))) == s


@pytest.mark.parametrize(("model", "n"), [("pinhole", 3), ("pinhole", 6), ("fisheye", 5)])
def test_other_distortion_lengths_are_refused(model, n):
    d = rec.sensors_to_dict(_sensors())
    d["cameras"][0]["intrinsics"].update(model=model, dist=[0.0] * n)
    with pytest.raises(RecordingError, match=rf"a {model} lens takes .* got {n}"):
        rec.sensors_from_dict(d)


def test_writer_replaces_a_recording_but_not_other_files(tmp_path):
    sensors = _sensors()
    rec.write_recording(tmp_path / "r", sensors, Chart(()), [_frame(i, sensors) for i in range(3)])
    rec.write_recording(tmp_path / "r", sensors, Chart(()), [_frame(0, sensors)])
    assert len(rec.open_recording(tmp_path / "r")) == 1
    assert not (tmp_path / "r" / "frames" / "000002").exists()
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "thesis.tex").write_text("precious")
    with pytest.raises(RecordingError, match="not a recording"):
        rec.RecordingWriter(tmp_path / "other", sensors, Chart(()))
    assert (tmp_path / "other" / "thesis.tex").exists()
