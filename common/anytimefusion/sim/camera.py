"""Camera rendering, emulated camera segmentation and camera object extraction.

A label image is rendered through the TRUE lens and mounting, on top of the ship's wave roll
and pitch: sky/sea per pixel from the ray's elevation in the level frame; land, piers, ships
and buoys as vertical prisms whose walls (edges densified so the fisheye's curvature shows)
and low tops are filled far to near with ``cv2.fillPoly`` into an instance-id image
(occlusion). The segmentation model's errors are emulated (small far objects missed, ships and
buoys confused, false objects near the horizon and on land); objects are the connected
components of ``SHIP`` and ``BUOY`` within one imaged instance, as boxes.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from anytimefusion.method import geometry
from anytimefusion.method.frames import CameraClass, CameraIntrinsics, CameraObject, FloatArray
from anytimefusion.sim.lens import monotonic_field_deg
from anytimefusion.sim.scenario import CameraSegSpec

LAND_ID = 1
_MAX_THETA = np.radians(100.0)


@dataclass(frozen=True)
class Prism:
    """A vertical prism in the level vessel frame: outline ``(fwd, stbd)`` at the waterline."""

    source_id: int
    outline_level: FloatArray  # (N, 2)
    height_m: float
    class_id: int  # CameraClass of its pixels


@dataclass(frozen=True)
class CameraShot:
    image: np.ndarray  # (H, W) uint8 CameraClass
    objects: tuple[CameraObject, ...]
    source: dict[int, int | None]  # camera object id -> source id, or None (false)
    visible: tuple[int, ...]  # source ids imaged before segmentation errors
    missed: tuple[int, ...]  # visible source ids removed by the emulated segmentation


def densify(outline: FloatArray, min_seg_m: float, rel: float, max_seg_m: float) -> FloatArray:
    """Closed outline with edges cut so each piece is at most ``rel`` times its distance from
    the origin (clamped to ``[min_seg_m, max_seg_m]``): near edges are cut finer."""
    pts = np.asarray(outline, dtype=np.float64)
    nxt = np.roll(pts, -1, axis=0)
    seg = np.hypot(*(nxt - pts).T)
    dist = np.minimum(np.hypot(*pts.T), np.hypot(*nxt.T))
    step = np.clip(rel * dist, min_seg_m, max_seg_m)
    n = np.maximum(1, np.ceil(seg / step).astype(int))
    t = np.concatenate([np.arange(k) / k for k in n])
    start = np.repeat(pts, n, axis=0)
    end = np.repeat(nxt, n, axis=0)
    return np.asarray(start + (end - start) * t[:, None])


@functools.lru_cache(maxsize=8)
def pixel_rays(intr: CameraIntrinsics) -> np.ndarray:
    """Unit ray of every pixel centre through the lens, ``(H*W, 3) float32`` (cached: it
    depends on the intrinsics only)."""
    vv, uu = np.mgrid[0 : intr.height, 0 : intr.width]
    uv = np.column_stack([uu.ravel() + 0.5, vv.ravel() + 0.5]).astype(np.float64)
    rays = geometry.unproject_pixels(uv, intr).astype(np.float32)
    rays.setflags(write=False)
    return rays


class CameraRenderer:
    """One camera: true lens and mounting, precomputed pixel rays."""

    def __init__(
        self,
        name: str,
        true_intr: CameraIntrinsics,
        position_m: tuple[float, float, float],
        roll_deg: float,
        pitch_deg: float,
        yaw_deg: float,
    ) -> None:
        self.name = name
        self.intr = true_intr
        self.position_m = position_m
        self.mount(roll_deg, pitch_deg, yaw_deg)
        self.rays = pixel_rays(true_intr)  # (H*W, 3) optical frame, row-major pixels
        self.dip = float(np.sqrt(2.0 * position_m[2] / 6.371e6))
        fisheye = true_intr.model == "fisheye"
        self._max_theta = _MAX_THETA if fisheye else np.radians(monotonic_field_deg(true_intr))

    def mount(self, roll_deg: float, pitch_deg: float, yaw_deg: float) -> None:
        """Set the true mounting attitude (degrees)."""
        self.yaw_deg = yaw_deg
        self.vessel_from_cam = geometry.vessel_from_camera(roll_deg, pitch_deg, yaw_deg)

    def _project(self, pts_cam: FloatArray) -> tuple[FloatArray, np.ndarray]:
        r = np.hypot(pts_cam[:, 0], pts_cam[:, 1])
        theta = np.arctan2(r, pts_cam[:, 2])
        unit = np.zeros((len(pts_cam), 2))
        nz = r > 1e-12
        unit[nz] = pts_cam[nz, :2] / r[nz, None]
        front = theta < self._max_theta
        if self.intr.model == "fisheye":
            xy = unit * geometry.fisheye_theta_d(theta, self.intr.dist)[:, None]
        else:
            z = np.where(front, pts_cam[:, 2], 1.0)
            xy = geometry.distort_normalized(pts_cam[:, :2] / z[:, None], self.intr)
        uv = np.column_stack(
            [self.intr.fx * xy[:, 0] + self.intr.cx, self.intr.fy * xy[:, 1] + self.intr.cy]
        )
        if self.intr.model != "fisheye":  # rays off the lens's field may land at infinity
            uv = np.clip(np.nan_to_num(uv), -1e6, 1e6)
        return uv, front

    def render(
        self,
        prisms: list[Prism],
        roll_deg: float,
        pitch_deg: float,
        seg: CameraSegSpec,
        rng: np.random.Generator,
        max_range_m: float = 4000.0,
    ) -> CameraShot:
        h, w = self.intr.height, self.intr.width
        level_from_body = geometry.body_from_attitude(roll_deg, pitch_deg, 0.0)
        level_from_cam = level_from_body @ self.vessel_from_cam
        cam_body = np.array([self.position_m[0], self.position_m[1], -self.position_m[2]])
        cam_level = level_from_body @ cam_body
        # sky / sea from the ray's downward component in the level frame
        down = self.rays @ level_from_cam[2, :].astype(np.float32)
        sea = (down > np.sin(self.dip)).reshape(h, w)
        background = np.where(sea, int(CameraClass.SEA), int(CameraClass.SKY)).astype(np.uint8)
        # faces of every prism, projected
        faces: list[tuple[float, int, np.ndarray]] = []
        class_of = {LAND_ID: int(CameraClass.LAND)}
        for pr in prisms:
            class_of[pr.source_id] = pr.class_id
            rel = pr.outline_level - cam_level[:2]
            if np.min(np.hypot(rel[:, 0], rel[:, 1])) > max_range_m:
                continue
            ring = densify(rel, 0.5, 0.1, 60.0) + cam_level[:2]
            m = len(ring)
            bottom = np.column_stack([ring, np.zeros(m)])
            top = np.column_stack([ring, np.full(m, -pr.height_m)])
            pts = np.vstack([bottom, top]) - cam_level
            uv, front = self._project(pts @ level_from_cam)
            uv_b, uv_t = uv[:m], uv[m:]
            f_b, f_t = front[:m], front[m:]
            nxt = np.roll(np.arange(m), -1)
            ok = f_b & f_b[nxt] & f_t & f_t[nxt]
            dist = np.hypot(ring[:, 0] - cam_level[0], ring[:, 1] - cam_level[1])
            face_d = 0.5 * (dist + dist[nxt])
            quads = np.stack([uv_b, uv_b[nxt], uv_t[nxt], uv_t], axis=1)  # (m, 4, 2)
            onscreen = (
                (quads[..., 0].max(axis=1) >= 0)
                & (quads[..., 0].min(axis=1) < w)
                & (quads[..., 1].max(axis=1) >= 0)
                & (quads[..., 1].min(axis=1) < h)
            )
            q_int = np.round(quads * 4).astype(np.int32)
            near = face_d < max_range_m
            for i in np.nonzero(ok & onscreen & near)[0]:
                faces.append((float(face_d[i]), pr.source_id, q_int[i]))
            if pr.height_m < self.position_m[2] and np.all(f_t):
                faces.append(
                    (float(dist.mean()), pr.source_id, np.round(uv_t * 4).astype(np.int32))
                )
        faces.sort(key=lambda f: -f[0])
        ids = np.zeros((h, w), np.int32)
        for _, sid, poly in faces:
            cv2.fillPoly(ids, [poly], sid, lineType=cv2.LINE_8, shift=2)
        return self._segment(ids, background, class_of, seg, rng)

    # ------------------------------------------------------------------ segmentation
    def _segment(
        self,
        ids: np.ndarray,
        background: np.ndarray,
        class_of: dict[int, int],
        seg: CameraSegSpec,
        rng: np.random.Generator,
    ) -> CameraShot:
        h, w = ids.shape
        n_src = max(class_of) + 1
        area = np.bincount(ids.ravel(), minlength=n_src)
        # imaged well enough that a perfect segmenter could cut it out
        visible = [int(s) for s in np.nonzero(area >= seg.min_object_px)[0] if s >= 2]
        lut = np.zeros(n_src, np.uint8)
        for sid, cls in class_of.items():
            lut[sid] = cls
        lo, hi = seg.miss_area_px
        missed = []
        for sid in visible:
            a = float(area[sid])
            p_miss = 1.0 if a < lo else max(0.0, (hi - a) / max(hi - lo, 1e-6))
            if rng.random() < p_miss:
                missed.append(sid)
                lut[sid] = 255  # background
                continue
            p_conf = seg.small_confusion_prob if a < 200 else seg.confusion_prob
            if rng.random() < p_conf:
                lut[sid] = int(
                    CameraClass.BUOY if class_of[sid] == CameraClass.SHIP else CameraClass.SHIP
                )
        lut[0] = 255
        label = lut[ids]
        bg = label == 255
        label[bg] = background[bg]
        # false objects: blobs on the sea near the horizon or on land
        n_false = rng.poisson(seg.false_per_frame)
        for _ in range(n_false):
            u = int(rng.integers(0, w))
            col = label[:, u]
            sea_rows = np.nonzero(col == CameraClass.SEA)[0]
            land_rows = np.nonzero(col == CameraClass.LAND)[0]
            if land_rows.size and rng.random() < 0.5:
                v = int(rng.choice(land_rows))
            elif sea_rows.size:
                v = int(sea_rows[0] + rng.integers(0, 15))
            else:
                continue
            half_w = int(rng.integers(2, 14))
            half_h = int(rng.integers(2, 6))
            cls = int(CameraClass.SHIP if rng.random() < 0.7 else CameraClass.BUOY)
            cv2.ellipse(label, (u, min(v, h - 1)), (half_w, half_h), 0, 0, 360, cls, -1)
        objects: list[CameraObject] = []
        source: dict[int, int | None] = {}
        # Objects are instances: connected pixels of one class AND one imaged thing (an
        # instance-segmenting detector), so a box bounds its own object's pixels and never
        # swallows a neighbour of the same class in front of or behind it. Pixels of false
        # blobs (painted over sea, sky or land) form their own instances.
        key = np.where(ids >= 2, ids, 0).astype(np.int32) + 1  # 1 = no object behind
        for cls in (CameraClass.SHIP, CameraClass.BUOY):
            inst = np.where(label == int(cls), key, 0)
            for k, sl in enumerate(ndimage.find_objects(inst), start=1):
                if sl is None:
                    continue
                mask = (inst[sl] == k).astype(np.uint8)
                n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
                y0, x0 = sl[0].start, sl[1].start
                for j in range(1, n):
                    x, y, bw, bh, a = (int(v) for v in stats[j])
                    if a < seg.min_object_px:
                        continue
                    oid = len(objects)
                    box = (float(x0 + x), float(y0 + y), float(x0 + x + bw), float(y0 + y + bh))
                    objects.append(CameraObject(oid, box, int(cls)))
                    source[oid] = k - 1 if k >= 3 else None
        return CameraShot(label, tuple(objects), source, tuple(visible), tuple(missed))
