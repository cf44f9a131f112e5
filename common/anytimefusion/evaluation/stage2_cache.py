"""Stage II models learned for the evaluation, cached as JSON and bound to their camera.

A learning pass over a recording (:func:`~anytimefusion.evaluation.pipeline.learn_azimuth_models`)
gives each camera a model and a state. They are kept under the recording's key and the pass's
calibration parameters (the file name says which Stage I: ``buoys-pairs`` or the paper's
``buoys``) together with each camera's fingerprint
(:func:`~anytimefusion.method.calibration.camera_fingerprint`). Every converged model of a pass
with the default parameters is also kept under its fingerprint alone, so that a later recording
of the same camera finds it. A model is only ever handed out for a camera with the same
fingerprint.

Every file name carries the Stage II version (a digest of the calibration code): a changed
Stage II learns again.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from anytimefusion.evaluation.pipeline import Progress, learn_azimuth_models
from anytimefusion.io.recording import open_recording
from anytimefusion.method.calibration import (
    CalibrationParams,
    CalibrationState,
    sensor_fingerprints,
)
from anytimefusion.method.frames import AzimuthModel, SensorConfig


@dataclass(frozen=True)
class Learned:
    """What a learning pass gave one camera (``model`` is ``None`` when it never got one)."""

    fingerprint: str
    state: CalibrationState
    model: AzimuthModel | None
    learned_on: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "fingerprint": self.fingerprint,
            "learned_on": self.learned_on,
            "state": self.state.to_dict(),
            "model": None if self.model is None else _model_to_dict(self.model),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Learned:
        model = None if d["model"] is None else _model_from_dict(d["model"])
        return cls(d["fingerprint"], CalibrationState.from_dict(d["state"]), model, d["learned_on"])


def _model_to_dict(m: AzimuthModel) -> dict[str, Any]:
    return asdict(m) | {"rmse_deg": m.rmse_deg if math.isfinite(m.rmse_deg) else None}


def _model_from_dict(d: dict[str, Any]) -> AzimuthModel:
    rmse = float("nan") if d["rmse_deg"] is None else d["rmse_deg"]
    coeffs = {k: tuple(d[k]) for k in ("coeffs", "v_coeffs")}
    return AzimuthModel(**d | coeffs | {"rmse_deg": rmse})


def recording_key(rec_dir: Path) -> str:
    """A key of a recording: its path and manifest (a regenerated recording is a new key)."""
    manifest = rec_dir / "manifest.json"
    ident = str(rec_dir.resolve()).encode() + manifest.read_bytes()
    ident += f"{manifest.stat().st_mtime_ns}".encode()
    return hashlib.sha256(ident).hexdigest()[:10]


def stage1_label(params: CalibrationParams) -> str:
    """Which Stage I a pass learned from: buoys and radar-camera pairs, or the paper's buoys."""
    return "buoys-pairs" if params.pair_targets else "buoys"


def params_key(params: CalibrationParams) -> str:
    """A key of the calibration parameters."""
    return hashlib.sha256(repr(params).encode()).hexdigest()[:8]


def bind(learned: Mapping[str, Learned], sensors: SensorConfig) -> dict[str, AzimuthModel]:
    """The models of ``learned`` (by camera name) for the cameras of ``sensors`` with the same
    name AND fingerprint; every other camera gets none."""
    fps = sensor_fingerprints(sensors)
    return {
        name: item.model
        for name, item in learned.items()
        if item.model is not None and fps.get(name) == item.fingerprint
    }


class Stage2Cache:
    """Learning passes and converged models under ``root`` for one Stage II ``version``."""

    def __init__(self, root: Path, version: str) -> None:
        self.root = root
        self.version = version

    def _path(self, kind: str, key: str) -> Path:
        return self.root / f"stage2-{kind}-{key}-{self.version}.json"

    def by_fingerprint(self, fingerprint: str) -> Learned | None:
        """A converged model learned (with the default parameters) on a camera with this
        fingerprint, if one was."""
        path = self._path("camera", fingerprint)
        return Learned.from_dict(json.loads(path.read_text())) if path.is_file() else None

    def learn(
        self,
        rec_dir: Path,
        key: str | None = None,
        progress: Progress | None = None,
        params: CalibrationParams | None = None,
    ) -> dict[str, Learned]:
        """The learning pass over ``rec_dir`` with ``params`` (default: ``CalibrationParams()``),
        run once per recording ``key`` and parameters, then cached."""
        p = params or CalibrationParams()
        kind = f"recording-{stage1_label(p)}"
        path = self._path(kind, f"{key or recording_key(rec_dir)}-{params_key(p)}")
        if path.is_file():
            data = json.loads(path.read_text())
            return {k: Learned.from_dict(v) for k, v in data["cameras"].items()}
        rec = open_recording(rec_dir)
        models, states = learn_azimuth_models(rec, params=p, progress=progress)
        fps = sensor_fingerprints(rec.sensors)
        learned = {
            name: Learned(fps[name], state, models.get(name), str(rec_dir))
            for name, state in states.items()
        }
        self.root.mkdir(parents=True, exist_ok=True)
        cameras = {k: v.to_dict() for k, v in learned.items()}
        path.write_text(json.dumps({"recording": str(rec_dir), "cameras": cameras}))
        if p != CalibrationParams():  # only the default pass serves cameras by fingerprint
            return learned
        for item in learned.values():
            if item.model is not None and item.model.converged:
                self._path("camera", item.fingerprint).write_text(json.dumps(item.to_dict()))
        return learned
