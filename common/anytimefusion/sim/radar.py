"""Radar rendering, emulated radar segmentation and radar object extraction.

One scan is a head-up polar image (row = relative azimuth, column = range):

1. the world (map-frame polygons with heights) is rasterised into a heading-up Cartesian grid
   around ownship (``cv2.fillPoly``) and sampled into polar cells;
2. shadowing: a cell is seen only when its top rises above everything nearer on the same ray;
3. returns are smeared by the beam pattern in azimuth and the pulse length in range;
4. K-distributed sea clutter (shadowed, falling off with range) and receiver noise are added
   and a threshold detects;
5. the segmentation model's errors are emulated (objects next to land labelled land, clutter
   blobs labelled object, small objects missed, land-edge fragments labelled object);
6. objects are the connected components of ``OBJECT`` cells (wrapping at azimuth 0), with
   their contours (convex hull of cell corners) in the vessel frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from anytimefusion.method.frames import FloatArray, RadarClass, RadarConfig, RadarObject
from anytimefusion.sim.scenario import RadarSegSpec, RadarSpec

LAND_ID = 1  # source ids: 0 sea, 1 land (and piers), 2 + k physical object k


@dataclass(frozen=True)
class Solid:
    """A prism in the vessel frame (``fwd, stbd`` outline, height above water) with a source id
    and a radar cross-section scale."""

    source_id: int
    outline_vessel: FloatArray  # (N, 2) fwd, stbd
    height_m: float
    rcs: float
    small: bool = False


@dataclass(frozen=True)
class RadarScan:
    image: np.ndarray  # (n_azimuth, n_range) uint8 RadarClass
    objects: tuple[RadarObject, ...]
    physical: dict[int, int | None]  # radar object id -> source id (>= 2) or None
    object_cells: int  # detected cells whose echo is from an object
    object_cells_labelled_land: int


class RadarRenderer:
    """Precomputes the polar sampling grid for one radar configuration."""

    def __init__(self, spec: RadarSpec, config: RadarConfig, grid_m: float = 1.0) -> None:
        self.spec = spec
        self.cfg = config
        self.grid_m = grid_m
        self.half_px = int(np.ceil(spec.range_m / grid_m)) + 2
        n = 2 * self.half_px
        self.grid_shape = (n, n)
        rows = np.arange(config.n_azimuth)
        cols = np.arange(config.n_range)
        az = np.radians((rows + 0.5) * config.row_deg)[:, None]
        rng = ((cols + 0.5) * config.cell_m)[None, :]
        fwd = rng * np.cos(az)
        stbd = rng * np.sin(az)
        self.range_m = np.broadcast_to(rng, (config.n_azimuth, config.n_range)).astype(np.float32)
        self.map_x = (stbd / grid_m + self.half_px).astype(np.float32)
        self.map_y = (self.half_px - fwd / grid_m).astype(np.float32)
        # azimuth beam pattern (un-normalised: a point echo keeps its peak) and pulse length
        sigma_rows = spec.beamwidth_deg / 2.355 / config.row_deg
        half = int(np.ceil(2.5 * sigma_rows))
        x = np.arange(-half, half + 1)
        self.beam_kernel = np.exp(-0.5 * (x / max(sigma_rows, 1e-3)) ** 2).astype(np.float32)
        self.pulse_cells = max(1, int(round(spec.range_resolution_m / config.cell_m)))
        # clutter fall-off with range: flat inside r0, then ~ r^-3
        r0 = 40.0
        self.clutter_profile = np.where(rng < r0, 1.0, (r0 / rng) ** 3).astype(np.float32)
        self.sea_elev = np.arctan2(-spec.antenna_height_m, self.range_m).astype(np.float32)
        # cell areas for object areas: r dr dtheta
        self.cell_area = (self.range_m * config.cell_m * np.radians(config.row_deg)).astype(
            np.float32
        )

    # ------------------------------------------------------------------ rasterise
    def _to_px(self, outline: FloatArray) -> np.ndarray:
        px = np.column_stack(
            [outline[:, 1] / self.grid_m + self.half_px, self.half_px - outline[:, 0] / self.grid_m]
        )
        return np.round(px * 4).astype(np.int32)  # 2 fractional bits

    def rasterise(self, solids: list[Solid]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Polar ``(source_id int32, height float32, rcs float32)`` images of the solids."""
        ids = np.zeros(self.grid_shape, np.int32)
        height = np.zeros(self.grid_shape, np.float32)
        rcs = np.zeros(self.grid_shape, np.float32)
        lim = self.spec.range_m * 1.5
        for s in sorted(solids, key=lambda s: s.source_id != LAND_ID):
            o = s.outline_vessel
            if np.all(np.abs(o[:, 0]) > lim) or np.all(np.abs(o[:, 1]) > lim):
                continue
            pts = [self._to_px(o)]
            cv2.fillPoly(ids, pts, int(s.source_id), lineType=cv2.LINE_8, shift=2)
            cv2.fillPoly(height, pts, float(s.height_m), lineType=cv2.LINE_8, shift=2)
            cv2.fillPoly(rcs, pts, float(s.rcs), lineType=cv2.LINE_8, shift=2)
        p_ids = cv2.remap(ids.astype(np.float32), self.map_x, self.map_y, cv2.INTER_NEAREST)
        p_h = cv2.remap(height, self.map_x, self.map_y, cv2.INTER_NEAREST)
        p_rcs = cv2.remap(rcs, self.map_x, self.map_y, cv2.INTER_NEAREST)
        p_ids = p_ids.astype(np.int32)
        # objects narrower than a cell: make sure the cell holding the centre is marked
        for s in solids:
            if s.source_id == LAND_ID:
                continue
            c = s.outline_vessel.mean(axis=0)
            r = float(np.hypot(c[0], c[1]))
            if r >= self.spec.range_m:
                continue
            row = int(np.floor((np.degrees(np.arctan2(c[1], c[0])) % 360.0) / self.cfg.row_deg))
            col = int(r / self.cfg.cell_m)
            row %= self.cfg.n_azimuth
            if p_ids[row, col] == 0:
                p_ids[row, col] = s.source_id
                p_h[row, col] = s.height_m
                p_rcs[row, col] = s.rcs
        return p_ids, p_h, p_rcs

    # ------------------------------------------------------------------ physics
    def _visible(self, ids: np.ndarray, height: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(target cells seen, sea cells not in shadow)."""
        solid = height > 0
        elev = np.where(solid, np.arctan2(height - self.spec.antenna_height_m, self.range_m), -10.0)
        elev = elev.astype(np.float32)
        run = np.maximum.accumulate(elev, axis=1)
        cols = np.arange(elev.shape[1])[None, :]
        last = np.maximum.accumulate(np.where(elev >= run, cols, 0), axis=1)
        prev_run = np.empty_like(run)
        prev_run[:, 0] = -10.0
        prev_run[:, 1:] = run[:, :-1]
        blocker = np.take_along_axis(ids, last, axis=1)
        prev_blocker = np.zeros_like(blocker)
        prev_blocker[:, 1:] = blocker[:, :-1]
        seen = solid & ((elev >= prev_run - 1e-4) | (ids == prev_blocker))
        sea_ok = (~solid) & (self.sea_elev >= prev_run)
        return seen, sea_ok

    def _smear(self, img: np.ndarray) -> np.ndarray:
        """Beam pattern in azimuth (wrapping), then pulse length outward in range."""
        k = self.beam_kernel
        half = len(k) // 2
        padded = cv2.copyMakeBorder(img, half, half, 0, 0, cv2.BORDER_WRAP)
        a = cv2.filter2D(padded, cv2.CV_32F, k.reshape(-1, 1), borderType=cv2.BORDER_CONSTANT)
        return self._pulse(a[half:-half])

    def _pulse(self, img: np.ndarray) -> np.ndarray:
        n = self.pulse_cells
        kernel = np.ones((1, n), np.uint8)
        return cv2.dilate(
            img, kernel, anchor=(n - 1, 0), borderType=cv2.BORDER_CONSTANT, borderValue=0
        )

    def render(
        self,
        solids: list[Solid],
        clutter_level: float,
        seg: RadarSegSpec,
        rng: np.random.Generator,
    ) -> RadarScan:
        ids, height, rcs = self.rasterise(solids)
        seen, sea_ok = self._visible(ids, height)
        # per-scan fluctuation (Swerling I for small targets, milder for ships)
        fluct = {}
        for s in solids:
            if s.source_id != LAND_ID:
                fluct[s.source_id] = rng.exponential(1.0) if s.small else rng.gamma(4.0, 0.25)
        lut_size = max([s.source_id for s in solids] + [1]) + 1
        lut = np.ones(lut_size, np.float32)
        for sid, f in fluct.items():
            lut[sid] = f
        amp = rcs * lut[ids] * seen
        land_amp = np.where(ids == LAND_ID, amp, 0).astype(np.float32)
        obj_amp = np.where(ids >= 2, amp, 0).astype(np.float32)
        land_s = self._smear(land_amp)
        obj_s = self._smear(obj_amp)
        # which object an echo cell comes from (nearest strong source, spread like the echo)
        obj_src = self._smear_ids(np.where(obj_amp > 0, ids, 0))
        # K-distributed sea clutter, shadowed; texture correlated over tens of metres. Only the
        # ranges where clutter (or receiver noise) can cross the threshold are drawn.
        n_az, n_r = ids.shape
        k = self._clutter_cols(clutter_level)
        tex_small = rng.gamma(1.5, 1 / 1.5, size=(n_az // 16 + 1, k // 16 + 2)).astype(np.float32)
        texture = cv2.resize(tex_small, (k, n_az), interpolation=cv2.INTER_LINEAR)
        speckle = rng.exponential(1.0, size=(n_az, k)).astype(np.float32)
        clutter = np.zeros(ids.shape, np.float32)
        clutter[:, :k] = (
            0.12 * clutter_level * texture * speckle * self.clutter_profile[:, :k] * sea_ok[:, :k]
        )
        spikes = self._sea_spikes(clutter_level * seg.spikes_per_frame, sea_ok, rng)
        clutter = np.maximum(clutter, spikes)
        noise = np.zeros(ids.shape, np.float32)
        noise[:, :k] = self.spec.noise_level * rng.exponential(1.0, size=(n_az, k))
        total = land_s + obj_s + clutter + noise
        detected = total > self.spec.threshold
        is_obj = detected & (obj_s >= land_s) & (obj_s >= clutter + noise)
        is_land = detected & ~is_obj & (land_s >= clutter + noise)
        label = np.full(ids.shape, int(RadarClass.EMPTY), np.uint8)
        label[detected] = int(RadarClass.NOISE)
        label[is_land] = int(RadarClass.LAND)
        label[is_obj] = int(RadarClass.OBJECT)
        small_ids = {s.source_id for s in solids if s.small}
        label = self._emulate_errors(label, obj_src, spikes > 0, clutter_level, seg, small_ids, rng)
        objects, physical = self._objects(label, obj_src, is_obj)
        n_obj_cells = int(is_obj.sum())
        n_obj_land = int((is_obj & (label == int(RadarClass.LAND))).sum())
        return RadarScan(label, objects, physical, n_obj_cells, n_obj_land)

    def _clutter_cols(self, clutter_level: float) -> int:
        """Columns beyond which clutter stays below the threshold with overwhelming odds
        (texture x speckle above 40 has probability ~1e-12 per cell)."""
        need = self.spec.threshold / max(0.12 * clutter_level * 40.0, 1e-9)
        cols = int(np.count_nonzero(self.clutter_profile[0] > need)) + 2
        return int(min(max(cols, 16), self.cfg.n_range))

    def _sea_spikes(self, mean: float, sea_ok: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Sea spikes: short bright clutter patches (breaking waves, wakes), commoner near the
        vessel, that a segmentation model easily takes for small objects."""
        out = np.zeros(sea_ok.shape, np.float32)
        n = int(rng.poisson(mean))
        for _ in range(n):
            r_m = min(25.0 + rng.exponential(140.0), self.spec.range_m - 20.0)
            row = int(rng.integers(0, self.cfg.n_azimuth))
            col = int(r_m / self.cfg.cell_m)
            rows = np.arange(row, row + int(rng.integers(2, 5))) % self.cfg.n_azimuth
            cols = np.arange(col, min(col + int(rng.integers(3, 9)), self.cfg.n_range))
            out[np.ix_(rows, cols)] = float(rng.uniform(0.5, 1.5))
        return out * sea_ok

    def _smear_ids(self, src: np.ndarray) -> np.ndarray:
        half = len(self.beam_kernel) // 2
        padded = cv2.copyMakeBorder(src.astype(np.float32), half, half, 0, 0, cv2.BORDER_WRAP)
        a = cv2.dilate(padded, np.ones((2 * half + 1, 1), np.uint8))[half:-half]
        return self._pulse(a).astype(np.int32)

    # ------------------------------------------------------------------ segmentation errors
    def _components(self, mask: np.ndarray) -> tuple[int, np.ndarray]:
        """8-connected components of a polar mask, merged across the azimuth seam."""
        n, lab = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8, ltype=cv2.CV_32S)
        if n <= 1:
            return n, lab
        top, bot = lab[0], lab[-1]
        pairs: set[tuple[int, int]] = set()
        for dc in (-1, 0, 1):
            b = np.roll(bot, dc)
            ok = (top > 0) & (b > 0)
            pairs.update(zip(top[ok].tolist(), b[ok].tolist(), strict=True))
        if pairs:
            parent = list(range(n))

            def find(a: int) -> int:
                while parent[a] != a:
                    parent[a] = parent[parent[a]]
                    a = parent[a]
                return a

            for la, lb in pairs:
                ra, rb = find(la), find(lb)
                if ra != rb:
                    parent[max(ra, rb)] = min(ra, rb)
            remap = np.array([find(i) for i in range(n)], np.int32)
            lab = remap[lab]
        return n, lab

    def _emulate_errors(
        self,
        label: np.ndarray,
        obj_src: np.ndarray,
        spike_mask: np.ndarray,
        clutter_level: float,
        seg: RadarSegSpec,
        small_ids: set[int],
        rng: np.random.Generator,
    ) -> np.ndarray:
        out = label.copy()
        obj_mask = label == int(RadarClass.OBJECT)
        land_mask = label == int(RadarClass.LAND)
        # (a) objects next to land are labelled land
        if land_mask.any() and obj_mask.any():
            near_cells = max(1, int(round(seg.land_merge_m / self.cfg.cell_m)))
            near_rows = max(1, int(round(np.degrees(seg.land_merge_m / 250.0) / self.cfg.row_deg)))
            near_land = ndimage.maximum_filter(
                land_mask.astype(np.uint8),
                size=(2 * near_rows + 1, 2 * near_cells + 1),
                mode="wrap",
            ).astype(bool)
            n, lab = self._components(obj_mask)
            touching = np.unique(lab[obj_mask & near_land])
            for k in touching:
                if k > 0 and rng.random() < seg.land_merge_prob:
                    out[lab == k] = int(RadarClass.LAND)
        # (b) small objects missed: their blobs become noise (more often in heavier clutter)
        p_small = 1.0 - (1.0 - seg.small_miss_prob) ** max(clutter_level, 0.0)
        obj_mask = out == int(RadarClass.OBJECT)
        if small_ids and obj_mask.any():
            n, lab = self._components(obj_mask)
            slices = ndimage.find_objects(lab)
            for k, sl in enumerate(slices, start=1):
                if sl is None:
                    continue
                sub = lab[sl] == k
                src = obj_src[sl][sub]
                src = src[src >= 2]
                if src.size and int(np.bincount(src).argmax()) in small_ids:
                    if rng.random() < p_small:
                        out[sl][sub] = int(RadarClass.NOISE)
        # (c) clutter blobs labelled object
        noise_mask = out == int(RadarClass.NOISE)
        if noise_mask.any() and seg.clutter_object_prob > 0:
            n, lab = self._components(noise_mask)
            sizes = np.bincount(lab.ravel(), minlength=n)
            cand = np.nonzero(sizes >= seg.clutter_min_cells)[0]
            cand = cand[cand > 0]
            pick = cand[rng.random(cand.size) < seg.clutter_object_prob]
            spiky = np.unique(lab[spike_mask & noise_mask])
            spiky = spiky[spiky > 0]
            pick = np.union1d(pick, spiky[rng.random(spiky.size) < seg.spike_object_prob])
            if pick.size:
                out[np.isin(lab, pick)] = int(RadarClass.OBJECT)
        # (d) big returns split in two (a gap of one azimuth row through the middle)
        obj_mask = out == int(RadarClass.OBJECT)
        if seg.split_prob > 0 and obj_mask.any():
            n, lab = self._components(obj_mask)
            sizes = np.bincount(lab.ravel(), minlength=n)
            for k in np.nonzero(sizes >= seg.split_min_cells)[0]:
                if k == 0 or rng.random() >= seg.split_prob:
                    continue
                rr, cc = np.nonzero(lab == k)
                if rr.max() - rr.min() > self.cfg.n_azimuth // 2:
                    continue  # straddles the seam: leave it whole
                mid = int(np.median(rr))
                cut = rr == mid
                out[rr[cut], cc[cut]] = int(RadarClass.NOISE)
        # (e) land-edge fragments labelled object
        n_frag = rng.poisson(seg.land_fragments_per_frame * clutter_level)
        if n_frag and land_mask.any():
            edge = land_mask & ~ndimage.binary_erosion(land_mask, iterations=1)
            rr, cc = np.nonzero(edge)
            if rr.size:
                for idx in rng.choice(rr.size, size=min(n_frag, rr.size), replace=False):
                    r0, c0 = int(rr[idx]), int(cc[idx])
                    h_rows = int(rng.integers(2, 6))
                    h_cols = int(rng.integers(3, 12))
                    rows = np.arange(r0 - h_rows, r0 + h_rows + 1) % self.cfg.n_azimuth
                    cols = np.arange(max(c0 - h_cols, 0), min(c0 + h_cols + 1, self.cfg.n_range))
                    block = out[np.ix_(rows, cols)]
                    block[block == int(RadarClass.LAND)] = int(RadarClass.OBJECT)
                    out[np.ix_(rows, cols)] = block
        return out

    # ------------------------------------------------------------------ objects
    def _objects(
        self, label: np.ndarray, obj_src: np.ndarray, is_true_obj: np.ndarray
    ) -> tuple[tuple[RadarObject, ...], dict[int, int | None]]:
        mask = label == int(RadarClass.OBJECT)
        n, lab = self._components(mask)
        objects: list[RadarObject] = []
        physical: dict[int, int | None] = {}
        if n <= 1:
            return (), physical
        cfg = self.cfg
        for k, sl in enumerate(ndimage.find_objects(lab), start=1):
            if sl is None:
                continue
            rr, cc = np.nonzero(lab[sl] == k)
            rr = rr + sl[0].start
            cc = cc + sl[1].start
            if rr.size < 2:
                continue
            # unwrap rows across the seam so the blob stays contiguous
            if rr.max() - rr.min() > cfg.n_azimuth // 2:
                rr = np.where(rr < cfg.n_azimuth // 2, rr + cfg.n_azimuth, rr)
            az0 = np.radians(rr * cfg.row_deg)
            az1 = np.radians((rr + 1) * cfg.row_deg)
            r0 = cc * cfg.cell_m
            r1 = (cc + 1) * cfg.cell_m
            corners_r = np.concatenate([r0, r0, r1, r1])
            corners_a = np.concatenate([az0, az1, az0, az1])
            pts = np.column_stack([corners_r * np.cos(corners_a), corners_r * np.sin(corners_a)])
            hull = cv2.convexHull(pts.astype(np.float32)).reshape(-1, 2).astype(np.float64)
            rc = (cc + 0.5) * cfg.cell_m
            ac = np.radians((rr + 0.5) * cfg.row_deg)
            fwd, stbd = rc * np.cos(ac), rc * np.sin(ac)
            cf, cs = float(fwd.mean()), float(stbd.mean())
            rng_m = float(np.hypot(cf, cs))
            az_deg = float(np.degrees(np.arctan2(cs, cf)))
            area = float(self.cell_area[rr % cfg.n_azimuth, cc].sum())
            oid = len(objects)
            objects.append(RadarObject(oid, rng_m, az_deg, hull, area))
            rr_m = rr % cfg.n_azimuth
            true_cells = is_true_obj[rr_m, cc]
            src = obj_src[rr_m, cc][true_cells]
            src = src[src >= 2]
            if src.size >= max(1, int(0.3 * rr.size)):
                physical[oid] = int(np.bincount(src).argmax())
            else:
                physical[oid] = None
        return tuple(objects), physical
