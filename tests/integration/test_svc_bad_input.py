"""Bad input per service: rejected with a reason on the errors key, the service carries on."""

from __future__ import annotations

import socket
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh
from anytimefusion.io.messages import convert, encode, keys
from anytimefusion.io.recording import open_recording
from anytimefusion.runtime.durable import durable_put
from anytimefusion.runtime.procinfo import free_port
from anytimefusion.runtime.pubsub import advanced_publisher, decode_sample, get_samples
from svc_helpers import KeyWatch, Launcher, decode_error, decode_status
from svc_payloads import azimuth_payload, bad_frames, frame_bundle

pytestmark = pytest.mark.integration


def _last_seq(status: KeyWatch, instance: str, seq: int, timeout: float = 20.0) -> None:
    status.wait(
        lambda ss: any(
            (m := decode_status(s)).instance == instance and m.counters.get("last_seq", -1) >= seq
            for s in ss
        ),
        timeout,
        f"{instance} to handle frame {seq}",
    )


def _counters(status: KeyWatch, instance: str) -> dict[str, int]:
    ms = [m for m in map(decode_status, status.samples) if m.instance == instance]
    return dict(ms[-1].counters)


@pytest.mark.parametrize("service", ["fusion", "calibration", "ipm"])
def test_frame_consumers_reject_bad_frames_and_carry_on(
    service: str,
    launcher: Launcher,
    client: zenoh.Session,
    root: str,
    tmp_path: Path,
    short_recording: Path,
    watch,
) -> None:
    rec = open_recording(short_recording)
    frames = [rec.frame(i) for i in range(5)]
    now = time.time_ns()
    sensors = advanced_publisher(client, keys.sensors(root))
    sensors.put(encode(convert.sensor_config_to_msg(rec.sensors, source="test", stamp_ns=now)))
    chart = advanced_publisher(client, keys.chart(root))
    chart.put(encode(convert.chart_to_msg(rec.chart, source="test", stamp_ns=now)))
    errors = watch(keys.errors(root, service))
    status = watch(keys.status(root, service))
    proc = launcher.start(service, instance=f"{service}-x")
    status.wait(
        lambda ss: any(decode_status(s).state == "running" for s in ss), 10, f"{service} active"
    )
    frame_key = keys.frame(root)
    client.put(
        frame_key, frame_bundle(frames[0], seq=0), congestion_control=zenoh.CongestionControl.BLOCK
    )
    _last_seq(status, proc.instance, 0)

    bad = bad_frames(frame_bundle(frames[1], seq=1), frames[1])
    for i, (what, payload) in enumerate(bad.items(), start=1):
        client.put(frame_key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
        got = errors.wait_count(i, 10)
        err = decode_error(got[-1])
        assert err.reason and err.service == service, what
        print(f"{service} {what}: {err.error_class}: {err.reason[:100]}")
    # time going backwards: frame 2, then frame 1 again
    client.put(
        frame_key, frame_bundle(frames[2], seq=2), congestion_control=zenoh.CongestionControl.BLOCK
    )
    _last_seq(status, proc.instance, 2)
    client.put(
        frame_key, frame_bundle(frames[1], seq=3), congestion_control=zenoh.CongestionControl.BLOCK
    )
    err = decode_error(errors.wait_count(len(bad) + 1, 10)[-1])
    assert "backwards" in err.reason
    # and good frames keep producing output
    client.put(
        frame_key, frame_bundle(frames[3], seq=4), congestion_control=zenoh.CongestionControl.BLOCK
    )
    _last_seq(status, proc.instance, 3)
    assert proc.popen.poll() is None
    status.wait(
        lambda ss: _counters(status, proc.instance).get("rejected") == len(bad) + 1,
        5,
        "the rejected counter",
    )
    c = _counters(status, proc.instance)
    assert c["in"] == c["accepted"] + c["rejected"]
    sensors.undeclare()
    chart.undeclare()


def test_store_rejects_bad_values_and_carries_on(
    launcher: Launcher, client: zenoh.Session, root: str, tmp_path: Path, watch
) -> None:
    errors = watch(keys.errors(root, "store"))
    launcher.start("store", env={"AF_STORE_DB": str(tmp_path / "s.sqlite")})
    key = keys.calib_azimuth(root, "cam0")
    good = azimuth_payload("cam0", 1)
    import msgpack

    wrong = msgpack.unpackb(good)
    wrong["schema"] = "azimuth_model/7"
    nan = msgpack.unpackb(good)
    nan["coeffs"] = [float("nan"), 1.0]
    bad = {
        "truncated": good[:10],
        "random bytes": np.random.default_rng(1).integers(0, 256, 500, dtype=np.uint8).tobytes(),
        "wrong schema version": msgpack.packb(wrong),
        "NaN field": msgpack.packb(nan),
        "oversized payload": b"\x01" * (17 * 1024 * 1024),
    }
    for i, (what, payload) in enumerate(bad.items(), start=1):
        assert durable_put(client, key, payload) is None, what  # never acknowledged
        err = decode_error(errors.wait_count(2 * i - 1, 10)[-1])
        assert err.reason, what
    client.delete(key)
    assert durable_put(client, key, good) == 1
    assert [s.payload.to_bytes() for s in get_samples(client, f"{key}?history=all")] == [good]


def test_ingest_rejects_bad_recording_frames_and_nmea(
    launcher: Launcher,
    client: zenoh.Session,
    root: str,
    tmp_path: Path,
    short_recording: Path,
    watch,
) -> None:
    import json
    import shutil

    rec_dir = tmp_path / "broken"
    shutil.copytree(short_recording, rec_dir)
    manifest = json.loads((rec_dir / "manifest.json").read_text())
    manifest["frame_count"] = 8
    (rec_dir / "manifest.json").write_text(json.dumps(manifest))
    frames = rec_dir / "frames"
    radar = frames / "000001" / "radar.png"
    radar.write_bytes(radar.read_bytes()[:100])  # truncated PNG
    meta = json.loads((frames / "000002" / "frame.json").read_text())
    meta["nav"]["x_m"] = float("nan")
    (frames / "000002" / "frame.json").write_text(json.dumps(meta))
    meta = json.loads((frames / "000004" / "frame.json").read_text())
    meta["stamp_ns"] = 1  # time going backwards
    (frames / "000004" / "frame.json").write_text(json.dumps(meta))
    cam = sorted(frames.glob("000005/cam_*.png"))[0]
    import cv2

    cv2.imwrite(str(cam), np.zeros((10, 10), np.uint8))  # wrong image size
    (frames / "000006" / "frame.json").write_text("{not json")
    errors = watch(keys.errors(root, "ingest"))
    bundles = watch(keys.frame(root))
    nav = watch(keys.nav(root))
    port = free_port(socket.SOCK_DGRAM)
    proc = launcher.start(
        "ingest",
        "--recording",
        str(rec_dir),
        "--speed",
        "50",
        "--nmea-udp",
        f"127.0.0.1:{port}",
        "--no-exit-when-done",
    )
    got = errors.wait_count(5, 20)
    bundles.wait_count(3, 20)
    reasons = [decode_error(s).reason for s in got]
    print("\n".join(reasons))
    assert any("backwards" in r for r in reasons)
    assert any("radar.png" in r for r in reasons)
    # NMEA: bad sentences rejected, good ones produce navigation
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    good = [
        "$HEHDT,45.0,T*1E",
        "$GPRMC,120000,A,3529.0000,N,12923.0000,E,5.0,45.0,141226,,,A*6E",
    ]
    for line in (
        "$GPRMC,120000,A,3529.0000,N,12923.0000,E,5.0,45.0,141226,,,A*00",
        "\xff\xfe garbage",
        "$GPRMC,120000,V,,,,,,,141226,,,N*53",
    ):
        udp.sendto(line.encode("latin-1"), ("127.0.0.1", port))
    for line in good:
        udp.sendto(_with_checksum(line).encode(), ("127.0.0.1", port))
    udp.sendto(
        _with_checksum("$GPRMC,115959,A,3529.0000,N,12923.0000,E,5.0,45.0,141226,,,A*00").encode(),
        ("127.0.0.1", port),
    )
    more = errors.wait_count(len(got) + 4, 20)
    nmea_reasons = [decode_error(s).reason for s in more if "NMEA" in decode_error(s).reason]
    print("\n".join(nmea_reasons))
    assert any("checksum" in r for r in nmea_reasons)
    assert any("backwards" in r for r in nmea_reasons)
    assert proc.popen.poll() is None
    from anytimefusion.io.messages import NavMsg

    got_nav = nav.wait_count(1, 10)
    assert decode_sample(got_nav[-1], NavMsg).heading_deg == 45.0
    udp.close()


def _with_checksum(sentence: str) -> str:
    body = sentence.split("*")[0].lstrip("$")
    cs = 0
    for ch in body:
        cs ^= ord(ch)
    return f"${body}*{cs:02X}"
