"""What a frame costs fusion after an idle gap, and what a warm-up pass before it gives back.

In one process, nothing else of this project running: fusion's frame path (decode the bundle
with the radar PNG, Stage IV, the objects' payload, the tracker step, the tracks' payload) on
the frames of a recording,

* ``back-to-back``: one frame straight after the other (warm caches);
* ``idle``: ``--gap`` seconds asleep before each frame (the services' case: a frame every
  200 ms at ``--speed 10``, every 2 s live);
* ``idle + warm-up``: asleep as ``idle``, then the path once on the previous frame (results
  dropped, as fusion's ``prewarm`` does), then ``--lead`` ms asleep, then the frame.

Prints p50/p90 per part and the whole, µs, and the ratios against ``back-to-back``.

    python benchmarks/bench_cold.py [--frames 60] [--gap 0.2] [--lead 1] [--rounds 2]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from anytimefusion import bus, calibration, tracking
from anytimefusion.fusion import FusionParams, fuse
from anytimefusion.messages import convert, encode

REPO = Path(__file__).resolve().parents[1]
PARTS = ("decode", "stage4", "objects_payload", "tracker", "tracks_payload", "total")


class _Sample:
    """What ``FrameInput`` reads of a Zenoh sample: ``payload.to_bytes()``."""

    def __init__(self, data: bytes) -> None:
        self.payload = self
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data


class FramePath:
    """Fusion's frame path on one recording (the models as fusion holds them at start)."""

    def __init__(self, rec: Path, frames: int) -> None:
        from anytimefusion.recording import open_recording

        r = open_recording(rec)
        self.sensors = r.sensors
        self.samples = [
            _Sample(encode(convert.frame_to_msg(r.frame(i), source="bench", seq=i)))
            for i in range(min(frames, len(r)))
        ]
        self.inputs = bus.FrameInput(camera_images=False)
        self.inputs.sensors = self.sensors
        self.azimuth = {c.name: calibration.naive_model(c) for c in self.sensors.cameras}
        self.params = FusionParams()
        self.tracker_params = tracking.VESSEL_TRACKER
        self.state = tracking.initial_state(self.tracker_params)
        self.before = self.state  # the state before the last step

    def run(self, sample: _Sample, keep: bool = True) -> list[int]:
        """The path on one frame; ns per part. ``keep=False``: a warm-up pass (no time
        order; the tracker's last step again, from the state before it, and not kept)."""
        s = self.sensors
        t0 = time.perf_counter_ns()
        frame, _ = self.inputs.frame(sample) if keep else self.inputs.decode(sample)
        t1 = time.perf_counter_ns()
        result = fuse(frame, s, self.azimuth, {}, self.params)
        t2 = time.perf_counter_ns()
        common: dict[str, Any] = {
            "ref_lat_deg": s.ref_lat_deg,
            "ref_lon_deg": s.ref_lon_deg,
            "source": "bench",
            "stamp_ns": frame.stamp_ns,
            "seq": frame.index,
        }
        convert.fused_objects_payload(result.objects, frame_index=frame.index, **common)
        t3 = time.perf_counter_ns()
        state, tracks = tracking.step(
            self.state if keep else self.before,
            result.objects,
            frame.nav,
            frame.stamp_ns,
            self.tracker_params,
        )
        t4 = time.perf_counter_ns()
        convert.tracks_payload(tracks, **common)
        t5 = time.perf_counter_ns()
        if keep:
            self.before, self.state = self.state, state
        return [t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t5 - t0]

    def restart(self) -> None:
        self.inputs.last_stamp_ns, self.inputs.last_source = -1, None
        self.state = self.before = tracking.initial_state(self.tracker_params)


def measure(path: FramePath, mode: str, gap_s: float, lead_s: float, rounds: int) -> np.ndarray:
    """``(frames, parts)`` µs of the last of ``rounds`` passes over the recording."""
    rows: list[list[int]] = []
    for _ in range(rounds):
        path.restart()
        rows = []
        previous = None
        for sample in path.samples:
            if mode != "back-to-back":
                time.sleep(gap_s)
                if mode == "warm-up" and previous is not None:
                    path.run(previous, keep=False)
                    time.sleep(lead_s)
            rows.append(path.run(sample))
            previous = sample
    return np.array(rows[1:], dtype=float) / 1e3


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--gap", type=float, default=0.2, help="idle before each frame, s")
    parser.add_argument("--lead", type=float, default=1.0, help="warm-up end -> frame, ms")
    parser.add_argument("--rounds", type=int, default=2, help="passes; the last is reported")
    parser.add_argument("--recording", type=Path, default=REPO / "data/bench/set1-first60")
    args = parser.parse_args()
    if not (args.recording / "manifest.json").is_file():
        sys.path.insert(0, str(REPO / "benchmarks"))
        import bench_e2e

        args.recording = bench_e2e._recording(None, args.frames, REPO / "data" / "bench")
    path = FramePath(args.recording, args.frames)
    print(
        f"{len(path.samples)} frames of {args.recording.name}; idle {args.gap * 1e3:.0f} ms "
        f"before each frame, warm-up ending {args.lead:.1f} ms before it; µs p50 / p90"
    )
    results = {
        mode: measure(path, mode, args.gap, args.lead / 1e3, args.rounds)
        for mode in ("back-to-back", "idle", "warm-up")
    }
    base = np.median(results["back-to-back"], axis=0)
    print(f"{'':16s}" + "".join(f"{m:>22s}" for m in ("back-to-back", "idle", "idle + warm-up")))
    for k, part in enumerate(PARTS):
        cells = []
        for a in results.values():
            p50, p90 = np.percentile(a[:, k], [50, 90])
            cells.append(f"{p50:7.0f} / {p90:5.0f} {p50 / base[k]:4.1f}x")
        print(f"{part:16s}" + "".join(f"{c:>22s}" for c in cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
