"""Fusion's progress as other services see it: the newest frame it is done with.

The optimisers (ipm, calibration) use it to yield the CPU to fusion: on a machine of few
cores, a PSO or a calibration update started when a frame arrives runs beside that frame's
Stage IV and tracker and lengthens them (frame -> fused objects -> tracks is the latency the
system is judged on), while fusion itself never waits for them (it uses the models already
published). So before a frame's work they wait, at most a few milliseconds, until fusion is
done with that frame: its status (``<root>/status/fusion``, put right after each frame's
objects and tracks) reports it as ``last_seq``. The status, not the objects and tracks
themselves: a subscriber of those would wake at every put, in the middle of fusion's frame.
Only ``state`` and ``counters`` of the status are read (``held`` there: fusion runs in
lockstep, waits for the others itself, and is not waited for).
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import msgpack
import zenoh
from anytimefusion.io.messages import keys
from anytimefusion.runtime.bus import frame_index

__all__ = ["QUIET_S", "FusedProgress", "frame_index"]

#: fusion counts as running while it reported a new frame within this many seconds
QUIET_S = 5.0
#: a wait looks at the service's stop event at least this often, s
STOP_POLL_S = 0.05


class FusedProgress:
    """Follows fusion's status; :meth:`wait` blocks until fusion is done with a frame.

    ``subscribers`` are the declared Zenoh subscribers (the service undeclares them on stop).
    """

    def __init__(self, session: zenoh.Session, root: str, stop: threading.Event) -> None:
        self._cond = threading.Condition()
        self._stop = stop
        #: the newest frame fusion is done with (objects and tracks out)
        self.index = -1
        #: when ``index`` last advanced (monotonic s)
        self.heard_at = -math.inf
        self.timeouts = 0
        self.last_wait_s = 0.0
        #: fusion runs in lockstep (its status counts ``held`` frames): it waits for the
        #: others' progress, so waiting for its own would stall both until the timeout
        self.lockstep = False
        self.subscribers: list[Any] = [
            session.declare_subscriber(keys.status(root, "fusion"), self._on_status),
        ]

    def _on_status(self, sample: zenoh.Sample) -> None:
        try:
            head = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
            counters = head["counters"]
            standby = head.get("state") == "standby"
            last = int(counters.get("last_seq", -1))
            lockstep = "held" in counters
        except Exception:  # not ours to validate: fusion's status readers do
            return
        if standby:
            return
        with self._cond:
            self.lockstep = lockstep
            if last > self.index:
                self.index = last
                self.heard_at = time.monotonic()
            self._cond.notify_all()

    def wait(self, index: int, timeout_s: float, grace_s: float = 0.0) -> bool:
        """Wait until fusion is done with frame ``index`` (or a later one), at most
        ``timeout_s``, then ``grace_s`` more; at once when ``index`` is unknown (-1), fusion
        has reported no new frame for :data:`QUIET_S` or runs in lockstep. Returns whether it
        did not time out.

        The grace is for fusion's outputs: its status goes out right after the tracks and the
        objects, which are then still on their way through the router to the apps. Starting
        a PSO or a calibration update the moment the status arrives takes both cores of a
        small machine while the router and the apps' Zenoh threads deliver them."""
        t0 = time.monotonic()
        deadline = t0 + timeout_s
        with self._cond:
            if index < 0 or t0 - self.heard_at > QUIET_S or self.lockstep:
                self.last_wait_s = 0.0
                return True
            while True:  # in slices: nothing notifies the stop event
                done = self.index >= index or self.lockstep or self._stop.is_set()
                left = deadline - time.monotonic()
                if done or left <= 0:
                    break
                self._cond.wait(min(left, STOP_POLL_S))
        if done and grace_s > 0:
            self._stop.wait(grace_s)
        self.last_wait_s = time.monotonic() - t0
        self.timeouts += int(not done)
        return done

    def yield_to(
        self, sample: zenoh.Sample, yield_ms: float, grace_ms: float, counters: dict[str, Any]
    ) -> None:
        """Before the work on a frame ``sample``: :meth:`wait` for fusion to be done with it
        (the service's ``yield_ms`` and ``yield_grace_ms``), then the wait into the service's
        status ``counters`` as ``hop_yield_us`` (this one) and ``yield_timeouts`` (all)."""
        self.wait(frame_index(sample), yield_ms / 1e3, grace_ms / 1e3)
        counters["hop_yield_us"] = int(self.last_wait_s * 1e6)
        counters["yield_timeouts"] = self.timeouts
