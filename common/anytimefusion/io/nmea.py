"""NMEA 0183 sentences: tracked targets out (TTM, TLL), ownship navigation in (RMC, GGA, HDT, VTG).

Pure string building and parsing, no sockets: ``services/nmea`` sends what this module builds.
A sentence is ``$<talker><type>,<field>,...*<checksum>``; the checksum is the XOR of every
character between ``$`` and ``*``, as two upper-case hex digits. Senders append ``\\r\\n``.

Out, as a radar ARPA unit feeds a chart plotter (OpenCPN shows them as ARPA targets):

* **TTM** (tracked target message): target number, distance (nm), bearing from ownship (true),
  target speed (kn), course (true), CPA distance (nm), TCPA (minutes, negative once passed),
  units ``N``, name, status (``T`` tracking, ``Q`` acquiring, ``L`` lost), reference target flag,
  UTC time ``hhmmss.ss``, acquisition type ``A`` (automatic).
* **TLL** (target latitude and longitude): number, latitude ``ddmm.mmmmm`` N/S, longitude
  ``dddmm.mmmmm`` E/W, name, UTC, status, reference flag.

Precision on the wire: distances 0.001 nm (1.9 m), angles 0.1 deg, speeds 0.1 kn, TCPA
0.01 min, positions 0.00001 arc minute (2 cm).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Literal

from anytimefusion.errors import InvalidInput
from anytimefusion.method.frames import NavSample, Track
from anytimefusion.method.geometry import map_to_wgs84, wgs84_to_map

M_PER_NM = 1852.0
MPS_PER_KN = M_PER_NM / 3600.0
TargetStatus = Literal["T", "Q", "L"]
MAX_TARGET_NUMBER = 99


@dataclass(frozen=True)
class Sentence:
    """A parsed sentence: ``talker`` (``GP``, ``RA``, ...), ``kind`` (``RMC``, ...), fields."""

    talker: str
    kind: str
    fields: tuple[str, ...]


def checksum(body: str) -> str:
    """XOR checksum of ``body`` (the text between ``$`` and ``*``), two upper-case hex digits."""
    value = 0
    for ch in body.encode("ascii"):
        value ^= ch
    return f"{value:02X}"


def build(talker: str, kind: str, fields: Sequence[str]) -> str:
    """``$<talker><kind>,<fields>*<checksum>`` (without the line ending).

    Raises ``InvalidInput`` if a field holds a delimiter (``$ * , ! \\r \\n``) or a talker is not
    two characters.
    """
    if len(talker) != 2 or not talker.isalnum():
        raise InvalidInput(f"talker id must be two letters, got {talker!r}")
    for f in fields:
        if any(c in f for c in "$*,!\r\n") or not f.isascii():
            raise InvalidInput(f"NMEA field may not contain delimiters: {f!r}")
    body = ",".join([talker + kind, *fields])
    return f"${body}*{checksum(body)}"


def parse(line: str) -> Sentence:
    """Parse one sentence, checking its checksum when present.

    Raises ``InvalidInput`` on a missing ``$``/``!``, a bad or malformed checksum, or a short
    address field.
    """
    text = line.strip()
    if not text or text[0] not in "$!":
        raise InvalidInput(f"not an NMEA sentence: {line!r}")
    body, star, given = text[1:].partition("*")
    if star:
        if len(given) != 2 or given.upper() != checksum(body):
            raise InvalidInput(f"bad NMEA checksum in {line!r}")
    parts = body.split(",")
    address = parts[0]
    if len(address) < 5:
        raise InvalidInput(f"bad NMEA address field in {line!r}")
    return Sentence(talker=address[:2], kind=address[2:], fields=tuple(parts[1:]))


# ----------------------------------------------------------------------------- formatting
def utc_hhmmss(stamp_ns: int) -> str:
    """UTC time of day ``hhmmss.ss`` of a Unix time in nanoseconds."""
    centis = (stamp_ns // 10_000_000) % (24 * 3600 * 100)
    s, cs = divmod(centis, 100)
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h:02d}{m:02d}{sec:02d}.{cs:02d}"


def format_lat(lat_deg: float) -> tuple[str, str]:
    """Latitude as ``ddmm.mmmmm`` and ``N``/``S``."""
    hemi = "N" if lat_deg >= 0 else "S"
    a = abs(lat_deg)
    d = int(a)
    minutes = round((a - d) * 60.0, 5)
    if minutes >= 60.0:
        d, minutes = d + 1, 0.0
    return f"{d:02d}{minutes:08.5f}", hemi


def format_lon(lon_deg: float) -> tuple[str, str]:
    """Longitude as ``dddmm.mmmmm`` and ``E``/``W``."""
    hemi = "E" if lon_deg >= 0 else "W"
    a = abs(lon_deg)
    d = int(a)
    minutes = round((a - d) * 60.0, 5)
    if minutes >= 60.0:
        d, minutes = d + 1, 0.0
    return f"{d:03d}{minutes:08.5f}", hemi


def parse_latlon(value: str, hemi: str) -> float:
    """``ddmm.mmmm``/``dddmm.mmmm`` with its hemisphere letter -> signed degrees."""
    try:
        raw = float(value)
    except ValueError as exc:
        raise InvalidInput(f"bad NMEA coordinate {value!r}") from exc
    d = int(raw // 100)
    deg = d + (raw - 100 * d) / 60.0
    if hemi in ("S", "W"):
        return -deg
    if hemi not in ("N", "E"):
        raise InvalidInput(f"bad NMEA hemisphere {hemi!r}")
    return deg


def _f(value: float, decimals: int) -> str:
    if not math.isfinite(value):
        return ""
    return f"{value:.{decimals}f}"


# ----------------------------------------------------------------------------- targets out
def ttm(
    number: int,
    distance_nm: float,
    bearing_deg: float,
    speed_kn: float,
    course_deg: float,
    cpa_nm: float,
    tcpa_min: float,
    name: str,
    status: TargetStatus,
    stamp_ns: int,
    *,
    reference: bool = False,
    talker: str = "RA",
) -> str:
    """A TTM sentence (see the module doc); bearing and course true, distances in nm."""
    if not 0 <= number <= 999:
        raise InvalidInput(f"target number {number} out of 0..999")
    return build(
        talker,
        "TTM",
        [
            f"{number:02d}",
            _f(distance_nm, 3),
            _f(bearing_deg % 360.0, 1),
            "T",
            _f(speed_kn, 1),
            _f(course_deg % 360.0, 1),
            "T",
            _f(cpa_nm, 3),
            _f(tcpa_min, 2),
            "N",
            name,
            status,
            "R" if reference else "",
            utc_hhmmss(stamp_ns),
            "A",
        ],
    )


def tll(
    number: int,
    lat_deg: float,
    lon_deg: float,
    name: str,
    status: TargetStatus,
    stamp_ns: int,
    *,
    reference: bool = False,
    talker: str = "RA",
) -> str:
    """A TLL sentence (target position in WGS-84)."""
    if not 0 <= number <= 999:
        raise InvalidInput(f"target number {number} out of 0..999")
    lat, ns = format_lat(lat_deg)
    lon, ew = format_lon(lon_deg)
    return build(
        talker,
        "TLL",
        [
            f"{number:02d}",
            lat,
            ns,
            lon,
            ew,
            name,
            utc_hhmmss(stamp_ns),
            status,
            "R" if reference else "",
        ],
    )


def assign_numbers(previous: Mapping[int, int], track_ids: Iterable[int]) -> dict[int, int]:
    """Stable TTM target numbers (1..99) for track ids: a track keeps its number while it lives,
    numbers of gone tracks are reused (lowest free first); tracks beyond 99 get none."""
    ids = list(track_ids)
    out = {t: previous[t] for t in ids if t in previous}
    free = sorted(set(range(1, MAX_TARGET_NUMBER + 1)) - set(out.values()))
    for t in ids:
        if t not in out and free:
            out[t] = free.pop(0)
    return out


def track_status(track: Track) -> TargetStatus:
    """TTM status of a track: confirmed or coasting ``T``, tentative ``Q``."""
    return "Q" if track.status == "tentative" else "T"


def track_sentences(
    tracks: Sequence[Track],
    numbers: Mapping[int, int],
    ref_lat_deg: float,
    ref_lon_deg: float,
    stamp_ns: int,
    *,
    talker: str = "RA",
    with_tll: bool = True,
) -> list[str]:
    """TTM (and TLL) sentences for the tracks that have a number in ``numbers``.

    ``ref_lat_deg``/``ref_lon_deg`` is the map frame's reference point (for TLL). Names are
    ``AF<track_id>``; TCPA is in minutes, CPA and distance in nautical miles.
    """
    out = []
    for t in tracks:
        n = numbers.get(t.track_id)
        if n is None:
            continue
        name = f"AF{t.track_id}"
        status = track_status(t)
        out.append(
            ttm(
                n,
                t.range_m / M_PER_NM,
                t.bearing_deg,
                t.speed_mps / MPS_PER_KN,
                t.course_deg,
                t.cpa_m / M_PER_NM,
                t.tcpa_s / 60.0,
                name,
                status,
                stamp_ns,
                talker=talker,
            )
        )
        if with_tll:
            lat, lon = map_to_wgs84(t.x_m, t.y_m, ref_lat_deg, ref_lon_deg)
            out.append(tll(n, float(lat), float(lon), name, status, stamp_ns, talker=talker))
    return out


def lost_sentences(numbers: Mapping[int, int], stamp_ns: int, *, talker: str = "RA") -> list[str]:
    """TTM with status ``L`` for targets that disappeared (``{track_id: number}``)."""
    return [
        ttm(
            n,
            math.nan,
            math.nan,
            math.nan,
            math.nan,
            math.nan,
            math.nan,
            f"AF{tid}",
            "L",
            stamp_ns,
            talker=talker,
        )
        for tid, n in sorted(numbers.items(), key=lambda kv: kv[1])
    ]


# ----------------------------------------------------------------------------- nav in
@dataclass(frozen=True)
class NmeaNav:
    """Ownship navigation gathered from RMC/GGA/HDT/VTG; ``None`` until a sentence gave it."""

    lat_deg: float | None = None
    lon_deg: float | None = None
    heading_deg: float | None = None
    sog_kn: float | None = None
    cog_deg: float | None = None
    fix_valid: bool = False


def _num(value: str) -> float | None:
    if value == "":
        return None
    try:
        return float(value)
    except ValueError as exc:
        raise InvalidInput(f"bad NMEA number {value!r}") from exc


def update_nav(nav: NmeaNav, sentence: Sentence) -> NmeaNav:
    """Fold one RMC, GGA, HDT or VTG sentence into ``nav`` (other kinds leave it as it is)."""
    f = sentence.fields

    def field_(i: int) -> str:
        return f[i] if i < len(f) else ""

    if sentence.kind == "RMC":
        valid = field_(1) == "A"
        out = replace(nav, fix_valid=valid)
        if valid and field_(2) and field_(4):
            out = replace(
                out,
                lat_deg=parse_latlon(field_(2), field_(3)),
                lon_deg=parse_latlon(field_(4), field_(5)),
            )
        sog, cog = _num(field_(6)), _num(field_(7))
        return replace(
            out,
            sog_kn=sog if sog is not None else out.sog_kn,
            cog_deg=cog if cog is not None else out.cog_deg,
        )
    if sentence.kind == "GGA":
        quality = field_(5)
        valid = quality not in ("", "0")
        if valid and field_(1) and field_(3):
            return replace(
                nav,
                lat_deg=parse_latlon(field_(1), field_(2)),
                lon_deg=parse_latlon(field_(3), field_(4)),
                fix_valid=True,
            )
        return replace(nav, fix_valid=valid and nav.fix_valid)
    if sentence.kind == "HDT":
        h = _num(field_(0))
        return replace(nav, heading_deg=h) if h is not None else nav
    if sentence.kind == "VTG":
        cog, sog = _num(field_(0)), _num(field_(4))
        return replace(
            nav,
            cog_deg=cog if cog is not None else nav.cog_deg,
            sog_kn=sog if sog is not None else nav.sog_kn,
        )
    return nav


def to_nav_sample(
    nav: NmeaNav, stamp_ns: int, ref_lat_deg: float, ref_lon_deg: float
) -> NavSample | None:
    """A :class:`NavSample` in the map frame once a valid position is known, else ``None``.

    Heading falls back to the course over ground when no HDT was seen.
    """
    if not nav.fix_valid or nav.lat_deg is None or nav.lon_deg is None:
        return None
    x, y = wgs84_to_map(nav.lat_deg, nav.lon_deg, ref_lat_deg, ref_lon_deg)
    cog = nav.cog_deg if nav.cog_deg is not None else 0.0
    heading = nav.heading_deg if nav.heading_deg is not None else cog
    return NavSample(
        stamp_ns=stamp_ns,
        x_m=float(x),
        y_m=float(y),
        heading_deg=heading,
        sog_mps=(nav.sog_kn or 0.0) * MPS_PER_KN,
        cog_deg=cog,
    )
