"""A Zenoh router in its own process, from a router json5 (the compose router's stand-in when
zenohd is not installed): `python router_proc.py CONFIG LISTEN [CONNECT...]`. Prints "ready"
once listening; stops on SIGTERM/SIGINT."""

from __future__ import annotations

import json
import signal
import sys
import threading

import zenoh


def main(argv: list[str]) -> int:
    config_path, listen, *connect = argv
    config = zenoh.Config.from_file(config_path)
    config.insert_json5("listen/endpoints", json.dumps([listen]))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(connect))
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    session = zenoh.open(config)
    print("ready", flush=True)
    stop.wait()
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
