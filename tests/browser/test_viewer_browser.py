"""Headless Chromium against the live viewer: a real router, the viewer as a process, and real
recorded frames put through the real stages and the codec by a publisher (no mocked bus).

The page is opened before the feed starts; the test waits for the last frame and its tracks to
be drawn, saves a screenshot to ``out/test-artifacts/viewer-browser.png`` and asserts that the
track list in the DOM is what went on the bus and that the canvases are not blank.
"""

from __future__ import annotations

import itertools
import os
import socket
import subprocess
import sys
import threading
import time
import urllib.request
import uuid
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import zenoh
from anytimefusion import bus
from anytimefusion.recording import RecordingWriter, open_recording
from cdp import Browser, find_chromium

from services.viewer.demo_feed import FeedResult, feed

REPO = Path(__file__).resolve().parents[2]
ARTIFACTS = REPO / "out" / "test-artifacts"
N_FRAMES = 6

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(
        find_chromium() is None, reason="chromium not installed (install-chromium.sh)"
    ),
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from anytimefusion import sim

    out = tmp_path_factory.mktemp("rec") / "set1"
    simulation = sim.Simulation(sim.load_preset("set1"))
    with RecordingWriter(
        out,
        simulation.sensors,
        simulation.chart,
        source="sim:set1",
        truth_objects=simulation.objects,
        truth_cameras=simulation.camera_truths,
    ) as writer:
        for frame, truth in itertools.islice(simulation.frames(), N_FRAMES):
            writer.add(frame, truth)
    return out


@pytest.fixture
def stack(tmp_path: Path) -> Iterator[tuple[zenoh.Session, str, str, subprocess.Popen[bytes]]]:
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    port = _free_port()
    root = f"anytimefusion/b{uuid.uuid4().hex[:8]}"
    router = bus.open_router(endpoint)
    log = (tmp_path / "viewer.log").open("wb")
    env = {**os.environ, "AF_ROOT": root, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "services.viewer", "--connect", endpoint, "--port", str(port)],
        cwd=REPO,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    client = zenoh.open(bus.zenoh_config(mode="client", connect=endpoint))
    url = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.monotonic() + 20
        while True:
            assert proc.poll() is None, (tmp_path / "viewer.log").read_text()
            try:
                with urllib.request.urlopen(url + "healthz", timeout=1):
                    break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        yield client, root, url, proc
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        log.close()
        client.close()
        router.close()


def test_viewer_draws_tracks_from_the_bus(
    recording: Path, stack: tuple[zenoh.Session, str, str, subprocess.Popen[bytes]]
) -> None:
    client, root, url, _ = stack
    t0 = time.monotonic()
    with Browser(width=1400, height=1350) as browser:
        browser.goto(url)
        browser.wait_for("document.body && document.body.dataset.connected === 'true'", 15, "SSE")
        result: list[FeedResult] = []
        feeder = threading.Thread(
            target=lambda: result.append(
                feed(client, root, open_recording(recording), N_FRAMES, 0.4)
            )
        )
        feeder.start()
        feeder.join(60)
        assert result, "feed did not finish"
        last = max(result[0].tracks)
        expected = result[0].tracks[last]
        assert expected, "the tracker produced no tracks on the last frame"
        browser.wait_for(
            f"document.body.dataset.frame === '{last}' && "
            f"document.body.dataset.radarFrame === '{last}' && "
            f"document.body.dataset.tracks === '{len(expected)}'",
            20,
            f"frame {last} with {len(expected)} tracks drawn",
        )
        time.sleep(0.3)  # let the camera images of the last frame finish drawing
        shot = browser.screenshot(ARTIFACTS / "viewer-browser.png")
        dom_ids = browser.evaluate(
            "[...document.querySelectorAll('#tracks tbody tr')].map(r => Number(r.dataset.trackId))"
        )
        ppi = browser.evaluate(
            """(() => {
              const c = document.getElementById('ppi');
              const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
              let object = 0, land = 0, lit = 0;
              const colours = new Set();
              for (let i = 0; i < d.length; i += 4) {
                if (d[i] === 255 && d[i+1] === 212 && d[i+2] === 0) object++;
                if (d[i] === 138 && d[i+1] === 106 && d[i+2] === 58) land++;
                if (d[i] + d[i+1] + d[i+2] > 60) lit++;
                if (i % 64 === 0) colours.add((d[i] << 16) | (d[i+1] << 8) | d[i+2]);
              }
              return {object, land, lit, colours: colours.size};
            })()"""
        )
        cams = browser.evaluate(
            """[...document.querySelectorAll('#cameras canvas')].map(c => {
              const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
              const colours = new Set();
              for (let i = 0; i < d.length; i += 400) {
                colours.add((d[i] << 16) | (d[i+1] << 8) | d[i+2]);
              }
              return colours.size;
            })"""
        )
    elapsed = time.monotonic() - t0
    print(f"browser test: {elapsed:.1f} s, screenshot {shot}")

    assert sorted(dom_ids) == sorted(t.track_id for t in expected)
    assert ppi["object"] + ppi["land"] > 50, ppi  # radar returns were drawn
    assert ppi["colours"] >= 4, ppi
    assert len(cams) == 2 and all(n >= 3 for n in cams), cams  # sky, sea and boxes at least

    import cv2

    image = cv2.imread(str(shot))
    assert image is not None and image.shape[0] >= 1000 and image.shape[1] == 1400
    assert float(np.std(image[60:700, 10:670])) > 5.0  # the PPI area is not uniform
