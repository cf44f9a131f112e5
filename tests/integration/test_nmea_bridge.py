"""The NMEA bridge as a real process: a real router on loopback, tracks put on the bus, TTM/TLL
datagrams received over real UDP and parsed by pynmea2 with their checksums."""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pynmea2
import pytest
from anytimefusion.io.messages import convert, encode, keys
from anytimefusion.method.frames import Track
from anytimefusion.method.geometry import bearing_deg, wgs84_to_map
from anytimefusion.runtime.pubsub import advanced_publisher

pytestmark = pytest.mark.integration

REF = (63.4389029083, 10.39908278)


def _track(tid: int, x: float, y: float, status: str = "confirmed") -> Track:
    return Track(
        track_id=tid,
        status=status,
        sensors="radar_only",
        class_id=-1,
        x_m=x,
        y_m=y,
        course_deg=250.0,
        speed_mps=4.0,
        range_m=math.hypot(x, y),
        bearing_deg=float(bearing_deg(x, y)),
        cpa_m=80.0,
        tcpa_s=120.0,
        position_sigma_m=5.0,
        hits=9,
        age_scans=9,
        stamp_ns=time.time_ns(),
    )


def _payload(tracks: list[Track], seq: int) -> bytes:
    msg = convert.tracks_to_msg(
        tracks,
        ref_lat_deg=REF[0],
        ref_lon_deg=REF[1],
        source="test",
        stamp_ns=time.time_ns(),
        seq=seq,
    )
    return encode(msg)


def _receive(udp: socket.socket, want: set[str], timeout: float = 15.0) -> list[str]:
    """Datagrams until every sentence type in ``want`` arrived (or the timeout)."""
    lines: list[str] = []
    seen: set[str] = set()
    deadline = time.monotonic() + timeout
    while not want <= seen:
        udp.settimeout(max(deadline - time.monotonic(), 0.01))
        try:
            data, _ = udp.recvfrom(4096)
        except TimeoutError:
            break
        for line in data.decode("ascii").splitlines():
            lines.append(line)
            msg = pynmea2.parse(line, check=True)
            seen.add(f"{msg.sentence_type}:{getattr(msg, 'status', '')}")
    return lines


def test_bridge_sends_confirmed_tracks_as_ttm_and_tll(launcher, client, root):
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind(("127.0.0.1", 0))
    port = udp.getsockname()[1]
    publisher = advanced_publisher(client, keys.tracks(root))
    try:
        # published before the bridge starts: it must get this picture from the cache
        publisher.put(_payload([_track(11, 600.0, -250.0), _track(12, 10.0, 10.0, "tentative")], 1))
        launcher.start("nmea", env={"AF_NMEA_PORT": str(port), "AF_NMEA_HOST": "127.0.0.1"})
        lines = _receive(udp, {"TTM:T", "TLL:"})
        ttms = [pynmea2.parse(s, check=True) for s in lines if s[3:6] == "TTM"]
        tlls = [pynmea2.parse(s, check=True) for s in lines if s[3:6] == "TLL"]
        assert ttms and tlls, lines
        assert all(s.startswith("$RA") for s in lines)
        assert {m.name for m in ttms} == {"AF11"}  # the tentative track is not sent
        ttm = ttms[0]
        assert ttm.status == "T" and ttm.target_number == 1
        assert float(ttm.bearing) == pytest.approx(float(bearing_deg(600.0, -250.0)), abs=0.05)
        assert float(ttm.distance) * 1852.0 == pytest.approx(650.0, abs=1.0)
        assert float(ttm.cog) == 250.0 and float(ttm.time_cpa) == 2.0
        x, y = wgs84_to_map(tlls[0].latitude, tlls[0].longitude, *REF)
        np.testing.assert_allclose([float(x), float(y)], [600.0, -250.0], atol=0.05)

        # the track disappears: the bridge says so once with status L
        publisher.put(_payload([], 2))
        lost = _receive(udp, {"TTM:L"})
        assert any(pynmea2.parse(s).status == "L" for s in lost if s[3:6] == "TTM"), lost
    finally:
        publisher.undeclare()
        udp.close()
