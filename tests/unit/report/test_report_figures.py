"""The report's pure parts: radar top view, figure functions, collection helpers, HTML."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from anytimefusion.evaluation.report.collect import view_around
from anytimefusion.evaluation.report.figures_calib import (
    PositionTrace,
    azimuth_figure,
    calibration_figure,
    ipm_figure,
)
from anytimefusion.evaluation.report.figures_fusion import fusion_figure, tracks_figure
from anytimefusion.evaluation.report.html import FigureEntry, Section, render_page, results_table
from anytimefusion.evaluation.report.style import png_bytes, radar_top_view
from anytimefusion.method import calibration
from anytimefusion.method.frames import (
    CameraConfig,
    CameraFrame,
    CameraIntrinsics,
    CameraObject,
    Frame,
    NavSample,
    RadarClass,
    RadarConfig,
    RadarFrame,
    RadarObject,
    SensorConfig,
    Track,
)
from anytimefusion.method.fusion import ErrorPolygon, FusionResult

RADAR = RadarConfig(range_m=500.0, n_azimuth=360, n_range=100, beamwidth_deg=1.5, scan_period_s=2.0)
CAM = CameraConfig(
    name="left",
    intrinsics=CameraIntrinsics(width=200, height=100, fx=80.0, fy=80.0, cx=100.0, cy=50.0),
    position_m=(0.0, 0.0, 5.0),
    nominal_yaw_deg=0.0,
    hfov_deg=100.0,
)
SENSORS = SensorConfig("ownship", (CAM,), RADAR, 35.0, 129.0)


def _texts(fig) -> str:
    out = [t.get_text() for t in fig.texts]
    for ax in fig.axes:
        out.append(ax.get_title())
        leg = ax.get_legend()
        if leg is not None:
            out.extend(t.get_text() for t in leg.get_texts())
    return " | ".join(out)


def _frame() -> Frame:
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), dtype=np.uint8)
    image[10:13, 40:44] = int(RadarClass.OBJECT)  # ~10-13 deg, 200-220 m
    image[200:260, 80:] = int(RadarClass.LAND)
    contour = np.array([[200.0, 35.0], [220.0, 35.0], [220.0, 50.0], [200.0, 50.0]])
    ro = RadarObject(7, 210.0, 11.5, contour, 300.0)
    cam_img = np.ones((100, 200), dtype=np.uint8)
    cam_img[:45] = 0
    co = CameraObject(3, (120.0, 44.0, 126.0, 52.0), 4)
    return Frame(
        index=5,
        stamp_ns=10**18,
        nav=NavSample(10**18, 0.0, 0.0, 0.0),
        radar=RadarFrame(10**18, image, (ro,)),
        cameras={"left": CameraFrame("left", 10**18, cam_img, (co,))},
    )


def test_radar_top_view_puts_cells_where_they_are() -> None:
    frame = _frame()
    classes, extent = radar_top_view(frame.radar.image, RADAR, (-500, 500, -500, 500), pixels=500)
    assert classes.shape == (500, 500) and extent == (-500, 500, -500, 500)
    # (fwd 210, stbd 42) is in the object blob: row from the top, column from the left
    row, col = int((500 - 210) / 2), int((42 + 500) / 2)
    assert classes[row, col] == RadarClass.OBJECT
    assert classes[0, 0] == RadarClass.EMPTY  # corner beyond the radar range
    assert (classes == RadarClass.LAND).sum() > 100


def test_calibration_figure_shows_inliers_outliers_and_the_fit() -> None:
    st = calibration.initial_state(CAM)
    u = np.linspace(5, 195, 60)
    az = -50.0 + u / 2.0
    rng = np.full(60, 200.0)
    inlier = np.ones(60, dtype=bool)
    inlier[::10] = False
    st = replace(
        st,
        cam_u=u,
        cam_v=np.full(60, 50.0),
        cam_match=np.arange(60),
        cam_inlier=inlier,
        rad_range_m=rng,
        rad_azimuth_deg=az,
        rad_obs=np.arange(60),
        cam_obs=np.arange(60),
    )
    model = replace(
        calibration.naive_model(CAM), inliers=54, outliers=6, converged=True, rmse_deg=0.3
    )
    fig = calibration_figure({"left": st}, {"left": model}, (CAM,))
    text = _texts(fig)
    assert "outliers (6)" in text and "inliers (54)" in text
    assert "outlier/inlier 6/54" in text and "converged" in text
    assert len(fig.axes) == 2
    assert png_bytes(fig)[:4] == b"\x89PNG"


def test_azimuth_and_fusion_figures_draw_rays_polygons_and_pairs() -> None:
    frame = _frame()
    model = replace(calibration.naive_model(CAM), coeffs=(45.0, 2.0))
    fig = azimuth_figure(frame, SENSORS, {"left": model}, (-300, 300, -100, 500), (7,))
    assert "1 box rays" in _texts(fig)
    red, green = fig.axes[0].lines, fig.axes[1].lines
    assert len(red) >= 2 and len(green) >= 2  # contour + ray each
    poly = ErrorPolygon(
        camera_refs=(("left", 3),),
        azimuth_deg=np.array([10.0, 12.0, 14.0]),
        near_m=np.array([190.0, 190.0, 190.0]),
        far_m=np.array([230.0, 230.0, 230.0]),
        radar_hit=np.array([True, True, True]),
    )
    result = FusionResult(5, 10**18, (), (("left", 3, 7, 0.8),), polygon_source=(poly,))
    fig10 = fusion_figure(frame, SENSORS, result, "test")
    text = _texts(fig10)
    assert "1 error polygons, 1 matched pairs, 1 radar objects" in text
    annotations = [t.get_text() for t in fig10.axes[0].texts]
    assert "L3→#7 (0.80)" in annotations


def test_ipm_and_tracks_figures() -> None:
    n = 10
    rng = np.random.default_rng(1)
    trace = PositionTrace(
        "static buoy #1",
        np.arange(n),
        rng.normal(0, 30, (n, 2)),
        rng.normal(0, 5, (n, 2)),
        rng.normal(0, 3, (n, 2)),
        np.zeros((n, 2)),
    )
    text = _texts(ipm_figure(trace))
    assert "camera, IPM x(0) (n=10, RMS error" in text and "radar (n=10" in text
    t = Track(1, "confirmed", "fused", 3, 10.0, 20.0, 0.0, 1.0, 50.0, 10.0, 5.0, 1.0, 2.0, 3, 3, 0)
    fig = tracks_figure(
        np.zeros((2, 2)),
        [(t,), (replace(t, y_m=21.0),)],
        {9: np.ones((2, 2))},
        np.array([1.0, 2.0]),
    )
    assert "1 confirmed tracks" in _texts(fig)


def test_view_around_is_square_and_holds_the_points() -> None:
    s0, s1, f0, f1 = view_around(np.array([[400.0, -50.0], [420.0, 30.0]]), pad_m=10.0, min_m=100.0)
    assert s1 - s0 == pytest.approx(f1 - f0)
    assert f0 <= 0.0 and f1 >= 430.0 and s0 <= -60.0 and s1 >= 40.0


def test_results_table_puts_the_paper_beside_ours_and_the_page_is_self_contained() -> None:
    paper = {"accuracy": 152 / 162, "successes": 152, "gt_pairs": 162, "fp": 3, "fn": 2}
    row = {
        "method": "error_polygon", "ac": True, "ipmo": True, "score": "overlap",
        "tables": ["II", "III"], "accuracy": 0.5, "successes": 5, "gt_pairs": 10, "fp": 1,
        "fn": 2, "id_switch": 3, "f1": 0.6, "paper": {**paper, "id_switch": 8},
    }  # fmt: skip
    table = results_table({"set2": [row]}, "II")
    assert "50.00% (5/10)" in table and "93.83% (152/162)" in table
    page = render_page(
        "t", "s", [Section("a", "A", figures=[FigureEntry("f.png", "F", "cap", b"\x89PNG")])], True
    )
    assert "data:image/png;base64," in page and "http" not in page
