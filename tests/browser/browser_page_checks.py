"""What the browser tests read off the viewer page once it has drawn a frame."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from browser_cdp import Browser

PPI_PIXELS = """(() => {
  const c = document.getElementById('ppi');
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let object = 0, land = 0;
  const colours = new Set();
  for (let i = 0; i < d.length; i += 4) {
    if (d[i] === 255 && d[i+1] === 212 && d[i+2] === 0) object++;
    if (d[i] === 138 && d[i+1] === 106 && d[i+2] === 58) land++;
    if (i % 64 === 0) colours.add((d[i] << 16) | (d[i+1] << 8) | d[i+2]);
  }
  return {object, land, colours: colours.size};
})()"""

CAMERA_COLOURS = """[...document.querySelectorAll('#cameras canvas')].map(c => {
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  const colours = new Set();
  for (let i = 0; i < d.length; i += 400) {
    colours.add((d[i] << 16) | (d[i+1] << 8) | d[i+2]);
  }
  return colours.size;
})"""

TRACK_IDS = "[...document.querySelectorAll('#tracks tbody tr')].map(r => Number(r.dataset.trackId))"


def wait_for_frame(browser: Browser, index: int, n_tracks: int, timeout: float) -> None:
    browser.wait_for(
        f"document.body.dataset.frame === '{index}' && "
        f"document.body.dataset.radarFrame === '{index}' && "
        f"document.body.dataset.tracks === '{n_tracks}'",
        timeout,
        f"frame {index} with {n_tracks} tracks drawn",
    )


def check_page(browser: Browser, shot_path: Path, n_cameras: int) -> dict[str, Any]:
    """Screenshot, then the drawn state: track ids in the DOM, PPI and camera pixels. Asserts
    the canvases are not blank; returns what it read."""
    shot = browser.screenshot(shot_path)
    ids = browser.evaluate(TRACK_IDS)
    ppi = browser.evaluate(PPI_PIXELS)
    cams = browser.evaluate(CAMERA_COLOURS)
    assert ppi["object"] + ppi["land"] > 50, ppi  # radar returns were drawn
    assert ppi["colours"] >= 4, ppi
    assert len(cams) == n_cameras and all(n >= 3 for n in cams), cams  # sky, sea, boxes
    import cv2

    image = cv2.imread(str(shot))
    assert image is not None and image.shape[0] >= 1000 and image.shape[1] == 1400
    assert float(np.std(image[60:700, 10:670])) > 5.0  # the PPI area is not uniform
    return {"track_ids": ids, "ppi": ppi, "cameras": cams, "screenshot": shot}
