"""``anytimefusion tracks``: print the fused tracks live."""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
from collections import Counter
from typing import Any

from anytimefusion.client import ObjectsSubscriber, TrackSubscriber
from anytimefusion.io.messages import TrackMsg, keys
from anytimefusion.runtime.settings import DEFAULT_CONNECT

NAME = "tracks"
HELP = "print the fused tracks (or --objects: Stage IV objects) live"

_CLASS = {3: "ship", 4: "buoy", -1: "?", 2: "object"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--connect",
        default=os.environ.get("AF_CONNECT", DEFAULT_CONNECT),
        help="router endpoint (default AF_CONNECT or %(default)s)",
    )
    parser.add_argument("--vessel", default=os.environ.get("AF_VESSEL", keys.DEFAULT_VESSEL))
    parser.add_argument("--root", default=os.environ.get("AF_ROOT"), help="key root")
    parser.add_argument("--json", action="store_true", help="one JSON message per line")
    parser.add_argument("--objects", action="store_true", help="Stage IV objects, not tracks")
    parser.add_argument("--count", type=int, default=0, help="stop after N updates (0: never)")
    parser.add_argument("--timeout", type=float, default=0.0, help="stop after S s without data")
    parser.add_argument("--all", action="store_true", help="tentative tracks too")


def format_track(t: TrackMsg) -> str:
    cpa = "" if t.cpa_m is None else f" cpa {t.cpa_m:6.0f} m"
    tcpa = "" if t.tcpa_s is None else f" in {t.tcpa_s:5.0f} s"
    return (
        f"  #{t.track_id:<4d} {_CLASS.get(t.class_id, str(t.class_id)):6s} {t.status:9s} "
        f"{t.range_m:6.0f} m {t.bearing_deg:5.1f}° {t.speed_mps:4.1f} m/s "
        f"{t.course_deg:5.1f}° ({t.lat_deg:.5f}, {t.lon_deg:.5f}){cpa}{tcpa} [{t.sensors}]"
    )


def run(args: argparse.Namespace) -> int:
    root = args.root or keys.root(args.vessel)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    sub: Any = (
        ObjectsSubscriber(args.connect, root=root, depth=64)
        if args.objects
        else TrackSubscriber(args.connect, root=root)
    )
    n = 0
    try:
        while not stop.is_set():
            update = sub.get(timeout=args.timeout or 0.5)
            if update is None:
                if args.timeout:
                    print(f"no data on {sub.key} for {args.timeout} s", file=sys.stderr)
                    return 1
                continue
            n += 1
            msg = update.message
            if args.json:
                print(json.dumps(msg.model_dump(mode="json", by_alias=True)), flush=True)
            elif args.objects:
                kinds = dict(Counter(o.kind for o in msg.objects))
                print(f"frame {msg.frame_index}: {kinds}", flush=True)
            else:
                shown = [t for t in msg.tracks if args.all or t.status != "tentative"]
                print(f"{msg.stamp_ns / 1e9:.1f} s: {len(shown)} tracks", flush=True)
                for t in sorted(shown, key=lambda t: t.range_m):
                    print(format_track(t), flush=True)
            if args.count and n >= args.count:
                break
    except KeyboardInterrupt:
        pass
    finally:
        sub.close()
    return 0
