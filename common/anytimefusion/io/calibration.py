"""Which calibration on the bus or in the store a consumer may use.

A calibration message (``AzimuthModelMsg``, ``IpmParamsMsg``, ``CalibStateMsg``) is used for a
camera only when its fingerprint is the camera's (``method.calibration.camera_fingerprint``),
it passes ``method.calibration.plausibility`` for that camera, and its version follows the one
in use. :func:`check_calibration` runs the fingerprint-free checks (the store also runs them on
values for a camera it does not know); :class:`CalibrationBook` holds what a service uses: per
camera and kind, the last accepted message. A rejected message leaves the one in use in place.
"""

from __future__ import annotations

from typing import Any

from anytimefusion.errors import InvalidInput
from anytimefusion.io.messages import convert
from anytimefusion.io.messages.models import AzimuthModelMsg, CalibStateMsg, IpmParamsMsg
from anytimefusion.method import ipm
from anytimefusion.method.calibration import sensor_fingerprints
from anytimefusion.method.calibration.plausibility import (
    check_attitude,
    check_azimuth_model,
    version_follows,
)
from anytimefusion.method.frames import CameraConfig, SensorConfig

CalibMsg = AzimuthModelMsg | IpmParamsMsg | CalibStateMsg

#: the key kind (``keys.parse_calib``) of each calibration message
KIND: dict[type[Any], str] = {
    AzimuthModelMsg: "azimuth",
    IpmParamsMsg: "ipm",
    CalibStateMsg: "state",
}


def check_calibration(msg: CalibMsg, camera: CameraConfig | None) -> None:
    """Raise ``InvalidInput`` when ``msg`` cannot be a calibration of ``camera`` (``None``: a
    camera not known here, only the checks that need no configuration). The fingerprint is
    not compared here: :meth:`CalibrationBook.offer` does that."""
    if isinstance(msg, AzimuthModelMsg):
        intr = camera.intrinsics if camera is not None else None
        check_azimuth_model(
            msg.coeffs,
            msg.v_coeffs,
            msg.width,
            msg.height,
            camera_width=intr.width if intr is not None else None,
            camera_height=intr.height if intr is not None else None,
            hfov_deg=camera.hfov_deg if camera is not None else None,
            nominal_yaw_deg=camera.nominal_yaw_deg if camera is not None else None,
        )
    elif isinstance(msg, IpmParamsMsg) and camera is not None:
        lower, upper = ipm.full_bounds(camera, ipm.IpmParamsConfig())
        check_attitude(msg.roll_deg, msg.pitch_deg, msg.yaw_deg, lower.tolist(), upper.tolist())


class CalibrationBook:
    """The calibration one service uses: per camera and kind, the last accepted message.

    Messages that arrive before the sensor configuration wait (the newest per camera and
    kind) and are offered when it comes; a camera whose fingerprint changes loses what it had.
    ``rejected`` counts the rejections and ``last_reason`` keeps the last one.
    """

    def __init__(self) -> None:
        self.sensors: SensorConfig | None = None
        self.fingerprint: dict[str, str] = {}
        self.accepted: dict[tuple[str, str], CalibMsg] = {}
        self.pending: dict[tuple[str, str], CalibMsg] = {}
        self.rejected = 0
        self.last_reason = ""
        #: the core value of each accepted azimuth model / attitude (converted once)
        self.azimuth: dict[str, Any] = {}
        self.ipm: dict[str, Any] = {}

    def set_sensors(self, sensors: SensorConfig) -> tuple[list[str], list[InvalidInput]]:
        """Take a (new) sensor configuration. Returns the cameras whose fingerprint is new
        (what they had is dropped: fetch their calibration again) and the rejections of the
        messages that waited for it."""
        self.sensors = sensors
        new = sensor_fingerprints(sensors)
        changed = [cam for cam, fp in new.items() if self.fingerprint.get(cam) != fp]
        for key in [k for k in self.accepted if k[1] not in new or k[1] in changed]:
            self._drop(key)
        self.fingerprint = new
        waiting, self.pending = self.pending, {}
        errors = []
        for msg in waiting.values():
            try:
                self.offer(msg)
            except InvalidInput as exc:
                errors.append(exc)
        return changed, errors

    def _drop(self, key: tuple[str, str]) -> None:
        del self.accepted[key]
        {"azimuth": self.azimuth, "ipm": self.ipm}.get(key[0], {}).pop(key[1], None)

    def offer(self, msg: CalibMsg) -> bool:
        """Use ``msg`` if it may be: ``True`` when it is now in use, ``False`` when it waits
        for the sensors or is a late copy of one no newer than the one in use; raises
        ``InvalidInput`` (the reason) when it is for another camera, implausible, or out of
        version order — the one in use stays."""
        key = (KIND[type(msg)], msg.camera)
        if self.sensors is None:
            held = self.pending.get(key)
            if held is None or msg.version >= held.version:
                self.pending[key] = msg
            return False
        try:
            return self._accept(key, msg)
        except InvalidInput as exc:
            self.rejected += 1
            self.last_reason = f"{key[0]} of {msg.camera}: {exc}"
            raise InvalidInput(self.last_reason) from exc

    def _accept(self, key: tuple[str, str], msg: CalibMsg) -> bool:
        assert self.sensors is not None
        expected = self.fingerprint.get(msg.camera)
        if expected is None:
            raise InvalidInput("no such camera in the sensor configuration")
        if msg.fingerprint != expected:
            raise InvalidInput(
                f"learned on camera fingerprint {msg.fingerprint}, this camera's is {expected}"
            )
        held = self.accepted.get(key)
        last = (held.version, held.stamp_ns) if held is not None else None
        if not version_follows(msg.version, msg.stamp_ns, last):
            return False
        check_calibration(msg, self.sensors.camera(msg.camera))
        self.accepted[key] = msg
        if isinstance(msg, AzimuthModelMsg):
            self.azimuth[msg.camera] = convert.azimuth_model_from_msg(msg)
        elif isinstance(msg, IpmParamsMsg):
            self.ipm[msg.camera] = convert.ipm_params_from_msg(msg)
        return True

    def versions(self) -> dict[str, int]:
        """``v_<kind>_<camera>``: the version in use of each (what lockstep compares)."""
        return {f"v_{kind}_{cam}": msg.version for (kind, cam), msg in self.accepted.items()}
