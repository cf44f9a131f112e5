"""Headless Chromium against the viewer on the real pipeline: ``anytimefusion up`` (embedded
router, store, calibration, IPM, fusion, ingest replaying a recording) with the viewer as one
more process. The test listens to ``<root>/tracks`` itself, waits until the page has drawn the
last frame, and checks the DOM track list against the last tracks message on the bus."""

from __future__ import annotations

import sys
import threading
import time
import uuid
from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.messages import FusedObjectsMsg, TracksMsg, decode, keys
from anytimefusion.runtime.procinfo import free_port
from anytimefusion.runtime.session import zenoh_config
from browser_cdp import Browser
from browser_harness import ARTIFACTS, N_FRAMES, Proc, start_viewer
from browser_page_checks import check_page, wait_for_frame

pytestmark = pytest.mark.integration


def _logs(tmp_path: Path, up: Proc) -> str:
    out = [f"up:\n{up.log()[-2000:]}"]
    for log in sorted((tmp_path / "data" / "logs").glob("*.log")):
        out.append(f"{log.name}:\n{log.read_text(errors='replace')[-1500:]}")
    return "\n".join(out)


def test_viewer_on_the_running_pipeline(
    recording: Path, tmp_path: Path, stopper: list[Proc]
) -> None:
    t0 = time.monotonic()
    port = free_port()
    listen, vessel = f"tcp/127.0.0.1:{port}", f"b{uuid.uuid4().hex[:8]}"
    root = keys.root(vessel)
    up = Proc(
        [
            sys.executable, "-m", "anytimefusion", "up", "--recording", str(recording),
            "--listen", listen, "--data-dir", str(tmp_path / "data"), "--vessel", vessel,
            "--speed", "max", "--quiet",
        ],
        {},
        tmp_path / "up.log",
    )  # fmt: skip
    stopper.append(up)
    client = zenoh.open(zenoh_config(mode="client", connect=listen))
    seen_lock = threading.Lock()
    last: dict[str, object] = {}

    def on_tracks(sample: zenoh.Sample) -> None:
        with seen_lock:
            last["tracks"] = decode(sample.payload.to_bytes(), TracksMsg)

    def on_fused(sample: zenoh.Sample) -> None:
        with seen_lock:
            last["fused"] = decode(sample.payload.to_bytes(), FusedObjectsMsg)

    subs = [
        client.declare_subscriber(keys.tracks(root), on_tracks),
        client.declare_subscriber(keys.fusion_objects(root), on_fused),
    ]
    try:
        viewer, url = start_viewer(listen, {"AF_VESSEL": vessel}, tmp_path / "viewer.log")
        stopper.append(viewer)
        with Browser(width=1400, height=1350) as browser:
            browser.goto(url)
            browser.wait_for("document.body && document.body.dataset.connected === 'true'", 15)
            # done: `up --speed max` replays in lockstep, so every frame is fused in order; the
            # last frame's objects and the tracks of the same scan are what the page must show
            deadline = time.monotonic() + 90
            while True:
                assert up.popen.poll() is None, up.log()[-3000:]
                with seen_lock:
                    fused, tracks = last.get("fused"), last.get("tracks")
                if (
                    isinstance(fused, FusedObjectsMsg)
                    and isinstance(tracks, TracksMsg)
                    and fused.frame_index == N_FRAMES - 1
                    and tracks.stamp_ns == fused.stamp_ns
                ):
                    break
                assert time.monotonic() < deadline, _logs(tmp_path, up)
                time.sleep(0.1)
            wait_for_frame(browser, fused.frame_index, len(tracks.tracks), 20)
            time.sleep(0.3)
            seen = check_page(browser, ARTIFACTS / "viewer-browser-up.png", 2)
            services = browser.evaluate(
                "[...document.querySelectorAll('#services tbody tr')].map(r => r.dataset.service)"
            )
        assert sorted(seen["track_ids"]) == sorted(t.track_id for t in tracks.tracks)
        assert {"calibration", "fusion", "ingest", "ipm", "store", "viewer"} <= set(services)
    finally:
        for s in subs:
            s.undeclare()
        client.close()
    print(f"browser test (pipeline): {time.monotonic() - t0:.1f} s, {seen['screenshot']}")
