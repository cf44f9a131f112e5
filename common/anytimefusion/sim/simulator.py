"""The scenario simulator: scenario + seed -> frames with full ground truth.

``Simulation(scenario, seed)`` builds what the algorithm is told (``sensors``, ``chart``) and
what is true (``objects``, ``camera_truths``); ``frames()`` yields ``(Frame, FrameTruth)`` one
radar scan at a time. Deterministic: the same scenario and seed give the same bytes.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from anytimefusion.io.truth import (
    CameraObjectTruth,
    CameraTruth,
    FrameTruth,
    ObjectState,
    OwnshipTruth,
    PhysicalObject,
)
from anytimefusion.method import geometry
from anytimefusion.method.frames import (
    CameraClass,
    CameraConfig,
    CameraFrame,
    Chart,
    ChartBuoy,
    Frame,
    NavSample,
    RadarConfig,
    RadarFrame,
    SensorConfig,
)
from anytimefusion.sim import world
from anytimefusion.sim.camera import CameraRenderer, Prism
from anytimefusion.sim.lens import intrinsics_from_lens
from anytimefusion.sim.radar import LAND_ID, RadarRenderer, Solid
from anytimefusion.sim.scenario import Scenario

RCS_LAND = 1.0
RCS_SHIP = 1.6
RCS_BUOY = 0.8
NO_RANGE = -1.0  # CameraObjectTruth.range_m of a false detection


def build_sensors(scen: Scenario) -> SensorConfig:
    """What the algorithm is told: nominal intrinsics, nominal yaw, nominal field of view."""
    cams = []
    for c in scen.vessel.cameras:
        cams.append(
            CameraConfig(
                name=c.name,
                intrinsics=intrinsics_from_lens(c.nominal_lens, c.width, c.height),
                position_m=c.position_m,
                nominal_yaw_deg=c.nominal_yaw_deg,
                hfov_deg=c.nominal_lens.hfov_deg,
            )
        )
    r = scen.vessel.radar
    radar = RadarConfig(
        range_m=r.range_m,
        n_azimuth=r.n_azimuth,
        n_range=r.n_range,
        beamwidth_deg=r.beamwidth_deg,
        scan_period_s=r.scan_period_s,
    )
    return SensorConfig(
        vessel=scen.vessel.name,
        cameras=tuple(cams),
        radar=radar,
        ref_lat_deg=scen.vessel.ref_lat_deg,
        ref_lon_deg=scen.vessel.ref_lon_deg,
    )


class Simulation:
    """A scenario ready to run (see module doc)."""

    def __init__(self, scen: Scenario, seed: int | None = None) -> None:
        self.scen = scen
        self.seed = scen.seed if seed is None else int(seed)
        streams = np.random.SeedSequence(self.seed).spawn(5)
        self._rng_chart = np.random.default_rng(streams[0])
        self._rng_nav = np.random.default_rng(streams[1])
        self._rng_radar = np.random.default_rng(streams[2])
        self._rng_cam = np.random.default_rng(streams[3])
        rng_misc = np.random.default_rng(streams[4])
        self.sensors = build_sensors(scen)
        self.wave_phases = rng_misc.uniform(0, 2 * np.pi, 4)
        self.buoy_phases = rng_misc.uniform(0, 2 * np.pi, len(scen.world.buoys))
        # physical objects: buoys then ships; source id in the renderers = object_id + 1
        objs: list[PhysicalObject] = []
        for b in scen.world.buoys:
            objs.append(
                PhysicalObject(
                    len(objs) + 1, "buoy", b.diameter_m, b.diameter_m, b.height_m, False, True
                )
            )
        for s in scen.world.ships:
            objs.append(
                PhysicalObject(
                    len(objs) + 1,
                    "ship",
                    s.length_m,
                    s.beam_m,
                    s.height_m,
                    s.speed_mps > 0,
                    s.length_m < world.SMALL_LENGTH_M,
                )
            )
        self.objects = tuple(objs)
        self.chart = self._chart()
        self.camera_truths = tuple(
            CameraTruth(
                name=c.name,
                intrinsics=intrinsics_from_lens(c.true_lens, c.width, c.height),
                roll_deg=c.true_roll_deg,
                pitch_deg=c.true_pitch_deg,
                yaw_deg=c.true_yaw_deg,
            )
            for c in scen.vessel.cameras
        )
        self._cameras = [
            CameraRenderer(c.name, t.intrinsics, c.position_m, t.roll_deg, t.pitch_deg, t.yaw_deg)
            for c, t in zip(scen.vessel.cameras, self.camera_truths, strict=True)
        ]
        self._radar = RadarRenderer(scen.vessel.radar, self.sensors.radar)
        self._nav = world.NavNoise(scen, self._rng_nav)

    def _chart(self) -> Chart:
        w = self.scen.world
        buoys = []
        for b in w.buoys:
            if b.chart_error_m is not None:
                dx, dy = b.chart_error_m
            else:
                dx, dy = self._rng_chart.normal(0.0, w.chart_error_sigma_m, 2)
            buoys.append(ChartBuoy(b.buoy_id, b.x_m + float(dx), b.y_m + float(dy)))
        land = tuple(np.asarray(lnd.polygon_m, dtype=np.float64) for lnd in w.land)
        return Chart(buoys=tuple(buoys), land_polygons_map=land)

    def __len__(self) -> int:
        return self.scen.frames

    def frames(self) -> Iterator[tuple[Frame, FrameTruth]]:
        for i in range(self.scen.frames):
            yield self._frame(i)

    def _frame(self, i: int) -> tuple[Frame, FrameTruth]:
        scen = self.scen
        t = i * scen.frame_period_s
        stamp = scen.start_ns + int(round(t * 1e9))
        own = world.ownship_pose(scen, t)
        roll, pitch = world.attitude(scen, t, self.wave_phases)
        err = self._nav.step()
        nav = NavSample(
            stamp_ns=stamp,
            x_m=own.x_m + float(err[0]),
            y_m=own.y_m + float(err[1]),
            heading_deg=float(geometry.wrap_360(own.heading_deg + err[2])),
            sog_mps=max(0.0, own.speed_mps + float(self._rng_nav.normal(0, 0.05))),
            cog_deg=float(geometry.wrap_360(own.heading_deg + self._rng_nav.normal(0, 1.0))),
        )
        # world state, in the map frame and the (level) vessel frame
        states: list[ObjectState] = []
        solids: list[Solid] = []
        prisms: list[Prism] = []
        for lnd in scen.world.land:
            poly = np.asarray(lnd.polygon_m, dtype=np.float64)
            f, s = geometry.map_to_vessel(poly[:, 0], poly[:, 1], own.x_m, own.y_m, own.heading_deg)
            outline = np.column_stack([f, s])
            solids.append(Solid(LAND_ID, outline, lnd.height_m, RCS_LAND))
            prisms.append(Prism(LAND_ID, outline, lnd.height_m, int(CameraClass.LAND)))
        # physical objects, buoys then ships: footprint, pose, height, rcs, small, camera class
        placed = []
        for k, b in enumerate(scen.world.buoys):
            bx, by = world.buoy_position(b, t, float(self.buoy_phases[k]))
            states.append(ObjectState(k + 1, bx, by, 0.0, 0.0))
            footprint = world.buoy_footprint(b.diameter_m)
            placed.append((footprint, bx, by, 0.0, b.height_m, RCS_BUOY, True, CameraClass.BUOY))
        for sh in scen.world.ships:
            pose = world.ship_pose(sh, t)
            x, y, heading = pose.x_m, pose.y_m, pose.heading_deg
            states.append(ObjectState(len(states) + 1, x, y, heading, pose.speed_mps))
            small = sh.length_m < world.SMALL_LENGTH_M
            rcs = RCS_SHIP * (0.6 if small else 1.0)
            footprint = world.ship_footprint(sh.length_m, sh.beam_m)
            placed.append((footprint, x, y, heading, sh.height_m, rcs, small, CameraClass.SHIP))
        centres: dict[int, tuple[float, float]] = {}
        # source id in the renderers: object id + 1
        for sid, (local, x, y, heading, height, rcs, small, cls) in enumerate(placed, start=2):
            poly = world.footprint_to_map(local, x, y, heading)
            f, s = geometry.map_to_vessel(poly[:, 0], poly[:, 1], own.x_m, own.y_m, own.heading_deg)
            outline = np.column_stack([f, s])
            solids.append(Solid(sid, outline, height, rcs, small))
            prisms.append(Prism(sid, outline, height, int(cls)))
            cf, cs = geometry.map_to_vessel(x, y, own.x_m, own.y_m, own.heading_deg)
            rng_m, az_deg = geometry.vessel_to_polar(cf, cs)
            centres[sid] = (float(rng_m), float(az_deg))
        # radar
        scan = self._radar.render(
            solids, scen.world.clutter_level, scen.vessel.radar_seg, self._rng_radar
        )
        radar = RadarFrame(stamp_ns=stamp, image=scan.image, objects=scan.objects)
        radar_truth = {
            rid: (None if src is None else src - 1) for rid, src in scan.physical.items()
        }
        # cameras
        cams: dict[str, CameraFrame] = {}
        cam_truth: dict[str, dict[int, CameraObjectTruth]] = {}
        visible: dict[str, tuple[int, ...]] = {}
        for cam, spec, ct in zip(
            self._cameras, scen.vessel.cameras, self.camera_truths, strict=True
        ):
            if (yaw := spec.true_yaw_at(t)) != cam.yaw_deg:
                cam.mount(ct.roll_deg, ct.pitch_deg, yaw)
            shot = cam.render(prisms, roll, pitch, scen.vessel.camera_seg, self._rng_cam)
            cams[cam.name] = CameraFrame(cam.name, stamp, shot.image, shot.objects)
            truths: dict[int, CameraObjectTruth] = {}
            for o in shot.objects:
                src = shot.source[o.object_id]
                if src is not None and src in centres:
                    r, a = centres[src]
                    truths[o.object_id] = CameraObjectTruth(src - 1, a, r)
                else:
                    a = self._pixel_azimuth(cam, o.box_uv, roll, pitch)
                    truths[o.object_id] = CameraObjectTruth(None, a, NO_RANGE)
            cam_truth[cam.name] = truths
            visible[cam.name] = tuple(s - 1 for s in shot.visible)
        truth = FrameTruth(
            index=i,
            stamp_ns=stamp,
            ownship=OwnshipTruth(own.x_m, own.y_m, own.heading_deg, roll, pitch),
            objects=tuple(states),
            camera_objects=cam_truth,
            radar_objects=radar_truth,
            camera_visible=visible,
            counters={
                "radar_object_cells": scan.object_cells,
                "radar_object_cells_labelled_land": scan.object_cells_labelled_land,
            },
        )
        frame = Frame(index=i, stamp_ns=stamp, nav=nav, radar=radar, cameras=cams)
        return frame, truth

    @staticmethod
    def _pixel_azimuth(
        cam: CameraRenderer, box: tuple[float, float, float, float], roll: float, pitch: float
    ) -> float:
        uv = np.array([[0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])]])
        ray = geometry.unproject_pixels(uv, cam.intr) @ cam.vessel_from_cam.T
        ray = ray @ geometry.body_from_attitude(roll, pitch, 0.0).T
        return float(np.degrees(np.arctan2(ray[0, 1], ray[0, 0])))
