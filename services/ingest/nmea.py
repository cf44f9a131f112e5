"""Ownship navigation from NMEA 0183 sentences ($GPRMC, $GPGGA, $HEHDT, $GPVTG) via pynmea2.

Every sentence's checksum is checked; a sentence that does not parse, fails its checksum or
carries a non-finite or out-of-range value raises ``InvalidInput`` naming the reason. A
navigation sample is produced for each position fix once a heading is known.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from datetime import UTC, datetime

import pynmea2
from anytimefusion.errors import InvalidInput
from anytimefusion.method.frames import NavSample
from anytimefusion.method.geometry import wgs84_to_map

KNOT_MPS = 1852.0 / 3600.0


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
                    self.sog_mps = _speed(float(msg.spd_over_grnd_kts) * KNOT_MPS)
                if msg.true_track not in (None, ""):
                    self.cog_deg = _angle(float(msg.true_track), "course")
                return None
            if kind == "RMC":
                if msg.status != "A":
                    raise InvalidInput(f"NMEA RMC fix not valid (status {msg.status!r})")
                if msg.spd_over_grnd not in (None, ""):
                    self.sog_mps = _speed(float(msg.spd_over_grnd) * KNOT_MPS)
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
