"""NMEA 0183 out (TTM, TLL) and in (RMC, GGA, HDT, VTG): pynmea2 parses every sentence with its
checksum; positions and bearings round-trip within the sentence's precision."""

import math

import numpy as np
import pynmea2
import pytest
from anytimefusion.errors import InvalidInput
from anytimefusion.io import nmea
from anytimefusion.method.frames import Track
from anytimefusion.method.geometry import bearing_deg, map_to_wgs84, wgs84_to_map
from hypothesis import given, settings
from hypothesis import strategies as st

REF = (63.4389029083, 10.39908278)
STAMP = 1_620_114_891_849_424_400  # 07:54:51.849 UTC


def track(tid=7, x=300.0, y=-400.0, status="confirmed", course=123.4, speed=3.2):
    return Track(
        track_id=tid,
        status=status,
        sensors="fused",
        class_id=3,
        x_m=x,
        y_m=y,
        course_deg=course,
        speed_mps=speed,
        range_m=float(np.hypot(x, y)),
        bearing_deg=float(bearing_deg(x, y)),
        cpa_m=120.0,
        tcpa_s=-90.0,
        position_sigma_m=4.0,
        hits=10,
        age_scans=12,
        stamp_ns=STAMP,
    )


def test_checksum_known_sentence():
    # a published example sentence and its checksum
    assert nmea.checksum("GPGLL,5300.97914,N,00259.98174,E,125926,A") == "28"
    s = pynmea2.parse("$GPGLL,5300.97914,N,00259.98174,E,125926,A*28", check=True)
    assert s.sentence_type == "GLL"


def test_ttm_fields_parse_with_pynmea2():
    line = nmea.ttm(5, 0.5, 45.04, 5.2, 270.0, 0.1, -3.5, "AF12", "T", STAMP)
    msg = pynmea2.parse(line, check=True)
    assert isinstance(msg, pynmea2.TTM)
    assert msg.talker == "RA"
    assert msg.target_number == 5
    assert float(msg.distance) == 0.5 and float(msg.bearing) == 45.0 and msg.brg_ref == "T"
    assert float(msg.speed) == 5.2 and float(msg.cog) == 270.0 and msg.cog_unit == "T"
    assert float(msg.dist_cpa) == 0.1 and float(msg.time_cpa) == -3.5
    assert msg.dist_unit == "N" and msg.name == "AF12" and msg.status == "T"
    assert msg.reference == "" and msg.acquisition == "A"
    assert msg.timestamp.strftime("%H%M%S") == "075451"


def test_tll_parses_with_pynmea2_and_position_round_trips():
    line = nmea.tll(12, -33.8567844, 151.2152967, "AF3", "T", STAMP, talker="RA")
    msg = pynmea2.parse(line, check=True)
    assert isinstance(msg, pynmea2.TLL)
    assert msg.target_number == 12 and msg.target_name == "AF3" and msg.target_status == "T"
    assert msg.latitude == pytest.approx(-33.8567844, abs=1e-6 / 60 * 10)
    assert msg.longitude == pytest.approx(151.2152967, abs=1e-6 / 60 * 10)


def test_bad_checksum_is_rejected():
    line = nmea.ttm(1, 1.0, 10.0, 1.0, 10.0, 1.0, 1.0, "X", "T", STAMP)
    broken = line[:-2] + ("00" if line[-2:] != "00" else "11")
    with pytest.raises(pynmea2.ChecksumError):
        pynmea2.parse(broken, check=True)
    with pytest.raises(InvalidInput, match="checksum"):
        nmea.NmeaNav(*REF).feed(broken.encode(), STAMP)
    with pytest.raises(InvalidInput):
        nmea.build("RA", "TTM", ["a,b"])


