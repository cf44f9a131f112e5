"""Headless Chromium against the live viewer: a real router, the viewer as a process, and real
recorded frames put through the real stages and the codec by a publisher (no mocked bus).

The page is opened before the feed starts; the test waits for the last frame and its tracks to
be drawn, saves a screenshot to ``out/test-artifacts/viewer-browser.png`` and asserts that the
track list in the DOM is what went on the bus and that the canvases are not blank.
"""

from __future__ import annotations

import threading
import time
import uuid
from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.recording import open_recording
from anytimefusion.runtime.procinfo import free_port
from anytimefusion.runtime.session import open_router, zenoh_config
from browser_cdp import Browser
from browser_harness import ARTIFACTS, Proc, start_viewer
from browser_page_checks import check_page, wait_for_frame

from tests.integration.viewer_feed import FeedResult, feed

pytestmark = pytest.mark.integration


def test_viewer_draws_tracks_from_the_bus(
    recording: Path, tmp_path: Path, stopper: list[Proc]
) -> None:
    t0 = time.monotonic()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    root = f"anytimefusion/b{uuid.uuid4().hex[:8]}"
    router = open_router(endpoint)
    client = zenoh.open(zenoh_config(mode="client", connect=endpoint))
    try:
        viewer, url = start_viewer(endpoint, {"AF_ROOT": root}, tmp_path / "viewer.log")
        stopper.append(viewer)
        with Browser(width=1400, height=1350) as browser:
            browser.goto(url)
            browser.wait_for("document.body && document.body.dataset.connected === 'true'", 15)
            result: list[FeedResult] = []
            feeder = threading.Thread(
                target=lambda: result.append(
                    feed(client, root, open_recording(recording), None, 0.4)
                )
            )
            feeder.start()
            feeder.join(60)
            assert result, "feed did not finish"
            last = max(result[0].tracks)
            expected = result[0].tracks[last]
            assert expected, "the tracker produced no tracks on the last frame"
            wait_for_frame(browser, last, len(expected), 20)
            time.sleep(0.3)  # let the camera images of the last frame finish drawing
            seen = check_page(browser, ARTIFACTS / "viewer-browser.png", 2)
        assert sorted(seen["track_ids"]) == sorted(t.track_id for t in expected)
    finally:
        client.close()
        router.close()
    print(f"browser test (feed): {time.monotonic() - t0:.1f} s, {seen['screenshot']}")
