"""The embedded router of ``anytimefusion up`` and what ``up`` hears on it."""

from __future__ import annotations

import threading

import zenoh

from anytimefusion.errors import AnytimeFusionError
from anytimefusion.io.messages import FusedObjectsMsg, StatusMsg, TracksMsg, keys
from anytimefusion.runtime.health import decode_status
from anytimefusion.runtime.pubsub import decode_sample
from anytimefusion.runtime.session import open_router

__all__ = ["Monitor", "connect_of", "open_router"]


def connect_of(listen: str) -> str:
    """The endpoint a client on this host connects to for a router listening on ``listen``."""
    proto, _, rest = listen.partition("/")
    host, _, port = rest.rpartition(":")
    if host in ("0.0.0.0", "[::]", ""):
        host = "127.0.0.1"
    return f"{proto}/{host}:{port}"


class Monitor:
    """Collects what the display and the final evaluation need from the bus: the fused
    objects of every frame, the latest tracks, each service's latest status, an error count."""

    def __init__(self, session: zenoh.Session, root: str) -> None:
        self.lock = threading.Lock()
        self.objects: dict[int, FusedObjectsMsg] = {}
        self.tracks: TracksMsg | None = None
        self.status: dict[str, StatusMsg] = {}
        self.errors = 0
        self.subs = [
            session.declare_subscriber(keys.fusion_objects(root), self._on_objects),
            session.declare_subscriber(keys.tracks(root), self._on_tracks),
            session.declare_subscriber(keys.status_all(root), self._on_status),
            session.declare_subscriber(keys.errors_all(root), self._on_error),
        ]

    def _on_objects(self, sample: zenoh.Sample) -> None:
        try:
            msg = decode_sample(sample, FusedObjectsMsg)
        except AnytimeFusionError:  # a monitor skips what does not decode
            return
        with self.lock:
            self.objects[msg.frame_index] = msg

    def _on_tracks(self, sample: zenoh.Sample) -> None:
        try:
            msg = decode_sample(sample, TracksMsg)
        except AnytimeFusionError:
            return
        with self.lock:
            self.tracks = msg

    def _on_status(self, sample: zenoh.Sample) -> None:
        try:
            msg = decode_status(sample.payload.to_bytes())
        except AnytimeFusionError:
            return
        with self.lock:
            if msg.state != "standby" or msg.service not in self.status:
                self.status[msg.service] = msg

    def _on_error(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.errors += 1

    def counter(self, service: str, name: str, default: int = -1) -> int:
        with self.lock:
            st = self.status.get(service)
            return default if st is None else int(st.counters.get(name, default))

    def frames(self) -> int:
        """How many frames' fused objects have arrived."""
        with self.lock:
            return len(self.objects)

    def reset(self) -> None:
        """Forget what was seen (between the commissioning run and the main one)."""
        with self.lock:
            self.objects.clear()
            self.tracks = None
            self.status.clear()
            self.errors = 0

    def close(self) -> None:
        for sub in self.subs:
            sub.undeclare()
