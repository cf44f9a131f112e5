"""Scenario files: a vessel (cameras, radar, navigation noise, sea state, emulated segmentation
models) and a world (land, piers, buoys, ships, clutter), plus the ownship route.

The format is documented in ``docs/scenario-format.md``. ``load_scenario`` reads YAML (or
JSON, which is YAML) and validates it into frozen dataclasses; every problem is a
:class:`~anytimefusion.errors.ScenarioError` naming the field. A ``vessel:`` (or ``world:``)
given as a string is a file name relative to the scenario file, so several scenarios can share
one vessel (the presets all use ``presets/_vessel.yaml``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from anytimefusion.errors import ScenarioError
from anytimefusion.method.frames import DIST_LENGTHS


# ----------------------------------------------------------------------------- vessel
@dataclass(frozen=True)
class LensSpec:
    """A lens: OpenCV ``fisheye`` (``dist`` = k1..k4) or ``pinhole`` (``dist`` = OpenCV's
    vector of 4, 5, 8 (rational), 12 (thin prism) or 14 coefficients, see
    :class:`~anytimefusion.method.frames.CameraIntrinsics`); the focal length follows from
    ``hfov_deg`` over the image width unless ``fx_px`` gives it (a calibrated lens:
    ``hfov_deg`` is then only the datasheet field of view that the naive Eq. 2 uses)."""

    model: str
    hfov_deg: float
    dist: tuple[float, ...]
    cx_offset_px: float = 0.0
    cy_offset_px: float = 0.0
    aspect: float = 1.0  # fy / fx
    fx_px: float | None = None


@dataclass(frozen=True)
class CameraSpec:
    name: str
    width: int
    height: int
    position_m: tuple[float, float, float]  # fwd, stbd, height above the waterline
    true_lens: LensSpec
    nominal_lens: LensSpec
    true_roll_deg: float
    true_pitch_deg: float
    true_yaw_deg: float
    nominal_yaw_deg: float
    #: ``(at_s, deg)``: from scenario time ``at_s`` on the true yaw is ``deg`` more (the
    #: camera knocked or re-mounted; the system is not told)
    true_yaw_jumps: tuple[tuple[float, float], ...] = ()

    def true_yaw_at(self, t_s: float) -> float:
        """The true mounting yaw at scenario time ``t_s``."""
        return self.true_yaw_deg + sum(deg for at_s, deg in self.true_yaw_jumps if t_s >= at_s)


@dataclass(frozen=True)
class RadarSpec:
    range_m: float = 500.0
    n_azimuth: int = 2048
    n_range: int = 512
    beamwidth_deg: float = 1.5
    range_resolution_m: float = 12.0
    scan_period_s: float = 2.0
    antenna_height_m: float = 7.0
    threshold: float = 0.25
    noise_level: float = 0.02


@dataclass(frozen=True)
class NavNoiseSpec:
    position_sigma_m: float = 1.5
    heading_sigma_deg: float = 0.4
    correlation_s: float = 10.0


@dataclass(frozen=True)
class SeaStateSpec:
    roll_amp_deg: float = 2.0
    roll_period_s: float = 6.0
    pitch_amp_deg: float = 1.0
    pitch_period_s: float = 4.5


@dataclass(frozen=True)
class RadarSegSpec:
    """Emulated radar segmentation errors."""

    land_merge_m: float = 30.0  # objects this close to land ...
    land_merge_prob: float = 0.8  # ... are labelled land with this probability
    clutter_object_prob: float = 0.15  # a clutter blob labelled object
    clutter_min_cells: int = 6
    spikes_per_frame: float = 1.0  # sea spikes per scan at clutter_level 1
    spike_object_prob: float = 0.6  # a sea spike labelled object
    small_miss_prob: float = 0.3  # a small object's blob labelled noise (at clutter 1)
    land_fragments_per_frame: float = 0.5  # land-edge patches labelled object (x clutter)
    split_prob: float = 0.0  # a big object's blob cut in two
    split_min_cells: int = 60


@dataclass(frozen=True)
class CameraSegSpec:
    """Emulated camera segmentation errors."""

    miss_area_px: tuple[float, float] = (8.0, 60.0)  # always missed below, never above
    confusion_prob: float = 0.06  # ship <-> buoy
    small_confusion_prob: float = 0.15  # for objects under 200 px
    false_per_frame: float = 0.4  # per camera
    min_object_px: int = 3


@dataclass(frozen=True)
class VesselSpec:
    name: str
    cameras: tuple[CameraSpec, ...]
    radar: RadarSpec
    nav_noise: NavNoiseSpec
    sea_state: SeaStateSpec
    radar_seg: RadarSegSpec
    camera_seg: CameraSegSpec
    ref_lat_deg: float = 35.50
    ref_lon_deg: float = 129.39


# ----------------------------------------------------------------------------- world
@dataclass(frozen=True)
class LandSpec:
    name: str
    polygon_m: tuple[tuple[float, float], ...]  # map frame x east, y north
    height_m: float
    kind: str = "land"  # land | pier


@dataclass(frozen=True)
class BuoySpec:
    buoy_id: str
    x_m: float
    y_m: float
    diameter_m: float = 2.0
    height_m: float = 3.0
    chart_error_m: tuple[float, float] | None = None  # None: drawn from chart_error_sigma_m
    swing_m: float = 2.0  # chain swing radius of the true position


@dataclass(frozen=True)
class ShipSpec:
    ship_id: str
    length_m: float
    beam_m: float
    height_m: float
    waypoints_m: tuple[tuple[float, float], ...]  # one point = anchored
    speed_mps: float = 0.0
    heading_deg: float = 0.0  # anchored ships
    loop: bool = False
    start_s: float = 0.0  # arc length (m) along the route at t = 0


@dataclass(frozen=True)
class WorldSpec:
    land: tuple[LandSpec, ...] = ()
    buoys: tuple[BuoySpec, ...] = ()
    ships: tuple[ShipSpec, ...] = ()
    clutter_level: float = 1.0
    chart_error_sigma_m: float = 8.0


@dataclass(frozen=True)
class OwnshipSpec:
    waypoints_m: tuple[tuple[float, float], ...]
    speed_mps: float = 3.0
    loop: bool = False
    heading_deg: float = 0.0  # used when the route is a single point


@dataclass(frozen=True)
class Scenario:
    name: str
    seed: int
    frames: int
    frame_period_s: float
    start_ns: int
    vessel: VesselSpec
    world: WorldSpec
    ownship: OwnshipSpec
    description: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


# ----------------------------------------------------------------------------- parsing
class _P:
    """Field access with errors naming the path (``vessel.cameras[0].true_lens.dist``)."""

    def __init__(self, data: Any, path: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(
                f"{path or 'scenario'}: expected a mapping, got {type(data).__name__}"
            )
        self.data = data
        self.path = path
        self.used: set[str] = set()

    def _name(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise ScenarioError(f"{self._name(key)}: missing")
            return default
        return self.data[key]

    def num(
        self, key: str, default: Any = ..., lo: float = -math.inf, hi: float = math.inf
    ) -> float:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ScenarioError(f"{self._name(key)}: expected a finite number, got {v!r}")
        if not lo <= v <= hi:
            raise ScenarioError(f"{self._name(key)}: {v} not in [{lo}, {hi}]")
        return float(v)

    def int_(self, key: str, default: Any = ..., lo: int = -(2**62), hi: int = 2**62) -> int:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise ScenarioError(f"{self._name(key)}: expected an integer, got {v!r}")
        if not lo <= v <= hi:
            raise ScenarioError(f"{self._name(key)}: {v} not in [{lo}, {hi}]")
        return int(v)

    def str_(self, key: str, default: Any = ...) -> str:
        v = self.raw(key, default)
        if not isinstance(v, str) or not v:
            raise ScenarioError(f"{self._name(key)}: expected a non-empty string, got {v!r}")
        return v

    def bool_(self, key: str, default: Any = ...) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            raise ScenarioError(f"{self._name(key)}: expected true/false, got {v!r}")
        return v

    def nums(self, key: str, n: int | None = None, default: Any = ...) -> tuple[float, ...]:
        v = self.raw(key, default)
        if v is None:
            return ()
        if not isinstance(v, list | tuple) or not all(
            isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in v
        ):
            raise ScenarioError(f"{self._name(key)}: expected a list of numbers, got {v!r}")
        if n is not None and len(v) != n:
            raise ScenarioError(f"{self._name(key)}: expected {n} numbers, got {len(v)}")
        return tuple(float(x) for x in v)

    def points(self, key: str, min_n: int = 1) -> tuple[tuple[float, float], ...]:
        v = self.raw(key)
        if not isinstance(v, list) or len(v) < min_n:
            raise ScenarioError(f"{self._name(key)}: expected a list of at least {min_n} [x, y]")
        out = []
        for i, p in enumerate(v):
            ok = isinstance(p, list | tuple) and len(p) == 2
            ok = ok and all(isinstance(x, int | float) and not isinstance(x, bool) for x in p)
            if not ok or not all(math.isfinite(x) for x in p):
                raise ScenarioError(f"{self._name(key)}[{i}]: expected [x, y] numbers, got {p!r}")
            out.append((float(p[0]), float(p[1])))
        return tuple(out)

    def sub(self, key: str, default: Any = ...) -> _P:
        v = self.raw(key, default)
        return _P({} if v is None else v, self._name(key))

    def items(self, key: str) -> list[_P]:
        v = self.raw(key, [])
        if v is None:
            return []
        if not isinstance(v, list):
            raise ScenarioError(f"{self._name(key)}: expected a list")
        return [_P(x, f"{self._name(key)}[{i}]") for i, x in enumerate(v)]

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise ScenarioError(f"{self.path or 'scenario'}: unknown field(s) {', '.join(unknown)}")


def _lens(p: _P) -> LensSpec:
    model = p.str_("model", "fisheye")
    if model not in ("fisheye", "pinhole"):
        raise ScenarioError(f"{p.path}.model: unknown lens model {model!r}")
    hfov = p.num("hfov_deg", lo=10.0, hi=190.0 if model == "fisheye" else 170.0)
    dist = p.nums("dist", default=[0.0, 0.0, 0.0, 0.0])
    lengths = DIST_LENGTHS[model][1:]
    if len(dist) not in lengths:
        raise ScenarioError(
            f"{p.path}.dist: a {model} lens takes {' or '.join(map(str, lengths))} coefficients, "
            f"got {len(dist)}"
        )
    spec = LensSpec(
        model=model,
        hfov_deg=hfov,
        dist=dist,
        cx_offset_px=p.num("cx_offset_px", 0.0),
        cy_offset_px=p.num("cy_offset_px", 0.0),
        aspect=p.num("aspect", 1.0, lo=0.5, hi=2.0),
        fx_px=p.num("fx_px", lo=1.0, hi=1e5) if p.has("fx_px") else None,
    )
    p.done()
    return spec


def _camera(p: _P) -> CameraSpec:
    pos = p.nums("position_m", 3)
    if pos[2] <= 0.5:
        raise ScenarioError(f"{p.path}.position_m: camera height {pos[2]} m must be above 0.5 m")
    mount = p.sub("true_mounting_deg")
    nominal_yaw = p.num("nominal_yaw_deg", lo=-180, hi=180)
    roll = mount.num("roll", lo=-20, hi=20)
    pitch = mount.num("pitch", lo=-20, hi=20)
    yaw = mount.num("yaw", lo=-180, hi=180)
    mount.done()
    jumps = []
    for jp in p.items("true_yaw_jumps"):
        jumps.append((jp.num("at_s", lo=0.0), jp.num("deg", lo=-180, hi=180)))
        jp.done()
    spec = CameraSpec(
        name=p.str_("name"),
        width=p.int_("width", lo=16, hi=8192),
        height=p.int_("height", lo=16, hi=8192),
        position_m=(pos[0], pos[1], pos[2]),
        true_lens=_lens(p.sub("true_lens")),
        nominal_lens=_lens(p.sub("nominal_lens")),
        true_roll_deg=roll,
        true_pitch_deg=pitch,
        true_yaw_deg=yaw,
        nominal_yaw_deg=nominal_yaw,
        true_yaw_jumps=tuple(sorted(jumps)),
    )
    p.done()
    return spec


def _dataclass_from(p: _P, cls: Any) -> Any:
    kwargs: dict[str, Any] = {}
    for name, f in cls.__dataclass_fields__.items():
        if not p.has(name):
            continue
        default = f.default
        if isinstance(default, tuple):
            kwargs[name] = p.nums(name, len(default))
        elif isinstance(default, bool):
            kwargs[name] = p.bool_(name)
        elif isinstance(default, int):
            kwargs[name] = p.int_(name, lo=0)
        else:
            kwargs[name] = p.num(name, lo=0.0)
    p.done()
    return cls(**kwargs)


def _vessel(p: _P) -> VesselSpec:
    cams = tuple(_camera(c) for c in p.items("cameras"))
    if not cams:
        raise ScenarioError(f"{p.path}.cameras: at least one camera is needed")
    names = [c.name for c in cams]
    if len(set(names)) != len(names):
        raise ScenarioError(f"{p.path}.cameras: duplicate camera names {names}")
    radar = _dataclass_from(p.sub("radar", {}), RadarSpec)
    if radar.n_azimuth < 64 or radar.n_range < 16 or radar.range_m <= 0:
        raise ScenarioError(f"{p.path}.radar: n_azimuth >= 64, n_range >= 16, range_m > 0")
    if not 0.1 <= radar.beamwidth_deg <= 10:
        raise ScenarioError(f"{p.path}.radar.beamwidth_deg: {radar.beamwidth_deg} not in [0.1, 10]")
    spec = VesselSpec(
        name=p.str_("name", "ownship"),
        cameras=cams,
        radar=radar,
        nav_noise=_dataclass_from(p.sub("nav_noise", {}), NavNoiseSpec),
        sea_state=_dataclass_from(p.sub("sea_state", {}), SeaStateSpec),
        radar_seg=_dataclass_from(p.sub("radar_segmentation", {}), RadarSegSpec),
        camera_seg=_dataclass_from(p.sub("camera_segmentation", {}), CameraSegSpec),
        ref_lat_deg=p.num("ref_lat_deg", 35.50, lo=-85, hi=85),
        ref_lon_deg=p.num("ref_lon_deg", 129.39, lo=-180, hi=180),
    )
    p.done()
    return spec


def _world(p: _P) -> WorldSpec:
    land = []
    for i, lp in enumerate(p.items("land")):
        kind = lp.str_("kind", "land")
        if kind not in ("land", "pier"):
            raise ScenarioError(f"{lp.path}.kind: {kind!r} is not land or pier")
        land.append(
            LandSpec(
                name=lp.str_("name", f"land{i}"),
                polygon_m=lp.points("polygon_m", 3),
                height_m=lp.num("height_m", lo=0.2, hi=500),
                kind=kind,
            )
        )
        lp.done()
    buoys = []
    for i, bp in enumerate(p.items("buoys")):
        err = bp.nums("chart_error_m", 2, default=None)
        buoys.append(
            BuoySpec(
                buoy_id=bp.str_("id", f"B{i + 1}"),
                x_m=bp.num("x_m"),
                y_m=bp.num("y_m"),
                diameter_m=bp.num("diameter_m", 2.0, lo=0.3, hi=10),
                height_m=bp.num("height_m", 3.0, lo=0.3, hi=20),
                chart_error_m=(err[0], err[1]) if err else None,
                swing_m=bp.num("swing_m", 2.0, lo=0, hi=50),
            )
        )
        bp.done()
    ships = []
    for i, sp in enumerate(p.items("ships")):
        wps = sp.points("waypoints_m", 1)
        speed = sp.num("speed_mps", 0.0, lo=0, hi=30)
        if speed > 0 and len(wps) < 2:
            raise ScenarioError(f"{sp.path}: a moving ship needs at least 2 waypoints")
        ships.append(
            ShipSpec(
                ship_id=sp.str_("id", f"S{i + 1}"),
                length_m=sp.num("length_m", lo=2, hi=400),
                beam_m=sp.num("beam_m", lo=1, hi=60),
                height_m=sp.num("height_m", lo=1, hi=60),
                waypoints_m=wps,
                speed_mps=speed,
                heading_deg=sp.num("heading_deg", 0.0),
                loop=sp.bool_("loop", False),
                start_s=sp.num("start_s", 0.0, lo=0),
            )
        )
        sp.done()
    ids = [b.buoy_id for b in buoys] + [s.ship_id for s in ships]
    if len(set(ids)) != len(ids):
        raise ScenarioError(f"{p.path}: duplicate buoy/ship ids")
    spec = WorldSpec(
        land=tuple(land),
        buoys=tuple(buoys),
        ships=tuple(ships),
        clutter_level=p.num("clutter_level", 1.0, lo=0, hi=20),
        chart_error_sigma_m=p.num("chart_error_sigma_m", 8.0, lo=0, hi=100),
    )
    p.done()
    return spec


def _load_yaml(path: Path, what: str) -> Any:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"{what}: cannot read {path}: {exc}") from exc
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{what}: {path} is not valid YAML: {exc}") from exc


def _resolve(p: _P, key: str, base: Path | None) -> _P:
    """A section given inline, as a file name, or as ``{base: file, ...overrides}`` (the
    overrides replace the base file's top-level keys)."""
    v = p.raw(key)
    if isinstance(v, dict) and "base" in v:
        name = v["base"]
        if not isinstance(name, str):
            raise ScenarioError(f"{key}.base: expected a file name")
        merged = _resolve_file(name, key, base)
        if not isinstance(merged, dict):
            raise ScenarioError(f"{key}.base: {name} is not a mapping")
        merged = dict(merged)
        merged.update({k: x for k, x in v.items() if k != "base"})
        return _P(merged, key)
    if isinstance(v, str):
        return _P(_resolve_file(v, key, base), key)
    return _P(v, key)


def _resolve_file(name: str, key: str, base: Path | None) -> Any:
    """``name`` relative to the scenario file's folder, else one of the shipped preset parts
    (so a copy of a preset that says ``vessel: _vessel.yaml`` works anywhere)."""
    shipped = Path(str(resources.files("anytimefusion") / "presets")) / name
    if base is not None and (base / name).is_file():
        return _load_yaml(base / name, key)
    if shipped.is_file():
        return _load_yaml(shipped, key)
    where = base / name if base is not None else name
    return _load_yaml(Path(where), key)


def scenario_from_dict(data: Any, base_dir: Path | None = None) -> Scenario:
    """Validate a parsed scenario (``ScenarioError`` names the offending field)."""
    p = _P(data, "")
    own = p.sub("ownship")
    ownship = OwnshipSpec(
        waypoints_m=own.points("waypoints_m", 1),
        speed_mps=own.num("speed_mps", 3.0, lo=0, hi=30),
        loop=own.bool_("loop", False),
        heading_deg=own.num("heading_deg", 0.0),
    )
    own.done()
    extra = p.raw("extra", {})
    scen = Scenario(
        name=p.str_("name"),
        seed=p.int_("seed", 0, lo=0),
        frames=p.int_("frames", lo=1, hi=100000),
        frame_period_s=p.num("frame_period_s", 1.0, lo=0.05, hi=60),
        start_ns=p.int_("start_ns", 1_700_000_000_000_000_000, lo=0),
        vessel=_vessel(_resolve(p, "vessel", base_dir)),
        world=_world(_resolve(p, "world", base_dir)),
        ownship=ownship,
        description=str(p.raw("description", "")),
        extra=dict(extra) if isinstance(extra, dict) else {},
    )
    p.done()
    return scen


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (YAML or JSON)."""
    path = Path(path)
    return scenario_from_dict(_load_yaml(path, "scenario"), path.parent)


def preset_names() -> list[str]:
    """Shipped presets (``presets/*.yaml`` not starting with ``_``)."""
    root = resources.files("anytimefusion") / "presets"
    return sorted(
        Path(str(f.name)).stem
        for f in root.iterdir()
        if f.name.endswith(".yaml") and not f.name.startswith("_")
    )


def preset_path(name: str) -> Path:
    root = Path(str(resources.files("anytimefusion") / "presets"))
    path = root / f"{name}.yaml"
    if name.startswith("_") or not path.is_file():
        raise ScenarioError(f"unknown preset {name!r} (have: {', '.join(preset_names())})")
    return path


def load_preset(name: str) -> Scenario:
    return load_scenario(preset_path(name))
