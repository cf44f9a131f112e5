"""A hostile client of its own: ``python flood.py ENDPOINT KEY RATE SECONDS [SIZE]``.

Without ``SIZE``, puts random bytes (1 to 2048 of them) on ``KEY`` at ``RATE`` messages a
second for ``SECONDS`` s; with ``SIZE``, ``RATE * SECONDS`` messages of ``SIZE`` zero bytes as
fast as they go. Prints ``{"t0": ..., "t1": ..., "sent": n}`` (monotonic seconds, comparable
with the test's clock) when done."""

from __future__ import annotations

import json
import random
import sys
import time

import zenoh
from anytimefusion.runtime.session import zenoh_config


def main(argv: list[str]) -> int:
    endpoint, key, rate, seconds, *size = argv
    session = zenoh.open(zenoh_config(mode="client", connect=endpoint))
    pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    rng = random.Random(20)
    total = int(float(rate) * float(seconds))
    batch = max(1, int(float(rate) / 100))  # a batch every 10 ms
    t0 = time.monotonic()
    sent = 0
    if size:
        big = bytes(int(size[0]))
        for _ in range(total):
            pub.put(big)
            sent += 1
    else:
        while sent < total:
            for _ in range(min(batch, total - sent)):
                pub.put(rng.randbytes(rng.randint(1, 2048)))
                sent += 1
            due = t0 + sent / float(rate)
            time.sleep(max(0.0, due - time.monotonic()))
    t1 = time.monotonic()
    pub.undeclare()
    session.close()
    print(json.dumps({"t0": t0, "t1": t1, "sent": sent}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
