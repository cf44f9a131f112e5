"""Fuzz campaign on every decoder: ``anytimefusion.io.messages.codec.decode`` for each message type.

Malformed messages are made by mutating valid ones (seeds drawn from the message strategies of
``tests/unit/messages/msg_strategies.py``): random bytes, truncations, byte flips, a field
replaced by a hostile value (wrong type, NaN, inf, huge integer, long string or list, deep
nesting, random bytes in a PNG), a field removed or added, another kind's schema tag. A
decoder may return a message or raise ``SchemaError`` with a reason; anything else is a crash.

Run alone: ``python tests/faults/fuzz_codec.py --per-kind 10000``.
"""

from __future__ import annotations

import math
import random
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack

_HERE = Path(__file__).resolve().parent
_STRATEGIES = _HERE.parents[0] / "unit" / "messages"
for _p in (_STRATEGIES,):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))


def valid_seeds(cls: type, n: int = 12) -> list[bytes]:
    """``n`` valid encodings of ``cls`` drawn (deterministically) from MSG's strategies."""
    from anytimefusion.io.messages import encode
    from hypothesis import HealthCheck, given, settings
    from msg_strategies import MESSAGE_STRATEGIES

    out: list[bytes] = []

    @settings(
        max_examples=n,
        derandomize=True,
        database=None,
        suppress_health_check=list(HealthCheck),
        deadline=None,
    )
    @given(MESSAGE_STRATEGIES[cls])
    def collect(msg: Any) -> None:
        if len(out) < n:
            out.append(encode(msg))

    collect()
    return out


HOSTILE: list[Any] = [
    None,
    True,
    -1,
    0,
    2**63,
    -(2**63),
    2**64 - 1,
    float("nan"),
    float("inf"),
    -float("inf"),
    1e308,
    "",
    "x" * 5000,
    "ü\x00",
    b"",
    b"\x89PNG\r\n\x1a\n" + b"\x00" * 40,
    [],
    [0] * 5000,
    {},
    {"schema": 1},
    [[[[[[[[[[[[[]]]]]]]]]]]]],
]


def _paths(obj: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:8]):
            yield from _paths(v, (*prefix, i))


def _set(obj: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    parent = obj
    for p in path[:-1]:
        parent = parent[p]
    parent[path[-1]] = value
    return obj


def _delete(obj: Any, path: tuple[Any, ...]) -> Any:
    if not path:
        return obj
    parent = obj
    for p in path[:-1]:
        parent = parent[p]
    del parent[path[-1]]
    return obj


def _hostile(rng: random.Random) -> Any:
    if rng.random() < 0.2:
        return rng.randbytes(rng.randint(0, 256))
    if rng.random() < 0.1:
        return rng.uniform(-1e9, 1e9)
    return rng.choice(HOSTILE)


def _pack(obj: Any) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def mutate(seed: bytes, rng: random.Random, other_schemas: list[str]) -> tuple[str, bytes]:
    """One malformed variant of ``seed``: ``(mutation name, bytes)``."""
    op = rng.randrange(9)
    if op == 0:
        return "random bytes", rng.randbytes(rng.randint(0, 2048))
    if op == 1:
        return "truncated", seed[: rng.randrange(max(1, len(seed)))]
    if op == 2:
        data = bytearray(seed)
        for _ in range(rng.randint(1, 8)):
            i = rng.randrange(len(data))
            data[i] ^= 1 << rng.randrange(8)
        return "byte flips", bytes(data)
    if op == 3:
        return "appended garbage", seed + rng.randbytes(rng.randint(1, 64))
    obj = msgpack.unpackb(seed, raw=False)
    paths = list(_paths(obj))
    path = rng.choice(paths[1:] or paths)
    if op in (4, 5, 6):
        return "hostile field", _pack(_set(obj, path, _hostile(rng)))
    if op == 7:
        if rng.random() < 0.5 and path:
            return "field removed", _pack(_delete(obj, path))
        if isinstance(obj, dict):
            obj[f"extra_{rng.randrange(100)}"] = _hostile(rng)
        return "field added", _pack(obj)
    if isinstance(obj, dict):
        obj["schema"] = rng.choice(other_schemas)
    return "schema swapped", _pack(obj)


@dataclass
class FuzzTally:
    kind: str
    tried: int = 0
    accepted: int = 0
    rejected: int = 0
    crashes: list[str] = field(default_factory=list)
    reasons: Counter[str] = field(default_factory=Counter)
    empty_reasons: int = 0
    seconds: float = 0.0

    def row(self) -> str:
        top = "; ".join(f"{r} x{n}" for r, n in self.reasons.most_common(3))
        return (
            f"{self.kind:16s} tried {self.tried:6d}  accepted {self.accepted:5d}  rejected "
            f"{self.rejected:6d}  crashes {len(self.crashes)}  ({self.seconds:.1f} s)  top: {top}"
        )


def _reason_class(text: str) -> str:
    """The first words of a reason, numbers removed, to group them."""
    words = [w for w in text.replace(":", " ").split() if not any(c.isdigit() for c in w)]
    return " ".join(words[:6])


def fuzz_decoder(
    cls: type,
    n: int,
    rng: random.Random,
    decoder: Callable[[bytes], Any] | None = None,
) -> FuzzTally:
    """``n`` malformed messages of ``cls`` through ``decode``; a tally of what happened."""
    from anytimefusion.errors import SchemaError
    from anytimefusion.io.messages import MESSAGE_TYPES, decode

    seeds = valid_seeds(cls)
    others = [c.SCHEMA for c in MESSAGE_TYPES if c is not cls] + [cls.SCHEMA + "0", "x/1"]
    tally = FuzzTally(cls.__name__)
    t0 = time.perf_counter()
    for _ in range(n):
        name, data = mutate(rng.choice(seeds), rng, others)
        tally.tried += 1
        try:
            msg = decoder(data) if decoder else decode(data, cls)
        except SchemaError as exc:
            tally.rejected += 1
            reason = str(exc)
            if not reason.strip():
                tally.empty_reasons += 1
            tally.reasons[_reason_class(reason)] += 1
        except Exception as exc:  # a crash: anything but SchemaError
            tally.crashes.append(f"{name}: {type(exc).__name__}: {exc}"[:300])
        else:
            if not isinstance(msg, cls):
                tally.crashes.append(f"{name}: returned {type(msg).__name__}")
            else:
                tally.accepted += 1
                for v in (getattr(msg, "stamp_ns", 0),):
                    assert not (isinstance(v, float) and math.isnan(v))
    tally.seconds = time.perf_counter() - t0
    return tally


def fuzz_all(per_kind: int, seed: int = 0) -> list[FuzzTally]:
    from anytimefusion.io.messages import MESSAGE_TYPES

    rng = random.Random(seed)
    return [fuzz_decoder(cls, per_kind, rng) for cls in MESSAGE_TYPES]


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--per-kind", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    tallies = fuzz_all(args.per_kind, args.seed)
    for t in tallies:
        print(t.row())
        for c in t.crashes[:5]:
            print("   CRASH", c)
    return 1 if any(t.crashes or t.empty_reasons for t in tallies) else 0


if __name__ == "__main__":
    raise SystemExit(main())
