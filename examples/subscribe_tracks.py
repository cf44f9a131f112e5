"""Minimal subscriber for another app on the vessel: print the fused tracks as they arrive.

Run the system (``anytimefusion up``), then::

    python examples/subscribe_tracks.py --connect tcp/127.0.0.1:7447
    python examples/subscribe_tracks.py --connect tcp/127.0.0.1:7447 --plain   # no anytimefusion

Default: the project's client library (typed, validated ``TrackMsg`` values, latest picture at
once from the publisher's cache). ``--plain``: only ``eclipse-zenoh`` and ``msgpack``, as an app
that does not install this package would do it; the payload is a MessagePack map laid out as
the JSON Schema ``common/anytimefusion/schemas/TracksMsg.json`` says (see ``docs/tracks.md``).
"""

from __future__ import annotations

import argparse
import json
import signal
import threading
from typing import Any


def with_client(connect: str, root: str, count: int) -> None:
    from anytimefusion.client import TrackSubscriber

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with TrackSubscriber(connect, root=root) as sub:
        n = 0
        while not stop.is_set() and (count == 0 or n < count):
            update = sub.get(timeout=0.5)
            if update is None:
                continue
            n += 1
            confirmed = [t for t in update.tracks if t.status != "tentative"]
            print(f"{update.stamp_ns}: {len(confirmed)} confirmed tracks")
            for t in confirmed:
                print(
                    f"  #{t.track_id} {t.lat_deg:.6f} {t.lon_deg:.6f} {t.speed_mps:.1f} m/s "
                    f"{t.course_deg:.0f} deg, {t.range_m:.0f} m at {t.bearing_deg:.0f} deg "
                    f"[{t.sensors}]"
                )


def plain(connect: str, root: str, count: int) -> None:
    import msgpack
    import zenoh
    from zenoh import ext

    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([connect]))
    config.insert_json5("scouting/multicast/enabled", "false")
    done = threading.Event()
    seen = [0]

    def on_sample(sample: zenoh.Sample) -> None:
        msg: dict[str, Any] = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
        if msg.get("schema") != "tracks/1":
            return
        tracks = [t for t in msg["tracks"] if t["status"] != "tentative"]
        print(f"{msg['stamp_ns']}: {len(tracks)} confirmed tracks")
        for t in tracks:
            print(
                f"  #{t['track_id']} {t['lat_deg']:.6f} {t['lon_deg']:.6f} {t['speed_mps']:.1f} m/s"
            )
        seen[0] += 1
        if count and seen[0] >= count:
            done.set()

    signal.signal(signal.SIGTERM, lambda *_: done.set())
    with zenoh.open(config) as session:
        # history: the latest picture at once from the publisher's cache (a late joiner)
        sub = ext.declare_advanced_subscriber(
            session, f"{root}/tracks", on_sample, history=ext.HistoryConfig(max_samples=1)
        )
        try:
            done.wait()
        except KeyboardInterrupt:
            pass
        sub.undeclare()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--connect", default="tcp/127.0.0.1:7447", help="router endpoint")
    parser.add_argument("--vessel", default="ownship")
    parser.add_argument("--root", help="key root (default anytimefusion/<vessel>)")
    parser.add_argument("--plain", action="store_true", help="plain zenoh + msgpack, no client")
    parser.add_argument("--count", type=int, default=0, help="stop after N updates (0: never)")
    args = parser.parse_args()
    root = args.root or f"anytimefusion/{args.vessel}"
    try:
        (plain if args.plain else with_client)(args.connect, root, args.count)
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
