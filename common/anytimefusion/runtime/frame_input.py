"""Frame bundles in: decode, check against the sensor configuration, keep time order."""

from __future__ import annotations

import dataclasses
from typing import Any

import zenoh

from anytimefusion.errors import InvalidInput
from anytimefusion.io.messages import (
    DEFAULT_LIMITS,
    FrameBundleMsg,
    Limits,
    SensorConfigMsg,
    convert,
    decode,
)
from anytimefusion.method.frames import Frame, SensorConfig
from anytimefusion.runtime.pubsub import decode_sample
from anytimefusion.runtime.service import NotReady


class FrameInput:
    """The frame bundles of one service.

    :meth:`frame` raises ``NotReady`` before a sensor configuration arrived, ``SchemaError``
    for bytes that are not a valid bundle, and ``InvalidInput`` for a bundle that does not fit
    the sensors (unknown camera, wrong image size) or whose time goes backwards. With
    ``camera_images`` false the camera label PNGs are not decoded (only Stage III reads them),
    with ``radar_image`` false the radar label PNG (the calibration reads only the objects).
    """

    def __init__(
        self, camera_images: bool = True, radar_image: bool = True, limits: Limits | None = None
    ) -> None:
        self.limits = limits if limits is not None else DEFAULT_LIMITS
        self.sensors: Any = None  # the SensorConfig, once it arrived
        self.last_stamp_ns = -1
        self.last_source = ""
        self.camera_images = camera_images
        self.radar_image = radar_image
        every = camera_images and radar_image
        self._bundle_limits = (
            self.limits if every else dataclasses.replace(self.limits, decode_images=False)
        )

    def on_sensors(self, sample: zenoh.Sample) -> SensorConfig:
        msg = decode_sample(sample, SensorConfigMsg, self.limits)
        self.sensors = convert.sensor_config_from_msg(msg)
        return self.sensors

    def frame(self, sample: zenoh.Sample) -> tuple[Frame, FrameBundleMsg]:
        """``(Frame, FrameBundleMsg)`` of one sample, which must be later than the last one
        of its source."""
        sensors = self.sensors
        if sensors is None:
            raise NotReady("no sensor configuration yet")
        # the images wanted are decoded by frame_from_msg
        msg = decode(sample.payload.to_bytes(), FrameBundleMsg, self._bundle_limits)
        radar = sensors.radar
        shape = (msg.radar.image.height, msg.radar.image.width)
        if shape != (radar.n_azimuth, radar.n_range):
            raise InvalidInput(
                f"frame {msg.index}: radar image {shape[0]}x{shape[1]} is not "
                f"{radar.n_azimuth}x{radar.n_range}"
            )
        names = {c.name: c for c in sensors.cameras}
        for cam in msg.cameras:
            if cam.camera not in names:
                raise InvalidInput(f"frame {msg.index}: unknown camera {cam.camera!r}")
            intr = names[cam.camera].intrinsics
            if (cam.image.width, cam.image.height) != (intr.width, intr.height):
                raise InvalidInput(
                    f"frame {msg.index}: camera {cam.camera} image {cam.image.width}x"
                    f"{cam.image.height} is not {intr.width}x{intr.height}"
                )
        if msg.source == self.last_source and msg.stamp_ns <= self.last_stamp_ns:
            raise InvalidInput(
                f"frame {msg.index}: time going backwards ({msg.stamp_ns} <= {self.last_stamp_ns})"
            )
        frame = convert.frame_from_msg(
            msg, camera_images=self.camera_images, radar_image=self.radar_image
        )
        self.last_stamp_ns, self.last_source = msg.stamp_ns, msg.source
        return frame, msg
