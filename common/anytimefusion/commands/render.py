"""``anytimefusion render``: one frame of a recording as a PNG (camera label images side by
side, the radar image as a head-up PPI, and the ground-truth objects when there are any)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from anytimefusion.errors import InvalidInput
from anytimefusion.io.recording import open_recording, read_truth
from anytimefusion.method import geometry

NAME = "render"
HELP = "render one frame of a recording (cameras, radar, ground truth) to a PNG"

CAMERA_COLOURS = np.array(
    [
        [0.65, 0.82, 0.95],
        [0.10, 0.22, 0.45],
        [0.55, 0.42, 0.25],
        [0.95, 0.55, 0.10],
        [1.0, 0.9, 0.1],
    ]
)
RADAR_COLOURS = np.array([[0.0, 0.0, 0.0], [0.55, 0.42, 0.25], [0.2, 0.95, 0.3], [0.45, 0.45, 0.5]])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", help="recording directory")
    parser.add_argument("--frame", type=int, default=0, help="frame index")
    parser.add_argument("--out", required=True, help="PNG file to write")


def _radar_ppi(image: np.ndarray, range_m: float, size: int = 800) -> np.ndarray:
    """Polar label image -> head-up Cartesian picture (bow up), nearest-neighbour."""
    import cv2

    n_az, n_r = image.shape
    half = size / 2
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    stbd = (xx - half) / half * range_m
    fwd = (half - yy) / half * range_m
    r = np.hypot(fwd, stbd)
    az = np.mod(np.degrees(np.arctan2(stbd, fwd)), 360.0)
    map_x = (r / range_m * n_r).astype(np.float32)
    map_y = (az / 360.0 * n_az).astype(np.float32)
    out = cv2.remap(image, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)
    out[r >= range_m] = 0
    return np.asarray(out)


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    rec = open_recording(args.recording)
    if not 0 <= args.frame < len(rec):
        raise InvalidInput(f"frame {args.frame} not in [0, {len(rec)})")
    frame = rec.frame(args.frame)
    truth = read_truth(args.recording)
    ft = truth.frames[args.frame] if truth is not None else None
    names = list(rec.camera_names)
    fig = plt.figure(figsize=(6.0 * len(names), 11.0))
    grid = fig.add_gridspec(2, len(names), height_ratios=[1.0, 1.9])
    for k, name in enumerate(names):
        ax = fig.add_subplot(grid[0, k])
        cf = frame.cameras[name]
        ax.imshow(CAMERA_COLOURS[cf.image], interpolation="nearest")
        for o in cf.objects:
            t = ft.camera_objects.get(name, {}).get(o.object_id) if ft else None
            colour = "lime" if t is not None and t.physical_id is not None else "red"
            u0, v0, u1, v1 = o.box_uv
            ax.add_patch(Rectangle((u0, v0), u1 - u0, v1 - v0, fill=False, ec=colour, lw=1.2))
            tag = "ship" if o.class_id == 3 else "buoy"
            if t is not None:
                tag += f" #{t.physical_id}" if t.physical_id is not None else " FALSE"
            ax.text(u0, v0 - 3, tag, color=colour, fontsize=7)
        ax.set_title(f"camera {name}: {len(cf.objects)} objects")
        ax.set_xticks([])
        ax.set_yticks([])
    ax = fig.add_subplot(grid[1, :])
    rng_m = rec.sensors.radar.range_m
    ppi = _radar_ppi(frame.radar.image, rng_m)
    ax.imshow(RADAR_COLOURS[ppi], extent=(-rng_m, rng_m, -rng_m, rng_m), interpolation="nearest")
    for ro in frame.radar.objects:
        c = ro.contour_vessel
        pid = ft.radar_objects.get(ro.object_id) if ft else None
        colour = "cyan" if pid is not None else "magenta"
        ax.plot(np.append(c[:, 1], c[0, 1]), np.append(c[:, 0], c[0, 0]), color=colour, lw=0.8)
        if pid is not None:
            ax.text(
                c[:, 1].max() + 4,
                c[:, 0].mean(),
                f"r{ro.object_id}:#{pid}",
                color=colour,
                fontsize=6,
            )
    if ft is not None:
        own = ft.ownship
        for st in ft.objects:
            f, s = geometry.map_to_vessel(st.x_m, st.y_m, own.x_m, own.y_m, own.heading_deg)
            if np.hypot(f, s) < rng_m:
                ax.plot(s, f, "x", color="white", ms=6)
                ax.text(float(s) + 5, float(f) + 5, f"#{st.object_id}", color="white", fontsize=7)
        for cam in truth.cameras if truth is not None else ():
            for side in (-1, 1):
                hf = np.degrees(np.arctan2(cam.intrinsics.width / 2, cam.intrinsics.fx))
                a = np.radians(cam.yaw_deg + side * 66.0 if hf else cam.yaw_deg)
                ax.plot([0, rng_m * np.sin(a)], [0, rng_m * np.cos(a)], ":", color="w", lw=0.6)
    ax.set_xlim(-rng_m, rng_m)
    ax.set_ylim(-rng_m, rng_m)
    ax.set_xlabel("starboard (m)")
    ax.set_ylabel("forward (m)")
    n_true = sum(1 for v in (ft.radar_objects.values() if ft else ()) if v is not None)
    ax.set_title(
        f"radar (head-up): {len(frame.radar.objects)} objects"
        + (f", {n_true} real; white x = true object positions" if ft else "")
        + "   [green object, brown land, grey noise]"
    )
    ax.set_aspect("equal")
    fig.suptitle(f"{Path(args.recording).name} frame {args.frame}  ({rec.source})")
    fig.tight_layout()
    fig.savefig(args.out, dpi=90)
    plt.close(fig)
    print(f"wrote {args.out}")
    return 0
