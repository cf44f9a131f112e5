"""Which CPUs a service runs on (``AF_<SERVICE>_CPUS``): a CPU list, applied to every thread.

A CPU list is what ``taskset -c`` takes (``0``, ``0-2,5``), or one of two forms that fit any
machine: ``last``, the highest-numbered CPU the process may use, and ``all-but-last``, the
others. The layout they make, fusion on ``last`` and everything else on ``all-but-last``,
gives fusion a core of its own: when a radar frame comes, its thread is woken on a CPU that is
not also waking the router, ingest, calibration and ipm, and between frames nothing else runs
there to empty its caches (``anytimefusion bench`` measures it against the unpinned layout).

Applied before the service opens its Zenoh session; every thread the process has by then
(NumPy's BLAS threads start at import) is moved as well, and threads started later inherit it.
"""

from __future__ import annotations

import os
import re

from anytimefusion.errors import ConfigError

#: the symbolic CPU lists
SYMBOLIC = ("last", "all-but-last")
_LIST = re.compile(r"^\d+(-\d+)?(,\d+(-\d+)?)*$")


def check_spec(spec: str | None) -> str | None:
    """``spec`` normalised (``None`` for unset: empty, ``all``), or ``ValueError`` when it is
    not a CPU list or a symbolic one."""
    if spec is None:
        return None
    s = spec.strip().lower().replace(" ", "")
    if s in ("", "all"):
        return None
    if s in SYMBOLIC:
        return s
    if not _LIST.match(s):
        raise ValueError(f"{spec!r} is not a CPU list (e.g. 0-2,5), 'last' or 'all-but-last'")
    for part in s.split(","):
        lo, _, hi = part.partition("-")
        if hi and int(hi) < int(lo):
            raise ValueError(f"CPU range {part!r} runs backwards")
    return s


def resolve(spec: str | None, available: frozenset[int] | set[int]) -> frozenset[int] | None:
    """The CPUs of ``spec`` among ``available`` (the process's own, usually); ``None``: leave
    it alone. ``all-but-last`` on a single CPU is that CPU (there is no other). Raises
    ``ConfigError`` for a CPU the process may not use."""
    s = check_spec(spec)
    if s is None:
        return None
    if not available:
        raise ConfigError("no CPU is available to this process")
    last = max(available)
    if s == "last":
        return frozenset({last})
    if s == "all-but-last":
        rest = frozenset(available) - {last}
        return rest or frozenset(available)
    cpus: set[int] = set()
    for part in s.split(","):
        lo, _, hi = part.partition("-")
        cpus.update(range(int(lo), int(hi or lo) + 1))
    missing = cpus - set(available)
    if missing:
        raise ConfigError(
            f"CPUs {format_cpus(missing)} are not available to this process "
            f"(it may use {format_cpus(available)})"
        )
    return frozenset(cpus)


def format_cpus(cpus: frozenset[int] | set[int]) -> str:
    """``{0, 1, 2, 5}`` -> ``0-2,5``."""
    out: list[str] = []
    for c in sorted(cpus):
        if out and c == int(out[-1].rsplit("-", 1)[-1]) + 1:
            out[-1] = f"{out[-1].split('-')[0]}-{c}"
        else:
            out.append(str(c))
    return ",".join(out)


def apply(spec: str | None) -> frozenset[int] | None:
    """Pin this process, every thread it has, to the CPUs of ``spec`` (``None``: unchanged).
    Returns the CPUs set."""
    cpus = resolve(spec, frozenset(os.sched_getaffinity(0)))
    if cpus is not None:
        pin_threads(cpus)
    return cpus


def layout_spec(service: str) -> str:
    """The CPU list of ``service`` in the latency layout docker compose deploys
    (deploy/env/*.env, ``anytimefusion up --cpu-layout``, ``anytimefusion bench``): fusion on
    the last CPU, every other service on the others."""
    return "last" if service == "fusion" else "all-but-last"


def leave_last_cpu() -> tuple[frozenset[int], frozenset[int]]:
    """Move this process, every thread, off the last of its CPUs (what the layout gives a
    process that is not fusion, e.g. one holding the router); returns its CPUs before and
    after (pass the first to :func:`pin_threads` to go back)."""
    rest = resolve(layout_spec("router"), frozenset(os.sched_getaffinity(0)))
    assert rest is not None  # a symbolic spec always resolves
    return pin_threads(rest), rest


def pin_threads(cpus: frozenset[int] | set[int]) -> frozenset[int]:
    """Pin this process, every thread it has, to ``cpus``; returns the main thread's CPUs
    before (to restore them with this)."""
    before = frozenset(os.sched_getaffinity(0))
    os.sched_setaffinity(0, cpus)
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setaffinity(int(tid), cpus)
        except ProcessLookupError:  # the thread ended meanwhile
            continue
    return before
