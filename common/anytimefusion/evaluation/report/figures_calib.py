"""The calibration figures: Stage II curve (paper Fig. 7), azimuth before/after over the radar
image (Fig. 8) and obstacle positions before/after IPM optimisation (Fig. 9).

Pure: results of the pipeline in, :class:`~matplotlib.figure.Figure` out. The azimuths and
ranges drawn are those the stages' own functions give (``AzimuthModel.azimuth_deg``,
``fusion.box_rays``); nothing of the method is re-implemented here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from anytimefusion.evaluation.report.style import (
    AFTER,
    BEFORE,
    RADAR,
    TRUTH,
    new_figure,
    show_radar,
)
from anytimefusion.method.calibration import (
    CalibrationParams,
    CalibrationState,
    interval_counts,
    naive_model,
)
from anytimefusion.method.calibration.stage2 import target_azimuth_deg
from anytimefusion.method.frames import (
    AzimuthModel,
    CameraClass,
    CameraConfig,
    Frame,
    SensorConfig,
)
from anytimefusion.method.geometry import polar_to_vessel


# ----------------------------------------------------------------------------- Fig. 7
def calibration_figure(
    states: Mapping[str, CalibrationState],
    models: Mapping[str, AzimuthModel],
    cameras: Sequence[CameraConfig],
    params: CalibrationParams | None = None,
) -> Figure:
    """Paper Fig. 7: per camera, the matched (camera column ``u``, radar target azimuth)
    samples of Stage II, inliers and outliers, the fitted polynomial and the naive Eq. 2 line;
    below, inliers per ``u`` interval against the termination rule.

    Parameters
    ----------
    states : camera name -> CalibrationState
        Stage II states at the end of the calibration run.
    models : camera name -> AzimuthModel
        The models fitted from them (cameras without one show the samples only).
    cameras : sequence of CameraConfig
    params : CalibrationParams, optional
        Where the fit targets are measured from and the interval rule (defaults otherwise).
    """
    p = params or CalibrationParams()
    cams = [c for c in cameras if c.name in states]
    fig = new_figure(6.0 * max(1, len(cams)), 6.2)
    grid = fig.add_gridspec(2, max(1, len(cams)), height_ratios=(3.2, 1.0))
    for k, cam in enumerate(cams):
        st = states[cam.name]
        ax = fig.add_subplot(grid[0, k])
        bars = fig.add_subplot(grid[1, k], sharex=ax)
        matched = st.cam_match >= 0
        u = st.cam_u[matched]
        inl = st.cam_inlier[matched]
        rad = st.cam_match[matched]
        target = target_azimuth_deg(
            st, st.rad_range_m[rad], st.rad_azimuth_deg[rad], p.azimuth_origin
        )
        grid_u = np.linspace(0.0, cam.intrinsics.width, 200)
        ax.scatter(
            u[~inl],
            target[~inl],
            s=14,
            marker="x",
            color=BEFORE,
            label=f"outliers ({int((~inl).sum())})",
        )
        ax.scatter(
            u[inl], target[inl], s=12, color=RADAR, alpha=0.8, label=f"inliers ({int(inl.sum())})"
        )
        ax.plot(
            grid_u,
            naive_model(cam).azimuth_deg(grid_u),
            "--",
            color=TRUTH,
            lw=1.2,
            label="naive Eq. 2",
        )
        model = models.get(cam.name)
        title = f"{cam.name} camera"
        if model is not None:
            ax.plot(
                grid_u, model.azimuth_deg(grid_u), color=AFTER, lw=2.0, label="Stage II polynomial"
            )
            title += (
                f": outlier/inlier {model.outliers}/{model.inliers}, "
                f"RMSE {model.rmse_deg:.2f}°, {'converged' if model.converged else 'not converged'}"
            )
        ax.set_title(title, fontsize=10)
        ax.set_ylabel("radar azimuth of the match (deg, from camera)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
        counts = interval_counts(u[inl], st.width, p.n_intervals)
        edges = np.linspace(0.0, st.width, p.n_intervals + 1)
        colours = [AFTER if c >= p.min_per_interval else BEFORE for c in counts]
        bars.bar(
            edges[:-1], counts, width=np.diff(edges), align="edge", color=colours, edgecolor="white"
        )
        bars.axhline(p.min_per_interval, color=TRUTH, lw=1, ls=":")
        bars.set_xlim(0, st.width)
        bars.set_xlabel("camera column u (px)")
        bars.set_ylabel(f"inliers / interval\n(need {p.min_per_interval})", fontsize=8)
    if not cams:
        fig.text(0.5, 0.5, "no Stage II state", ha="center")
    return fig


# ----------------------------------------------------------------------------- Fig. 8
def _box_columns(objs: Sequence[object]) -> tuple[np.ndarray, np.ndarray]:
    boxes = np.array([o.box_uv for o in objs], dtype=np.float64).reshape(-1, 4)  # type: ignore[attr-defined]
    return 0.5 * (boxes[:, 0] + boxes[:, 2]), boxes[:, 3] - 0.5


def azimuth_figure(
    frame: Frame,
    sensors: SensorConfig,
    models: Mapping[str, AzimuthModel],
    extent_m: tuple[float, float, float, float] | None = None,
    highlight_radar_ids: Sequence[int] = (),
) -> Figure:
    """Paper Fig. 8: the radar image of one frame (top view, head-up) with the azimuth ray of
    every camera box drawn from its camera, left with the naive Eq. 2 azimuth (before
    calibration), right with the Stage II models (after). Buoys are drawn thick; radar object
    contours in blue, ``highlight_radar_ids`` (e.g. the buoys' radar partners) filled.
    """
    r = sensors.radar.range_m
    ext = extent_m or (-r, r, -r, r)
    ray_len = 2.0 * max(abs(v) for v in ext)
    fig = new_figure(13.0, 6.8)
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    marked = set(highlight_radar_ids)
    for ax, which in zip(axes, ("before", "after"), strict=True):
        show_radar(ax, frame.radar.image, sensors.radar, ext)
        for o in frame.radar.objects:
            c = o.contour_vessel
            if len(c) >= 2:
                closed = np.vstack([c, c[:1]])
                ax.plot(closed[:, 1], closed[:, 0], color=RADAR, lw=1.0)
                if o.object_id in marked:
                    ax.fill(closed[:, 1], closed[:, 0], color=RADAR, alpha=0.5)
        n_rays = 0
        for cam in sensors.cameras:
            cf = frame.cameras.get(cam.name)
            if cf is None or not cf.objects:
                continue
            u, v = _box_columns(cf.objects)
            naive = naive_model(cam)
            model = naive if which == "before" else models.get(cam.name, naive)
            az = model.azimuth_deg(u, v)
            colour = BEFORE if which == "before" else AFTER
            for obj, a in zip(cf.objects, az, strict=True):
                f_end, s_end = polar_to_vessel(ray_len, a)
                buoy = obj.class_id == int(CameraClass.BUOY)
                ax.plot(
                    [cam.position_m[1], cam.position_m[1] + s_end],
                    [cam.position_m[0], cam.position_m[0] + f_end],
                    color=colour,
                    lw=1.8 if buoy else 0.7,
                    alpha=0.9 if buoy else 0.5,
                )
                n_rays += 1
        ax.plot([], [], color=RADAR, label="radar object contours")
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
        ax.set_aspect("equal")
        label = "before: naive Eq. 2 azimuth" if which == "before" else "after: Stage II models"
        ax.set_title(f"frame {frame.index}, {label} ({n_rays} box rays; thick = buoy)", fontsize=10)
        ax.set_xlabel("starboard (m)")
        ax.legend(fontsize=8, loc="lower left")
    axes[0].set_ylabel("ahead (m)")
    return fig


# ----------------------------------------------------------------------------- Fig. 9
@dataclass(frozen=True)
class PositionTrace:
    """Positions of one static object over frames, map frame relative to ``origin_xy``, m.

    Rows are frames (NaN where that source has no position): camera-derived with ``x(0)``,
    camera-derived with the Stage III attitude, the radar object's centroid, and the truth.
    """

    label: str
    frames: np.ndarray
    camera_x0: np.ndarray  # (N, 2) east, north
    camera_ipmo: np.ndarray
    radar: np.ndarray
    truth: np.ndarray


def rms_error_m(xy: np.ndarray, truth: np.ndarray) -> float:
    """RMS distance (m) of the finite rows of ``xy`` from ``truth`` (both ``(N, 2)``)."""
    d = np.hypot(*(xy - truth).T)
    d = d[np.isfinite(d)]
    return float(np.sqrt(np.mean(d * d))) if d.size else float("nan")


def ipm_figure(trace: PositionTrace) -> Figure:
    """Paper Fig. 9: a static object's positions across frames as the camera gives them with
    ``x(0)`` and with the optimised IPM attitude, against the radar's positions (and truth);
    right, their ranges per frame."""
    fig = new_figure(12.5, 5.6)
    ax, ax_r = fig.subplots(1, 2, width_ratios=(1.1, 1.0))
    series = (
        ("camera, IPM x(0)", trace.camera_x0, BEFORE, "o"),
        ("camera, IPM optimised", trace.camera_ipmo, AFTER, "o"),
        ("radar", trace.radar, RADAR, "s"),
    )
    for label, xy, colour, marker in series:
        n = int(np.all(np.isfinite(xy), axis=1).sum())
        rms = rms_error_m(xy, trace.truth)
        ax.scatter(xy[:, 0], xy[:, 1], s=18, color=colour, marker=marker, alpha=0.75,
                   label=f"{label} (n={n}, RMS error {rms:.1f} m)")  # fmt: skip
    ax.scatter(
        trace.truth[:, 0], trace.truth[:, 1], s=60, marker="+", color=TRUTH, label="true position"
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east of the true position (m)")
    ax.set_ylabel("north of the true position (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{trace.label}: positions over {len(trace.frames)} frames", fontsize=10)
    for label, xy, colour, marker in series:
        ax_r.plot(
            trace.frames,
            np.hypot(xy[:, 0], xy[:, 1]),
            marker=marker,
            ms=3,
            lw=0.8,
            color=colour,
            label=label,
        )
    ax_r.set_xlabel("frame")
    ax_r.set_ylabel("distance from the true position (m)")
    ax_r.grid(alpha=0.3)
    ax_r.legend(fontsize=8)
    ax_r.set_title("position error per frame", fontsize=10)
    return fig
