"""Anytime Stage II: does the converged model still fit what the camera sees?

After termination the state is frozen, but a camera can be knocked, re-mounted or swapped, and
a model can be loaded onto the wrong camera. So every later frame's calibration targets are
still compared with the model in use. Every (detection, target) pair of a frame gives a
residual ``r = target - model`` (deg); a detection is *explained* by a turn ``c`` when one of
its residuals lies within the gate Stage II matches with of ``c``. How many detections a
scene lets the model explain varies from water to water (a buoy the camera sees beyond radar
range is never explained), so the test compares explanations with each other, never with a
rate: over some suffix of the last ``monitor_frames`` frames,

* **shifted**: a turn ``0 < |c| <= max_shift_deg`` (what the installer's nominal yaw is
  known to) explains more detections than chance pairings could at the false-alarm rate
  ``false_alarm`` (Poisson, with the chance a detection of a frame with ``m`` targets is
  explained at all being ``m * 2 gate / 360``, over every turn tried), in at least three
  column bins, and at least three times as many as the model as it is — the camera turned on
  its mount (a yaw change shifts every column's azimuth alike). Learning starts again from
  the turned model, which is also what fusion uses meanwhile (if the lens is another as well,
  Stage II's vote drops that start and learning goes on from Eq. 2).

Larger turns are not looked for: another camera's model, or a camera swapped for another, is
refused before Stage II sees it (its fingerprint differs, and its centre lies outside the
nominal field of view: :mod:`.plausibility`), and a search over the whole circle finds
wrong pairings seen frame after frame. Distinct column bins keep one wrong pairing seen frame
after frame (a buoy beyond radar range and its neighbour) from counting as many. Everything
here is a pure function of plain arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy.special import pdtrc

from anytimefusion.method import geometry
from anytimefusion.method.frames import FloatArray

Verdict = Literal["fits", "shifted"]

#: a turn must be seen in this many column bins, and explain this many times the model's
_MIN_BINS = 3


@dataclass(frozen=True)
class Pairs:
    """The (detection, target) pairs of a window of frames: per pair its detection
    ``detection`` (an index into the window's detections) and residual ``resid_deg``; per
    detection its frame ``det_frame``, column bin ``det_bin`` and the number of targets of its
    frame ``det_targets``."""

    detection: npt.NDArray[np.int64]
    resid_deg: FloatArray
    det_frame: npt.NDArray[np.int64]
    det_bin: npt.NDArray[np.int64]
    det_targets: npt.NDArray[np.int64]


@dataclass(frozen=True)
class FitCheck:
    """The monitor's judgement: ``verdict``, the best turn ``offset_deg`` (target minus model)
    and, over the suffix it was judged on, the detections it explains ``support`` (in
    ``bins`` column bins), those the model as it is explains ``explained``, and
    ``detections``."""

    verdict: Verdict
    offset_deg: float
    support: int
    bins: int
    explained: int
    detections: int

    def describe(self, gate_deg: float) -> str:
        what = {
            "fits": "the model fits",
            "shifted": f"residuals shifted by {self.offset_deg:+.2f} deg",
        }[self.verdict]
        return (
            f"{what}: the turn explains {self.support} detections in {self.bins} column bins, "
            f"the model {self.explained}, of {self.detections} (gate {gate_deg:.2f} deg)"
        )


def frame_pairs(
    predicted_deg: npt.ArrayLike, target_deg: npt.ArrayLike
) -> tuple[npt.NDArray[np.int64], FloatArray]:
    """Every (detection, target) pair of one frame: the detection's index and the residual
    (target minus predicted, wrapped to [-180, 180) deg)."""
    pred = np.atleast_1d(np.asarray(predicted_deg, dtype=np.float64))
    tgt = np.atleast_1d(np.asarray(target_deg, dtype=np.float64))
    det = np.repeat(np.arange(pred.size), tgt.size)
    resid = geometry.angle_diff(np.tile(tgt, pred.size), pred[det])
    return det.astype(np.int64), np.asarray(resid, dtype=np.float64)


def explained(pairs: Pairs, centres_deg: npt.ArrayLike, gate_deg: float) -> npt.NDArray[np.bool_]:
    """Per (centre, detection): whether one of the detection's pairs lies within ``gate_deg``
    of the centre. ``(C, D)``."""
    c = np.atleast_1d(np.asarray(centres_deg, dtype=np.float64))
    near = np.abs(geometry.angle_diff(pairs.resid_deg[None, :], c[:, None])) <= gate_deg
    out = np.zeros((c.size, pairs.det_frame.size), dtype=bool)
    rows, cols = np.nonzero(near)
    out[rows, pairs.detection[cols]] = True
    return out


def check_fit(
    pairs: Pairs,
    *,
    gate_deg: float,
    min_shift_deg: float,
    max_shift_deg: float,
    false_alarm: float,
) -> FitCheck:
    """Judge a window (see the module notes). ``gate_deg``: within this of a turn a detection
    is explained by it; ``min_shift_deg``: smaller turns still match and do not count."""
    n_det = int(pairs.det_frame.size)
    size = np.abs(pairs.resid_deg)
    candidates = np.unique(
        np.round(pairs.resid_deg[(size >= min_shift_deg) & (size <= max_shift_deg)], 2)
    )
    if n_det == 0 or candidates.size == 0:
        return FitCheck("fits", 0.0, 0, 0, 0, n_det)
    hit = explained(pairs, np.concatenate([[0.0], candidates]), gate_deg)  # (C, D)
    frames = np.unique(pairs.det_frame)
    n_bins = int(pairs.det_bin.max()) + 1
    best: FitCheck | None = None
    for start in frames[::-1]:  # suffixes, the shortest first: a recent change shows soonest
        in_suffix = pairs.det_frame >= start
        counts = hit[:, in_suffix].sum(axis=1)
        bins = np.zeros((hit.shape[0], n_bins), dtype=bool)
        rows, cols = np.nonzero(hit[:, in_suffix])
        bins[rows, pairs.det_bin[in_suffix][cols]] = True
        n_bins_hit = bins.sum(axis=1)
        # chance support of one turn, and how many distinct turns were tried
        chance = float(np.sum(np.minimum(pairs.det_targets[in_suffix] * 2 * gate_deg / 360, 1)))
        tried = max_shift_deg / gate_deg
        # P(X >= count) for X ~ Poisson(chance), over every turn tried
        significant = tried * pdtrc(counts[1:] - 1, chance) < false_alarm
        ok = (n_bins_hit[1:] >= _MIN_BINS) & significant & (counts[1:] >= _MIN_BINS * counts[0])
        if ok.any():
            c = int(np.argmax(np.where(ok, counts[1:], -1)))
            resid = pairs.resid_deg[in_suffix[pairs.detection]]
            close = np.abs(geometry.angle_diff(resid, candidates[c])) <= gate_deg
            turn = float(np.median(resid[close]))
            return FitCheck(
                "shifted",
                turn,
                int(counts[1 + c]),
                int(n_bins_hit[1 + c]),
                int(counts[0]),
                int(in_suffix.sum()),
            )
        best = FitCheck("fits", 0.0, 0, 0, int(counts[0]), int(in_suffix.sum()))
    assert best is not None
    return best
