"""When fusion's next frame is due, for the warm-up pass that runs just before it.

Between two frames fusion sleeps, and on a machine it shares (a virtual machine, other
services on the same cores) what its frame path uses is pushed out of the CPU caches while it
sleeps: the same frame costs about twice as much after 200 ms asleep as straight after another
(decode 0.34 -> 1.1 ms, Stage IV 0.40 -> 0.93, tracker 0.53 -> 0.80 on set1 frames, in one
process, nothing else running; ``benchmarks/bench_cold.py``). Radar scans come at the rotation
period, so the next frame's arrival can be foreseen from the last ones: a few milliseconds
before it, fusion runs its frame path on the last frame again, publishing nothing and keeping
no result (``FusionService._prewarm``), and the frame that follows finds the caches warm.

:class:`FramePace` is the foreseeing part: pure, fed with arrival times.
"""

from __future__ import annotations

import itertools
from collections import deque

__all__ = ["FramePace"]


class FramePace:
    """The arrival time of the next frame, foreseen from the gaps between the last ones.

    A frame is foreseen only when the last ``window`` gaps all lie within ``tolerance`` (a
    fraction) of their median and that median lies in ``[min_gap_s, max_gap_s]``: a paced
    stream. Frames that come faster than ``min_gap_s`` (a replay at full speed) leave the
    caches warm anyway and the CPU busy, and an irregular stream cannot be foreseen; a dropped
    or late frame makes the stream irregular until ``window`` regular gaps have followed it.
    """

    def __init__(
        self,
        window: int = 8,
        tolerance: float = 0.1,
        min_gap_s: float = 0.05,
        max_gap_s: float = 60.0,
    ) -> None:
        if window < 1 or not 0.0 <= tolerance < 1.0 or not 0.0 < min_gap_s <= max_gap_s:
            raise ValueError("FramePace: window >= 1, 0 <= tolerance < 1, 0 < min <= max gap")
        self.tolerance = tolerance
        self.min_gap_s = min_gap_s
        self.max_gap_s = max_gap_s
        self._times: deque[float] = deque(maxlen=window + 1)

    def arrived(self, t_s: float) -> None:
        """A frame arrived at ``t_s`` (a monotonic clock, seconds). A time not after the
        last one starts the history again."""
        if self._times and not t_s > self._times[-1]:
            self._times.clear()
        self._times.append(t_s)

    def next_due(self) -> float | None:
        """When the next frame should arrive (same clock), or ``None`` when the stream is not
        paced (too few frames yet, irregular, too fast or too slow)."""
        times = self._times
        if len(times) < (times.maxlen or 0):
            return None
        gaps = sorted(b - a for a, b in itertools.pairwise(times))
        median = gaps[len(gaps) // 2]
        if not self.min_gap_s <= median <= self.max_gap_s:
            return None
        spread = self.tolerance * median
        if gaps[0] < median - spread or gaps[-1] > median + spread:
            return None
        return times[-1] + median
