"""NMEA 0183 sentences: tracked targets out (TTM, TLL), ownship navigation in (RMC, GGA, HDT, VTG).

String building and parsing, no sockets: ``services/nmea`` sends what this module builds and
``services/ingest`` feeds what it receives to :class:`NmeaNav` (parsed by pynmea2, every
checksum checked).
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

import bisect
import math
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from datetime import UTC, datetime
from typing import Literal

import pynmea2

from anytimefusion.errors import InvalidInput
from anytimefusion.method.frames import NavSample, Track
from anytimefusion.method.geometry import map_to_wgs84, wgs84_to_map

M_PER_NM = 1852.0
MPS_PER_KN = M_PER_NM / 3600.0
TargetStatus = Literal["T", "Q", "L"]
MAX_TARGET_NUMBER = 99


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


# ----------------------------------------------------------------------------- formatting
def utc_hhmmss(stamp_ns: int) -> str:
    """UTC time of day ``hhmmss.ss`` of a Unix time in nanoseconds."""
    centis = (stamp_ns // 10_000_000) % (24 * 3600 * 100)
    s, cs = divmod(centis, 100)
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h:02d}{m:02d}{sec:02d}.{cs:02d}"


def _deg_min(value_deg: float, deg_digits: int) -> str:
    a = abs(value_deg)
    d = int(a)
    minutes = round((a - d) * 60.0, 5)
    if minutes >= 60.0:
        d, minutes = d + 1, 0.0
    return f"{d:0{deg_digits}d}{minutes:08.5f}"


def format_lat(lat_deg: float) -> tuple[str, str]:
    """Latitude as ``ddmm.mmmmm`` and ``N``/``S``."""
    return _deg_min(lat_deg, 2), "N" if lat_deg >= 0 else "S"


def format_lon(lon_deg: float) -> tuple[str, str]:
    """Longitude as ``dddmm.mmmmm`` and ``E``/``W``."""
    return _deg_min(lon_deg, 3), "E" if lon_deg >= 0 else "W"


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
    ``AF<track_id>``; TCPA is in minutes, CPA and distance in nautical miles; status ``T`` for
    confirmed and coasting tracks, ``Q`` for tentative ones.
    """
    out = []
    for t in tracks:
        n = numbers.get(t.track_id)
        if n is None:
            continue
        name = f"AF{t.track_id}"
        status: TargetStatus = "Q" if t.status == "tentative" else "T"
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
class NmeaNav:
    """Folds NMEA sentences into ``NavSample``s in the map frame of ``(ref_lat, ref_lon)``."""

    def __init__(self, ref_lat_deg: float, ref_lon_deg: float, keep: int = 512) -> None:
        self.ref = (ref_lat_deg, ref_lon_deg)
        self.heading_deg: float | None = None
        self.sog_mps = 0.0
        self.cog_deg = 0.0
        self.last_ns = -1
        self.history: deque[NavSample] = deque(maxlen=keep)

    def feed(self, datagram: bytes, received_ns: int) -> list[NavSample]:
        """Parse every sentence of one datagram; returns the new samples. Raises on the first
        bad sentence (the good ones before it are kept)."""
        try:
            text = datagram.decode("ascii")
        except UnicodeDecodeError as exc:
            raise InvalidInput(f"NMEA datagram is not ASCII: {exc}") from exc
        out = []
        for line in text.splitlines():
            line = line.strip()
            if line:
                nav = self.sentence(line, received_ns)
                if nav is not None:
                    out.append(nav)
        return out

    def sentence(self, line: str, received_ns: int) -> NavSample | None:
        if "*" not in line:
            raise InvalidInput(f"NMEA sentence without checksum: {line[:80]!r}")
        try:
            msg = pynmea2.parse(line, check=True)
        except pynmea2.ChecksumError as exc:
            raise InvalidInput(f"NMEA checksum mismatch: {line[:80]!r}") from exc
        except (pynmea2.ParseError, ValueError, AttributeError) as exc:
            raise InvalidInput(f"NMEA sentence does not parse: {line[:80]!r} ({exc})") from exc
        kind = msg.sentence_type
        try:
            if kind == "HDT":
                self.heading_deg = _angle(float(msg.heading), "heading")
                return None
            if kind == "VTG":
                if msg.spd_over_grnd_kts not in (None, ""):
                    self.sog_mps = _speed(float(msg.spd_over_grnd_kts) * MPS_PER_KN)
                if msg.true_track not in (None, ""):
                    self.cog_deg = _angle(float(msg.true_track), "course")
                return None
            if kind == "RMC":
                if msg.status != "A":
                    raise InvalidInput(f"NMEA RMC fix not valid (status {msg.status!r})")
                if msg.spd_over_grnd not in (None, ""):
                    self.sog_mps = _speed(float(msg.spd_over_grnd) * MPS_PER_KN)
                if msg.true_course not in (None, ""):
                    self.cog_deg = _angle(float(msg.true_course), "course")
                stamp = received_ns
                if msg.datestamp and msg.timestamp:
                    dt = datetime.combine(msg.datestamp, msg.timestamp)
                    stamp = int(dt.replace(tzinfo=dt.tzinfo or UTC).timestamp() * 1e9)
                return self._fix(float(msg.latitude), float(msg.longitude), stamp)
            if kind == "GGA":
                if int(msg.gps_qual or 0) == 0:
                    raise InvalidInput("NMEA GGA without a fix (quality 0)")
                return self._fix(float(msg.latitude), float(msg.longitude), received_ns)
        except InvalidInput:
            raise
        except (TypeError, ValueError) as exc:
            raise InvalidInput(f"NMEA {kind} field out of range: {exc}") from exc
        return None

    def _fix(self, lat: float, lon: float, stamp_ns: int) -> NavSample | None:
        if not (math.isfinite(lat) and math.isfinite(lon)) or abs(lat) > 90 or abs(lon) > 180:
            raise InvalidInput(f"NMEA position out of range: {lat}, {lon}")
        if stamp_ns <= self.last_ns:
            raise InvalidInput(f"NMEA time going backwards ({stamp_ns} <= {self.last_ns})")
        if self.heading_deg is None:
            return None
        x, y = wgs84_to_map(lat, lon, *self.ref)
        self.last_ns = stamp_ns
        nav = NavSample(
            stamp_ns=stamp_ns,
            x_m=float(x),
            y_m=float(y),
            heading_deg=self.heading_deg,
            sog_mps=self.sog_mps,
            cog_deg=self.cog_deg,
        )
        self.history.append(nav)
        return nav

    def nearest(self, stamp_ns: int, max_age_s: float) -> NavSample | None:
        """The fix nearest ``stamp_ns`` within ``max_age_s``."""
        if not self.history:
            return None
        stamps = [n.stamp_ns for n in self.history]
        i = bisect.bisect_left(stamps, stamp_ns)
        best = min(
            (self.history[j] for j in (i - 1, i) if 0 <= j < len(stamps)),
            key=lambda n: abs(n.stamp_ns - stamp_ns),
        )
        return best if abs(best.stamp_ns - stamp_ns) <= max_age_s * 1e9 else None


def _angle(value: float, what: str) -> float:
    if not math.isfinite(value) or not 0.0 <= value <= 360.0:
        raise InvalidInput(f"NMEA {what} {value} outside [0, 360]")
    return value % 360.0


def _speed(value: float) -> float:
    if not math.isfinite(value) or value < 0 or value > 100:
        raise InvalidInput(f"NMEA speed {value} m/s out of range")
    return value
