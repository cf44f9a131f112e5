"""Calibration events: what one Stage II step did that an operator should hear of.

A step after which a camera's ``CalibrationState.relearns`` is larger than before is a
*relearn*: the monitor (``method.calibration.monitor``) found that the converged model no
longer fits and Stage II learns again, from the model turned by the residuals' offset (the
step added that turn to the constant term of the curve) or, without a turn, from Eq. 2.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from anytimefusion.method.calibration import CalibrationParams, CalibrationState


@dataclass(frozen=True)
class Relearn:
    """A relearn of one camera: ``verdict`` ``shifted`` (a turn of at most
    ``monitor_max_shift_deg``: the camera turned on its mount) or ``does_not_fit``, the turn
    ``offset_deg`` learning starts from (0 when it starts from Eq. 2), the camera's
    ``relearns`` so far and the monitor's ``reason``."""

    verdict: Literal["shifted", "does_not_fit"]
    offset_deg: float
    relearns: int
    reason: str


def relearn_of(
    before: CalibrationState, after: CalibrationState, params: CalibrationParams
) -> Relearn | None:
    """The relearn one step made (``before`` -> ``after``), ``None`` if it made none."""
    if after.relearns <= before.relearns:
        return None
    turned = bool(before.coeffs and after.coeffs)
    offset = after.coeffs[-1] - before.coeffs[-1] if turned else 0.0
    shifted = turned and abs(offset) <= params.monitor_max_shift_deg
    return Relearn(
        "shifted" if shifted else "does_not_fit", float(offset), after.relearns, after.last_check
    )
