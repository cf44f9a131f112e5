"""Baseline tracker built from Stone Soup's standard parts, on the same detections as ours.

As Stone Soup's tutorials compose one: two 1-D constant-velocity transition models, a linear
Gaussian position measurement model, Kalman predictor and updater, a Mahalanobis distance
hypothesiser with a missed-detection distance (the gate), global nearest neighbour with 2-D
assignment, an M-of-N-style ``MultiMeasurementInitiator`` (a holding track becomes a track after
``confirm_m`` updates and is dropped after ``confirm_n - confirm_m + 1`` scans without one), and
a deleter after ``delete_after_misses`` scans without an update. Radar and fused objects are its
detections (Stone Soup's linear updater has no bearing-only model here, so camera-only objects
are left out), each with the same converted polar covariance our tracker uses, or
(``polar_covariance=False``) one fixed Cartesian sigma, as the tutorials' ``LinearGaussian``.

A cross-check of our tracker: the same scenario gives comparable GOSPA and position error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

import numpy as np

from anytimefusion.method.frames import FloatArray, FusedObject, NavSample
from anytimefusion.method.tracking import kalman

_SS_STATE = (0, 2)  # Stone Soup orders the state (x, vx, y, vy)


@dataclass(frozen=True)
class BaselineParams:
    """Settings of the Stone Soup baseline (same meaning as in ``TrackerParams``)."""

    accel_psd_m2ps3: float = 0.05
    radar_range_sigma_m: float = 7.5
    radar_azimuth_sigma_deg: float = 0.9
    camera_azimuth_sigma_deg: float = 0.5
    gate_d2: float = 13.8
    confirm_m: int = 3
    confirm_n: int = 4
    delete_after_misses: int = 5
    initial_speed_sigma_mps: float = 5.0
    polar_covariance: bool = True


@dataclass(frozen=True)
class BaselineTrack:
    """A confirmed baseline track right after a scan: map position and velocity."""

    track_id: int
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float


class StoneSoupTracker:
    """A Stone Soup GNN tracker fed one scan at a time (imperative; holds Stone Soup objects)."""

    def __init__(self, params: BaselineParams | None = None) -> None:
        from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
        from stonesoup.deleter.time import UpdateTimeStepsDeleter
        from stonesoup.hypothesiser.distance import DistanceHypothesiser
        from stonesoup.initiator.simple import MultiMeasurementInitiator
        from stonesoup.measures import Mahalanobis
        from stonesoup.models.measurement.linear import LinearGaussian
        from stonesoup.models.transition.linear import (
            CombinedLinearGaussianTransitionModel,
            ConstantVelocity,
        )
        from stonesoup.predictor.kalman import KalmanPredictor
        from stonesoup.types.state import GaussianState
        from stonesoup.updater.kalman import KalmanUpdater

        self.params = p = params or BaselineParams()
        self._linear_gaussian = LinearGaussian
        transition = CombinedLinearGaussianTransitionModel(
            [ConstantVelocity(p.accel_psd_m2ps3), ConstantVelocity(p.accel_psd_m2ps3)]
        )
        var = p.radar_range_sigma_m**2
        self.measurement_model = LinearGaussian(
            ndim_state=4, mapping=_SS_STATE, noise_covar=np.diag([var, var])
        )
        predictor = KalmanPredictor(transition)
        updater = KalmanUpdater(self.measurement_model)
        hypothesiser = DistanceHypothesiser(
            predictor, updater, measure=Mahalanobis(), missed_distance=float(np.sqrt(p.gate_d2))
        )
        self.associator = GNNWith2DAssignment(hypothesiser)
        self.updater = updater
        self.deleter = UpdateTimeStepsDeleter(time_steps_since_update=p.delete_after_misses)
        sv2 = p.initial_speed_sigma_mps**2
        self.initiator = MultiMeasurementInitiator(
            prior_state=GaussianState(np.zeros((4, 1)), np.diag([0.0, sv2, 0.0, sv2])),
            measurement_model=self.measurement_model,
            deleter=UpdateTimeStepsDeleter(time_steps_since_update=p.confirm_n - p.confirm_m + 1),
            data_associator=GNNWith2DAssignment(hypothesiser),
            updater=updater,
            min_points=p.confirm_m,
        )
        self.tracks: set[Any] = set()
        self._ids: dict[str, int] = {}

    def _detections(
        self, detections: Sequence[FusedObject], nav: NavSample, when: datetime
    ) -> set[Any]:
        from stonesoup.types.detection import Detection

        pos = [d for d in detections if d.kind != "camera_only"]
        if not pos:
            return set()
        xy = np.array([[d.x_m, d.y_m] for d in pos])
        dx, dy = xy[:, 0] - nav.x_m, xy[:, 1] - nav.y_m
        p = self.params
        if p.polar_covariance:
            sb = np.array(
                [
                    p.radar_azimuth_sigma_deg
                    if d.kind == "radar_only"
                    else p.camera_azimuth_sigma_deg
                    for d in pos
                ]
            )
            covs = kalman.converted_covariance(
                np.hypot(dx, dy),
                np.arctan2(dx, dy),
                np.full(len(pos), p.radar_range_sigma_m),
                np.radians(np.minimum(sb, p.radar_azimuth_sigma_deg)),
            )
        else:
            covs = np.broadcast_to(self.measurement_model.covar(), (len(pos), 2, 2))
        out = set()
        for k in range(len(pos)):
            model = self._linear_gaussian(ndim_state=4, mapping=_SS_STATE, noise_covar=covs[k])
            out.add(Detection(xy[k].reshape(2, 1), timestamp=when, measurement_model=model))
        return out

    def step(
        self, detections: Sequence[FusedObject], nav: NavSample, stamp_ns: int
    ) -> tuple[BaselineTrack, ...]:
        """Process one scan; the confirmed tracks with their current estimates."""
        when = datetime.fromtimestamp(stamp_ns * 1e-9, tz=UTC).replace(tzinfo=None)
        dets = self._detections(detections, nav, when)
        hypotheses = self.associator.associate(self.tracks, dets, when)
        used = set()
        for track, hyp in hypotheses.items():
            if hyp:
                track.append(self.updater.update(hyp))
                used.add(hyp.measurement)
            else:
                track.append(hyp.prediction)
        self.tracks -= self.deleter.delete_tracks(self.tracks)
        self.tracks |= self.initiator.initiate(dets - used, when)
        out = []
        for track in self.tracks:
            key = str(track.id)
            if key not in self._ids:
                self._ids[key] = len(self._ids) + 1
            sv: FloatArray = np.asarray(track.state_vector, dtype=np.float64).ravel()
            out.append(BaselineTrack(self._ids[key], sv[0], sv[2], sv[1], sv[3]))
        return tuple(sorted(out, key=lambda t: t.track_id))
