"""Frame bundles in: admitted at the subscriber (size, structure, sensors, freshness), then
turned into a :class:`~anytimefusion.method.frames.Frame` by the service thread."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

from anytimefusion.errors import InvalidInput, NotReady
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


@dataclass(frozen=True)
class Bundle:
    """A frame bundle admitted at the subscriber: its decoded message, and its sample (whose
    ``key_expr`` and ``payload`` it reads through, so it stands where the sample stood)."""

    sample: Any
    msg: FrameBundleMsg

    @property
    def key_expr(self) -> Any:
        return self.sample.key_expr

    @property
    def payload(self) -> Any:
        return self.sample.payload


@dataclass
class Freshness:
    """The time checks of a stream of bundles.

    Per source, stamps strictly increase: a stamp that repeats or goes backwards is refused,
    except that ``seq`` 0 after a later ``seq`` starts the source over (its producer
    restarted). The producer's clock — ``received_ns``, the time ingest built the bundle, or
    the stamp when that is unset — must lie within ``max_skew_s`` of this host's clock (``0``:
    not checked). Recordings and the simulator keep their own sensor time in ``stamp_ns``, which
    may be years away; ``received_ns`` is always the wall clock at the producer.
    """

    max_skew_s: float = 10.0
    clock: Callable[[], int] = time.time_ns
    source: str = ""
    stamp_ns: int = -1
    seq: int = -1

    def check(self, msg: FrameBundleMsg) -> None:
        """Raise ``InvalidInput`` if ``msg`` is stale or out of order; else it is the newest."""
        if self.max_skew_s > 0:
            produced = msg.received_ns or msg.stamp_ns
            skew_s = (produced - self.clock()) / 1e9
            if abs(skew_s) > self.max_skew_s:
                field = "received_ns" if msg.received_ns else "stamp_ns"
                raise InvalidInput(
                    f"frame {msg.index}: {field} is {skew_s:+.1f} s from this host's clock "
                    f"(at most ±{self.max_skew_s:g} s, AF_MAX_CLOCK_SKEW_S)"
                )
        restarted = msg.seq == 0 and self.seq > 0
        if msg.source == self.source and msg.stamp_ns <= self.stamp_ns and not restarted:
            what = "repeats" if msg.stamp_ns == self.stamp_ns else "goes backwards"
            raise InvalidInput(
                f"frame {msg.index}: time {what} for {msg.source} "
                f"({msg.stamp_ns} <= {self.stamp_ns})"
            )
        self.source, self.stamp_ns, self.seq = msg.source, msg.stamp_ns, msg.seq


class FrameInput:
    """The frame bundles of one service.

    :meth:`admit` runs on the subscriber's thread (``Service.subscribe_frames``), before a
    bundle takes a slot in the frame channel: it raises ``SchemaError`` for bytes that are not
    a valid bundle (an oversized payload before it is copied), ``InvalidInput`` for a bundle
    that does not fit the sensors (unknown camera, wrong image size) or fails
    :class:`Freshness`. :meth:`frame` runs on the service thread: ``NotReady`` before a sensor
    configuration arrived; otherwise it decodes the images the service reads (with
    ``camera_images`` false not the camera label PNGs, which Stages III and IV read and the
    calibration does not; with ``radar_image`` false not the radar's, which the calibration does
    not read either).
    """

    def __init__(
        self, camera_images: bool = True, radar_image: bool = True, limits: Limits | None = None
    ) -> None:
        self.limits = limits if limits is not None else DEFAULT_LIMITS
        self.sensors: Any = None  # the SensorConfig, once it arrived
        self.freshness = Freshness()
        self.camera_images = camera_images
        self.radar_image = radar_image
        # at the subscriber: structure and PNG headers only; pixels when the frame is used
        self._admit_limits = dataclasses.replace(self.limits, decode_images=False)

    def on_sensors(self, sample: zenoh.Sample) -> SensorConfig:
        msg = decode_sample(sample, SensorConfigMsg, self.limits)
        self.sensors = convert.sensor_config_from_msg(msg)
        return self.sensors

    def admit(self, sample: zenoh.Sample) -> Bundle:
        """Check one sample, cheapest first; the :class:`Bundle` to queue."""
        msg = decode(sample.payload, FrameBundleMsg, self._admit_limits)
        sensors = self.sensors
        if sensors is not None:
            _check_fits(msg, sensors)
        self.freshness.check(msg)
        return Bundle(sample, msg)

    def frame(self, item: Bundle | zenoh.Sample) -> tuple[Frame, FrameBundleMsg]:
        """``(Frame, FrameBundleMsg)`` of an admitted bundle (a sample is admitted first)."""
        bundle = item if isinstance(item, Bundle) else self.admit(item)
        sensors = self.sensors
        if sensors is None:
            raise NotReady("no sensor configuration yet")
        msg = bundle.msg
        _check_fits(msg, sensors)  # the sensors may have arrived after it was admitted
        frame = convert.frame_from_msg(
            msg, self.limits, camera_images=self.camera_images, radar_image=self.radar_image
        )
        return frame, msg


def _check_fits(msg: FrameBundleMsg, sensors: SensorConfig) -> None:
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