@settings(max_examples=150, deadline=None)
@given(
    x=st.floats(-5000.0, 5000.0),
    y=st.floats(-5000.0, 5000.0),
    course=st.floats(0.0, 359.9),
    speed=st.floats(0.0, 20.0),
    tid=st.integers(1, 10_000),
)
def test_track_sentences_round_trip_position_and_bearing(x, y, course, speed, tid):
    t = track(tid, x, y, course=course, speed=speed)
    ttm_line, tll_line = nmea.track_sentences([t], {tid: 42}, *REF, STAMP)
    m = pynmea2.parse(ttm_line, check=True)
    bearing_err = abs((float(m.bearing) - t.bearing_deg + 180.0) % 360.0 - 180.0)
    assert bearing_err <= 0.05 + 1e-9
    assert float(m.distance) * nmea.M_PER_NM == pytest.approx(t.range_m, abs=0.0005 * 1852 + 1e-6)
    assert abs((float(m.cog) - course + 180.0) % 360.0 - 180.0) <= 0.05 + 1e-9
    assert float(m.speed) * nmea.MPS_PER_KN == pytest.approx(speed, abs=0.05 * nmea.MPS_PER_KN)
    assert float(m.time_cpa) == pytest.approx(-1.5, abs=0.005)
    ll = pynmea2.parse(tll_line, check=True)
    x2, y2 = wgs84_to_map(ll.latitude, ll.longitude, *REF)
    assert math.hypot(float(x2) - x, float(y2) - y) < 0.05  # 1e-5 arc minute is 2 cm
    assert ll.target_number == 42 and ll.target_name == f"AF{tid}"


def test_target_numbers_are_stable_and_reused():
    n1 = nmea.assign_numbers({}, [10, 11, 12])
    assert n1 == {10: 1, 11: 2, 12: 3}
    n2 = nmea.assign_numbers(n1, [12, 13, 10])
    assert n2 == {12: 3, 10: 1, 13: 2}
    many = nmea.assign_numbers({}, range(150))
    assert len(many) == nmea.MAX_TARGET_NUMBER and set(many.values()) == set(range(1, 100))


def test_lost_and_tentative_status():
    lost = nmea.lost_sentences({5: 4}, STAMP)[0]
    m = pynmea2.parse(lost, check=True)
    assert m.status == "L" and m.target_number == 4 and m.name == "AF5"
    (q_ttm,) = nmea.track_sentences(
        [track(status="tentative")], {7: 1}, *REF, STAMP, with_tll=False
    )
    assert pynmea2.parse(q_ttm, check=True).status == "Q"


def test_nav_in_from_rmc_gga_hdt_vtg():
    lat, lon = map_to_wgs84(120.0, -80.0, *REF)
    la, ns = nmea.format_lat(float(lat))
    lo, ew = nmea.format_lon(float(lon))
    sentences = [
        nmea.build(
            "GP", "RMC", ["075451.84", "A", la, ns, lo, ew, "4.0", "90.0", "040521", "", ""]
        ),
        nmea.build("HE", "HDT", ["93.5", "T"]),
        nmea.build("GP", "VTG", ["91.0", "T", "", "M", "3.9", "N", "7.2", "K"]),
        nmea.build(
            "GP",
            "GGA",
            ["075452.00", la, ns, lo, ew, "1", "08", "0.9", "1.0", "M", "", "M", "", ""],
        ),
    ]
    nav = nmea.NmeaNav(*REF)
    for line in sentences:
        pynmea2.parse(line, check=True)
    # the RMC comes before any heading: no sample yet; the GGA's fix is the first
    (sample,) = nav.feed("\r\n".join(sentences).encode(), STAMP)
    assert sample.stamp_ns == STAMP
    assert (sample.x_m, sample.y_m) == (
        pytest.approx(120.0, abs=0.05),
        pytest.approx(-80.0, abs=0.05),
    )
    assert sample.heading_deg == 93.5 and sample.cog_deg == 91.0
    assert sample.sog_mps == pytest.approx(3.9 * nmea.MPS_PER_KN)
    assert nav.nearest(STAMP + 10**9, 2.0) == sample
    void = nmea.build("GP", "RMC", ["", "V", "", "", "", "", "", "", "", "", ""])
    with pytest.raises(InvalidInput, match="not valid"):
        nav.feed(void.encode(), STAMP + 10**9)
