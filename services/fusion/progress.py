"""Fusion's progress as other services see it: the newest frame it is done with.

The optimisers (ipm, calibration) use it to yield the CPU to fusion: on a machine of few
cores, a PSO or a calibration update started when a frame arrives runs beside that frame's
Stage IV and tracker and lengthens them (frame -> fused objects -> tracks is the latency the
system is judged on), while fusion itself never waits for them (it uses the models already
published). So before a frame's work they wait, at most a few milliseconds, until fusion's
objects of that frame are out and, while fusion publishes tracks, its tracks too (they
follow the objects by the tracker's step). Only the ``frame_index`` and ``stamp_ns`` of
``<root>/fusion/objects`` and the ``stamp_ns`` of ``<root>/tracks`` are read.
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


def _head(sample: zenoh.Sample) -> dict[str, Any]:
    head = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
    if not isinstance(head, dict):
        raise TypeError("not a map")
    return head


class FusedProgress:
    """Follows ``<root>/fusion/objects`` and ``<root>/tracks``; :meth:`wait` blocks until a
    frame's objects are out, and its tracks while fusion publishes tracks.

    ``subscribers`` are the declared Zenoh subscribers (the service undeclares them on stop).
    """

    def __init__(self, session: zenoh.Session, root: str, stop: threading.Event) -> None:
        self._cond = threading.Condition()
        self._stop = stop
        #: the newest frame whose objects are out, and whose tracks are out
        self.index = -1
        self.tracks_index = -1
        self.heard_at = -math.inf
        self.tracks_heard_at = -math.inf
        self.timeouts = 0
        self.last_wait_s = 0.0
        #: stamp_ns -> frame index of the recent fused objects (tracks carry only the stamp)
        self._index_of: dict[int, int] = {}
        #: fusion runs in lockstep (its status counts ``held`` frames): it waits for the
        #: others' progress, so waiting for its own would stall both until the timeout
        self.lockstep = False
        self.subscribers: list[Any] = [
            session.declare_subscriber(keys.fusion_objects(root), self._on_objects),
            session.declare_subscriber(keys.tracks(root), self._on_tracks),
            session.declare_subscriber(keys.status(root, "fusion"), self._on_status),
        ]

    def _on_objects(self, sample: zenoh.Sample) -> None:
        try:
            head = _head(sample)
            index, stamp = int(head["frame_index"]), int(head["stamp_ns"])
        except Exception:  # not ours to validate: fusion's subscribers do
            return
        with self._cond:
            self.index = max(self.index, index)
            self.heard_at = time.monotonic()
            self._index_of[stamp] = index
            if len(self._index_of) > 64:
                del self._index_of[next(iter(self._index_of))]
            self._cond.notify_all()

    def _on_tracks(self, sample: zenoh.Sample) -> None:
        try:
            stamp = int(_head(sample)["stamp_ns"])
        except Exception:
            return
        with self._cond:
            index = self._index_of.get(stamp)
            if index is None:  # tracks of objects not heard: no frame to count them for
                return
            self.tracks_index = max(self.tracks_index, index)
            self.tracks_heard_at = time.monotonic()
            self._cond.notify_all()

    def _on_status(self, sample: zenoh.Sample) -> None:
        try:
            counters = _head(sample)["counters"]
            lockstep = isinstance(counters, dict) and "held" in counters
        except Exception:
            return
        with self._cond:
            self.lockstep = lockstep
            self._cond.notify_all()

    def _done(self, index: int) -> bool:
        if self._stop.is_set() or self.lockstep:
            return True
        if self.index < index:
            return False
        # tracks are waited for while they come (fusion may run without its tracker)
        tracking = time.monotonic() - self.tracks_heard_at <= QUIET_S
        return not tracking or self.tracks_index >= index

    def wait(self, index: int, timeout_s: float) -> bool:
        """Wait until fusion published the objects of frame ``index`` (or a later one), and
        its tracks if tracks came within :data:`QUIET_S`, at most ``timeout_s``; at once when
        ``index`` is unknown (-1), fusion has not been heard from for :data:`QUIET_S` or runs
        in lockstep.
        Returns whether it did not time out."""
        t0 = time.monotonic()
        with self._cond:
            if index < 0 or t0 - self.heard_at > QUIET_S or self.lockstep:
                self.last_wait_s = 0.0
                return True
            done = self._cond.wait_for(lambda: self._done(index), timeout_s)
        self.last_wait_s = time.monotonic() - t0
        self.timeouts += int(not done)
        return done
