"""Fusion's progress as other services see it: the newest frame it published objects for.

The optimisers (ipm, calibration) use it to yield the CPU to Stage IV: on a machine of few
cores, a PSO or a calibration update started when a frame arrives runs beside that frame's
fusion and lengthens it (frame -> fused objects is the latency the system is judged on),
while fusion itself never waits for them (it uses the models already published). So before
a frame's work they wait, at most a few milliseconds, until fusion's objects of that frame
are out. Only the ``frame_index`` of ``<root>/fusion/objects`` is read.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import msgpack
import zenoh
from anytimefusion.messages import keys

#: fusion counts as running while its objects came within this many seconds
QUIET_S = 5.0


def frame_index(sample: zenoh.Sample) -> int:
    """The ``index`` of a frame bundle without validating it (-1: unreadable)."""
    try:
        head = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
        return int(head["index"]) if isinstance(head, dict) else -1
    except Exception:
        return -1


class FusedProgress:
    """Follows ``<root>/fusion/objects``; :meth:`wait` blocks until a frame's objects are out.

    ``subscriber`` is the declared Zenoh subscriber (the service undeclares it on stop).
    """

    def __init__(self, session: zenoh.Session, root: str, stop: threading.Event) -> None:
        self._cond = threading.Condition()
        self._stop = stop
        self.index = -1
        self.heard_at = -math.inf
        self.timeouts = 0
        self.last_wait_s = 0.0
        self.subscriber: Any = session.declare_subscriber(
            keys.fusion_objects(root), self._on_sample
        )

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            index = int(msgpack.unpackb(sample.payload.to_bytes(), raw=False)["frame_index"])
        except Exception:  # not ours to validate: fusion's subscribers do
            return
        with self._cond:
            self.index = max(self.index, index)
            self.heard_at = time.monotonic()
            self._cond.notify_all()

    def wait(self, index: int, timeout_s: float) -> bool:
        """Wait until fusion published the objects of frame ``index`` (or a later one), at most
        ``timeout_s``; at once when ``index`` is unknown (-1) or fusion has not been heard from
        for :data:`QUIET_S`. Returns whether it did not time out."""
        t0 = time.monotonic()
        with self._cond:
            if index < 0 or t0 - self.heard_at > QUIET_S:
                self.last_wait_s = 0.0
                return True
            done = self._cond.wait_for(
                lambda: self.index >= index or self._stop.is_set(), timeout_s
            )
        self.last_wait_s = time.monotonic() - t0
        self.timeouts += int(not done)
        return done
