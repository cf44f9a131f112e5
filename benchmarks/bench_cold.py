"""What a frame costs fusion after an idle gap, and what a warm-up pass before it gives back.

In one process, nothing else of this project running: fusion's frame path (decode the bundle
with the radar PNG, Stage IV, the objects' payload, the tracker step, the tracks' payload) on
the frames of a recording (``anytimefusion.bench.stages.frame_path_idle``, which
``anytimefusion bench`` runs too, on 20 frames, beside the services),

* ``back to back``: one frame straight after the other (warm caches);
* ``idle``: ``--gap`` seconds asleep before each frame (the services' case: a frame every
  200 ms at ``--speed 10``, every 2 s live);
* ``idle + warm-up``: asleep as ``idle``, then the path once on the previous frame (results
  dropped, as fusion's ``prewarm`` does), then ``--lead`` ms asleep, then the frame.

Prints p50/p90 per part, ms, and the ratios against ``back to back``.

    python benchmarks/bench_cold.py [--frames 60] [--gap 0.2] [--lead 1]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from anytimefusion.bench.stages import FRAME_PATH_PARTS, frame_path_idle

REPO = Path(__file__).resolve().parents[1]
MODES = {"back_to_back": "back to back", "idle": "idle", "warm_up": "idle + warm-up"}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--gap", type=float, default=0.2, help="idle before each frame, s")
    parser.add_argument("--lead", type=float, default=1.0, help="warm-up end -> frame, ms")
    parser.add_argument("--recording", type=Path, help="default: the first frames of set1")
    args = parser.parse_args()
    sys.path.insert(0, str(REPO / "benchmarks"))
    import bench_e2e
    from anytimefusion.io.recording import open_recording

    rec = bench_e2e._recording(args.recording, args.frames, REPO / "data" / "bench")
    r = open_recording(rec)
    frames = [r.frame(i) for i in range(min(args.frames, len(r)))]
    out = frame_path_idle(frames, r.sensors, args.gap, args.lead / 1e3)
    print(
        f"{len(frames)} frames of {rec.name}; idle {args.gap * 1e3:.0f} ms before each frame, "
        f"warm-up ending {args.lead:.1f} ms before it; ms p50 / p90"
    )
    print(f"{'':16s}" + "".join(f"{label:>22s}" for label in MODES.values()))
    base = out["back_to_back"]["p50"]
    for part in FRAME_PATH_PARTS:
        cells = []
        for mode in MODES:
            p50, p90 = out[mode]["p50"][part], out[mode]["p90"][part]
            cells.append(f"{p50:6.3f} / {p90:5.3f} {p50 / base[part]:4.1f}x")
        print(f"{part:16s}" + "".join(f"{c:>22s}" for c in cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
