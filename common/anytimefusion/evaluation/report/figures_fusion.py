"""The fusion figures: Stage IV on one frame (paper Fig. 10) and the tracks over a run.

Pure: a frame and its :class:`~anytimefusion.method.fusion.FusionResult` (or tracks and truth
positions) in, a :class:`~matplotlib.figure.Figure` out.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib
import numpy as np
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from anytimefusion.evaluation.report.style import (
    AFTER,
    BEFORE,
    RADAR,
    label_rgb,
    new_figure,
    show_radar,
    square_view,
)
from anytimefusion.method.frames import Frame, SensorConfig, Track
from anytimefusion.method.fusion import FusionResult
from anytimefusion.method.geometry import polar_to_vessel

_TAB10 = [to_hex(c) for c in matplotlib.color_sequences["tab10"]]


def fusion_extent(
    frame: Frame, result: FusionResult, pad_m: float = 40.0, min_m: float = 250.0
) -> tuple[float, float, float, float]:
    """A square view ``(stbd_min, stbd_max, fwd_min, fwd_max)`` around the error polygons and
    the radar objects they were matched with (whole radar range when there is nothing)."""
    pts = [p.vertices_vessel() for p in result.polygons]
    by_id = {o.object_id: o for o in frame.radar.objects}
    for _, _, rid, _ in result.pairs:
        if rid in by_id and len(by_id[rid].contour_vessel):
            pts.append(by_id[rid].contour_vessel)
    if not pts:
        return (-min_m, min_m, -min_m, min_m)
    return square_view(np.vstack(pts), pad_m, min_m)


def fusion_figure(
    frame: Frame,
    sensors: SensorConfig,
    result: FusionResult,
    title: str = "",
    extent_m: tuple[float, float, float, float] | None = None,
) -> Figure:
    """Paper Fig. 10: Stage IV on one frame. Left: the radar image (top view), radar object
    contours, each camera object's error polygon, and a line for every matched pair from the
    polygon to the radar object, labelled ``<camera initial><id>→#<radar id> (score)``.
    Right: the camera label images with their boxes, green where the box was fused with a radar
    object."""
    cams = [c for c in sensors.cameras if c.name in frame.cameras]
    fig = new_figure(15.0, 7.2)
    grid = fig.add_gridspec(max(1, len(cams)), 2, width_ratios=(1.15, 1.0))
    ax = fig.add_subplot(grid[:, 0])
    ext = extent_m or fusion_extent(frame, result)
    show_radar(ax, frame.radar.image, sensors.radar, ext)
    radar_by_id = {o.object_id: o for o in frame.radar.objects}
    paired_radar = {rid for _, _, rid, _ in result.pairs}
    for ro_ in frame.radar.objects:
        c = ro_.contour_vessel
        if len(c) >= 2:
            closed = np.vstack([c, c[:1]])
            colour = RADAR if ro_.object_id in paired_radar else "#888888"
            ax.plot(closed[:, 1], closed[:, 0], color=colour, lw=1.2)
    fused_refs = {(c_name, cid) for c_name, cid, _, _ in result.pairs}
    for k, poly in enumerate(result.polygons):
        v = poly.vertices_vessel()
        if len(v) < 3 or not np.all(np.isfinite(v)):
            continue
        fused = any(ref in fused_refs for ref in poly.camera_refs)
        colour = _TAB10[k % len(_TAB10)] if fused else BEFORE
        ax.add_patch(
            Polygon(v[:, ::-1], closed=True, facecolor=colour, alpha=0.3, edgecolor=colour, lw=1.2)
        )
    centroid = {}
    for poly in result.polygons:
        v = poly.vertices_vessel()
        if len(v) and np.all(np.isfinite(v)):
            for ref in poly.camera_refs:
                centroid[ref] = v.mean(axis=0)
    by_radar: dict[int, list[tuple[str, int, float]]] = {}
    for cam_name, cid, rid, score in result.pairs:
        by_radar.setdefault(rid, []).append((cam_name, cid, score))
    for rid, refs in by_radar.items():
        ro = radar_by_id.get(rid)
        if ro is None:
            continue
        f, s = polar_to_vessel(ro.range_m, ro.azimuth_deg)
        for cam_name, cid, _ in refs:
            start = centroid.get((cam_name, cid))
            if start is not None:
                ax.plot([start[1], s], [start[0], f], color=AFTER, lw=1.5)
        ax.plot(s, f, "o", color=AFTER, ms=4)
        names = "+".join(f"{c[:1].upper()}{i}" for c, i, _ in refs)
        ax.annotate(
            f"{names}→#{rid} ({max(sc for *_, sc in refs):.2f})",
            (s, f),
            fontsize=7,
            xytext=(4, 4),
            textcoords="offset points",
        )
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    ax.set_xlabel("starboard (m)")
    ax.set_ylabel("ahead (m)")
    n_poly = len(result.polygons)
    ax.set_title(
        f"{title or 'Stage IV'} — frame {frame.index}: {n_poly} error polygons, "
        f"{len(result.pairs)} matched pairs, {len(frame.radar.objects)} radar objects",
        fontsize=10,
    )
    ax.plot([], [], color=RADAR, label="radar contour (matched)")
    ax.plot([], [], color="#888888", label="radar contour (unmatched)")
    ax.plot([], [], color=AFTER, label="matched pair")
    ax.add_patch(Polygon([[0, 0]], facecolor=BEFORE, alpha=0.3, label="error polygon, not fused"))
    ax.legend(fontsize=8, loc="lower left")
    for k, cam in enumerate(cams):
        cax = fig.add_subplot(grid[k, 1])
        cf = frame.cameras[cam.name]
        cax.imshow(label_rgb(cf.image), interpolation="nearest")
        for o in cf.objects:
            u0, v0, u1, v1 = o.box_uv
            fused = (cam.name, o.object_id) in fused_refs
            colour = AFTER if fused else BEFORE
            cax.add_patch(
                Polygon(
                    [[u0, v0], [u1, v0], [u1, v1], [u0, v1]],
                    closed=True,
                    fill=False,
                    edgecolor=colour,
                    lw=1.5,
                )
            )
            cax.text(u0, v0 - 3, f"{cam.name[:1].upper()}{o.object_id}", color=colour, fontsize=7)
        cax.set_title(f"{cam.name} camera (green: fused, red: not fused)", fontsize=9)
        cax.set_xticks([])
        cax.set_yticks([])
    return fig


def tracks_figure(
    ownship_xy: np.ndarray,
    tracks_per_frame: Sequence[Sequence[Track]],
    truth_xy: Mapping[int, np.ndarray] | None = None,
    gospa_per_frame: np.ndarray | None = None,
    title: str = "",
) -> Figure:
    """Track histories in the map frame (confirmed track positions, coloured by ID, labelled
    at their last position) over the ownship path, with the true object paths where ground
    truth exists; right, GOSPA per frame when given.

    Parameters
    ----------
    ownship_xy : (F, 2)
        Ownship east/north per frame, m.
    tracks_per_frame : sequence (F) of sequences of Track
    truth_xy : object id -> (F, 2), optional
        True positions (NaN where absent).
    gospa_per_frame : (F,), optional
    """
    fig = new_figure(13.0, 6.4)
    if gospa_per_frame is not None:
        ax, ax_g = fig.subplots(1, 2, width_ratios=(1.5, 1.0))
    else:
        ax, ax_g = fig.subplots(1, 1), None
    if truth_xy:
        for k, xy in enumerate(truth_xy.values()):
            ok = np.all(np.isfinite(xy), axis=1)
            ax.plot(xy[:, 0], xy[:, 1], color="black", lw=0.9, alpha=0.7, zorder=3)
            last = xy[ok][-1]
            ax.plot(last[0], last[1], "x", color="black", ms=6, mew=1.5, zorder=4,
                    label="truth (× = last position)" if k == 0 else None)  # fmt: skip
    ax.plot(ownship_xy[:, 0], ownship_xy[:, 1], color="#555555", lw=3.0, alpha=0.5, label="ownship")
    hist: dict[int, list[tuple[float, float, str]]] = {}
    for tracks in tracks_per_frame:
        for t in tracks:
            if t.status != "tentative":
                hist.setdefault(t.track_id, []).append((t.x_m, t.y_m, t.sensors))
    for tid, pts in sorted(hist.items()):
        xy = np.array([(x, y) for x, y, _ in pts])
        colour = _TAB10[tid % len(_TAB10)]
        ax.plot(xy[:, 0], xy[:, 1], ".-", color=colour, ms=3, lw=0.8)
        ax.annotate(
            str(tid), xy[-1], fontsize=7, color=colour, xytext=(3, 3), textcoords="offset points"
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(
        f"{title} {len(hist)} confirmed tracks (dots per scan, label = track ID)".strip(),
        fontsize=10,
    )
    if ax_g is not None and gospa_per_frame is not None:
        ax_g.plot(np.arange(len(gospa_per_frame)), gospa_per_frame, color=RADAR)
        ax_g.set_xlabel("frame")
        ax_g.set_ylabel("GOSPA (m, c = 20 m)")
        ax_g.grid(alpha=0.3)
        ax_g.set_title(f"GOSPA per frame (mean {np.nanmean(gospa_per_frame):.1f} m)", fontsize=10)
    return fig
