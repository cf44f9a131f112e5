"""How ``up`` starts a service so that it dies with ``up``:
``python -m anytimefusion.commands.up.child PARENT_PID services.<name> [ARGS...]``.

On Linux the child asks for a parent-death signal (``prctl(PR_SET_PDEATHSIG, SIGTERM)``): the
kernel sends it SIGTERM as soon as the thread of ``up`` that started it is gone, however ``up``
ended (``kill -9`` included), and the service stops as it does on any SIGTERM. If ``up`` died
before the signal was set, the child sees another parent and exits at once. Then it runs the
service module as ``python -m`` would. ``up`` starts every child from its main thread."""

from __future__ import annotations

import ctypes
import os
import runpy
import signal
import sys

PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int) -> bool:
    """Ask for SIGTERM when the parent goes; false when the parent is gone already."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")
    return os.getppid() == parent_pid


def main(argv: list[str]) -> int:
    parent, module, *args = argv
    if not die_with_parent(int(parent)):
        print(f"{module}: its supervisor (pid {parent}) is gone; not starting", file=sys.stderr)
        return 1
    sys.argv = [module, *args]
    runpy.run_module(module, run_name="__main__", alter_sys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
