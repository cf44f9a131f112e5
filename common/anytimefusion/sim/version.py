"""A version of the simulator that changes whenever its behaviour may change: a digest of the
``sim`` package's source and the shipped presets (so caches of simulated recordings are never
reused across simulator changes)."""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path


def package_digest(*dirs: Path, patterns: tuple[str, ...] = ("*.py", "*.yaml")) -> str:
    """SHA-256 (hex, 12 digits) over the relative names and bytes of the files under ``dirs``
    matching ``patterns``, in a fixed order."""
    h = hashlib.sha256()
    for d in dirs:
        files = sorted({p for pat in patterns for p in d.rglob(pat) if p.is_file()})
        for p in files:
            h.update(str(p.relative_to(d.parent)).encode())
            h.update(b"\0")
            h.update(p.read_bytes())
            h.update(b"\0")
    return h.hexdigest()[:12]


@functools.lru_cache(maxsize=1)
def sim_version() -> str:
    """Digest of ``anytimefusion/sim/*.py``, ``anytimefusion/presets/*.yaml`` and the
    recording writer (``io/recording.py``)."""
    here = Path(__file__).resolve().parent
    pkg = here.parent
    h = hashlib.sha256()
    h.update(package_digest(here, pkg / "presets").encode())
    h.update((pkg / "io" / "recording.py").read_bytes())
    return h.hexdigest()[:12]
