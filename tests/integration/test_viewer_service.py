"""The viewer as a process on a real router: liveliness, status, the JSON state and the SSE
stream follow what real recorded frames, tracks and calibration put on the bus."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import pytest
import zenoh
from anytimefusion.io.messages import ErrorMsg, StatusMsg, encode, keys
from anytimefusion.io.recording import open_recording
from anytimefusion.runtime.procinfo import free_port
from svc_helpers import Launcher, decode_status
from viewer_feed import feed

pytestmark = pytest.mark.integration


def _get(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=5) as r:
        return json.load(r) if r.headers.get_content_type() == "application/json" else r.read()


def _wait_state(url: str, predicate: Any, timeout: float, what: str) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while True:
        state = _get(url + "api/state")
        if predicate(state):
            return state
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}: {json.dumps(state)[:2000]}")
        time.sleep(0.05)


def _sse_events(url: str, n: int, timeout: float) -> list[dict[str, Any]]:
    events: list[dict[str, Any]] = []
    with urllib.request.urlopen(url + "api/events", timeout=timeout) as r:
        assert r.headers.get_content_type() == "text/event-stream"
        name = ""
        for raw in r:
            line = raw.decode().rstrip("\n")
            if line.startswith("event: "):
                name = line[len("event: ") :]
            elif line.startswith("data: ") and name == "state":
                events.append(json.loads(line[len("data: ") :]))
                if len(events) >= n:
                    break
    return events


def test_viewer_follows_the_bus(
    launcher: Launcher, client: zenoh.Session, root: str, short_recording: Path, watch: Any
) -> None:
    port = free_port()
    status = watch(keys.status(root, "viewer"))
    proc = launcher.start("viewer", "--port", str(port))
    url = f"http://127.0.0.1:{port}/"
    status.wait(lambda s: len(s) >= 1, 10, "viewer status")
    msg = decode_status(status.samples[-1])
    assert msg.service == "viewer" and msg.counters["http_port"] == port

    page = _get(url)
    assert b'<canvas id="ppi"' in page and b"/static/viewer.js" in page
    for name in ("viewer.js", "viewer.css"):  # bundled: nothing fetched from the network
        body = _get(url + "static/" + name)
        assert b"http://" not in body and b"https://" not in body
    assert b"http://" not in page and b"https://" not in page
    with pytest.raises(urllib.error.HTTPError):
        _get(url + "static/../app.py")

    first = _sse_events(url, 1, 10)[0]
    assert first["frame"] is None and first["tracks"] == []
    assert "viewer" in first["services"]

    # another service's status and error show up; a bad status payload is ignored, not fatal
    client.put(keys.status(root, "fusion"), b"not msgpack")
    client.put(
        keys.status(root, "fusion"),
        encode(
            StatusMsg(
                source="fusion/x",
                stamp_ns=1,
                service="fusion",
                instance="x",
                state="running",
                uptime_s=1.0,
                counters={"in": 3, "out": 2},
            )
        ),
    )
    client.put(
        keys.errors(root, "ingest"),
        encode(
            ErrorMsg(
                source="ingest/y",
                stamp_ns=1,
                service="ingest",
                key="k",
                reason="frame 3: bad",
                error_class="InvalidInput",
            )
        ),
    )

    result = feed(client, root, open_recording(short_recording), 8, 0.05)
    last = max(result.tracks)
    want = sorted(t.track_id for t in result.tracks[last])
    state = _wait_state(
        url,
        lambda s: (
            s["frame"] is not None
            and s["frame"]["index"] == last
            and sorted(t["id"] for t in s["tracks"]) == want
        ),
        10,
        f"frame {last} and its tracks",
    )
    frame = state["frame"]
    assert {c["name"] for c in frame["cameras"]} == {"left", "right"}
    assert frame["fusion"]["frame_index"] == last
    statuses = {b["status"] for c in frame["cameras"] for b in c["boxes"]}
    assert statuses <= {"fused", "camera_only", "unmatched"}  # fusion of this frame arrived
    assert frame["radar"]["range_m"] == 500.0
    assert set(state["calibration"]) == {"left", "right"}
    cal = state["calibration"]["left"]["state"]
    assert cal is not None and len(cal["per_interval"]) == 10
    assert state["services"]["fusion"]["counters"]["out"] == 2
    assert state["errors"][0]["reason"] == "frame 3: bad"
    assert "viewer" in state["services"] and state["services"]["viewer"]["alive"]

    radar = _get(url + f"api/radar.png?frame={last}")
    assert radar[:8] == b"\x89PNG\r\n\x1a\n"
    cam = _get(url + f"api/camera/left.png?frame={last}")
    assert cam[:8] == b"\x89PNG\r\n\x1a\n"

    events = _sse_events(url, 1, 10)
    assert events[0]["frame"]["index"] == last

    proc.terminate(timeout=10.0)  # generous for a loaded machine: only a hang fails
    assert proc.popen.returncode == 0, proc.log()
