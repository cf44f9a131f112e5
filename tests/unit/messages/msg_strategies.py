"""Hypothesis strategies for every wire message and for the core types they carry."""

from __future__ import annotations

import string
from typing import Any

import numpy as np
from anytimefusion.io.messages import models as m
from anytimefusion.method import frames as fr
from anytimefusion.method.fusion.outline import ring_map
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

INT64_MAX = 2**63 - 1

names = st.text(alphabet=string.ascii_letters + string.digits + "_-.", min_size=1, max_size=12)
free_text = st.text(max_size=20)
sources = st.text(min_size=1, max_size=20)
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
small = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
nonneg = st.floats(0.0, 1e6, allow_nan=False, allow_infinity=False)
counts = st.integers(0, INT64_MAX)
ints = st.integers(-(2**63), INT64_MAX)
stamps = st.integers(0, INT64_MAX)
lat = st.floats(-80.0, 80.0)
lon = st.floats(-179.0, 179.0)


@st.composite
def convex_polygons(draw: st.DrawFn) -> np.ndarray:
    """A valid land polygon ``(M, 2)``: 3 to 8 vertices on a circle, in angle order."""
    cx, cy = draw(small), draw(small)
    radius = draw(st.floats(1.0, 1e4))
    turns = draw(st.lists(st.floats(0.0, 1.0), min_size=3, max_size=8))
    angles = 2 * np.pi * (np.arange(len(turns)) + 0.8 * np.array(turns)) / len(turns)
    return np.column_stack([cx + radius * np.cos(angles), cy + radius * np.sin(angles)])


#: outline rings as Stage IV makes them (closed, counter-clockwise), or none
outline_rings = st.just(()) | convex_polygons().map(ring_map)


def header() -> dict[str, Any]:
    return {"source": sources, "seq": counts, "stamp_ns": stamps, "received_ns": stamps}


label_arrays = hnp.arrays(
    np.uint8,
    st.tuples(st.integers(1, 12), st.integers(1, 12)),
    elements=st.integers(0, 255),
)
label_images = label_arrays.map(m.LabelImage.from_array)

contours_f32 = hnp.arrays(
    np.dtype("<f4"),
    st.tuples(st.integers(0, 8), st.just(2)),
    elements=st.floats(-600, 600, width=32),
)

radar_objects = st.builds(
    m.RadarObjectMsg,
    object_id=ints,
    range_m=nonneg,
    azimuth_deg=st.floats(-180, 180),
    area_m2=nonneg,
    class_id=st.integers(0, 3),
    contour_vessel_f32=contours_f32.map(lambda a: a.tobytes()),
)


@st.composite
def boxes(draw: st.DrawFn) -> tuple[float, float, float, float]:
    u0, v0 = draw(small), draw(small)
    return (u0, v0, u0 + draw(nonneg), v0 + draw(nonneg))


camera_objects = st.builds(
    m.CameraObjectMsg, object_id=ints, box_uv=boxes(), class_id=st.integers(0, 4), score=finite
)

nav_msgs = st.builds(
    m.NavMsg,
    x_m=finite,
    y_m=finite,
    heading_deg=finite,
    sog_mps=nonneg,
    cog_deg=finite,
    **header(),
)
radar_frame_msgs = st.builds(
    m.RadarFrameMsg,
    image=label_images,
    objects=st.lists(radar_objects, max_size=4).map(tuple),
    **header(),
)
camera_frame_msgs = st.builds(
    m.CameraFrameMsg,
    camera=names,
    image=label_images,
    objects=st.lists(camera_objects, max_size=4).map(tuple),
    **header(),
)
frame_bundle_msgs = st.builds(
    m.FrameBundleMsg,
    index=counts,
    nav=nav_msgs,
    radar=radar_frame_msgs,
    cameras=st.lists(camera_frame_msgs, max_size=3, unique_by=lambda c: c.camera).map(tuple),
    **header(),
)
chart_msgs = st.builds(
    m.ChartMsg,
    buoys=st.lists(
        st.builds(m.ChartBuoyMsg, buoy_id=st.text(min_size=1, max_size=8), x_m=finite, y_m=finite),
        max_size=4,
    ).map(tuple),
    land_polygons_map=st.lists(
        st.lists(st.tuples(finite, finite), max_size=5).map(tuple), max_size=3
    ).map(tuple),
    ref_lat_deg=st.none() | lat,
    ref_lon_deg=st.none() | lon,
    **header(),
)
# a lens model and a distortion vector of a length that model takes
lenses = st.sampled_from([(k, n) for k, ns in fr.DIST_LENGTHS.items() for n in ns]).flatmap(
    lambda kn: st.fixed_dictionaries(
        {
            "model": st.just(kn[0]),
            "dist": st.lists(st.floats(-1, 1), min_size=kn[1], max_size=kn[1]).map(tuple),
        }
    )
)
intrinsics = st.builds(
    lambda lens, **kw: m.CameraIntrinsicsMsg(**kw, **lens),
    width=st.integers(1, 4096),
    height=st.integers(1, 4096),
    fx=st.floats(1.0, 1e4),
    fy=st.floats(1.0, 1e4),
    cx=finite,
    cy=finite,
    lens=lenses,
)
camera_configs = st.builds(
    m.CameraConfigMsg,
    name=names,
    intrinsics=intrinsics,
    position_m=st.tuples(small, small, small),
    nominal_yaw_deg=st.floats(-180, 180),
    hfov_deg=st.floats(1.0, 360.0),
)
radar_configs = st.builds(
    m.RadarConfigMsg,
    range_m=st.floats(1.0, 1e5),
    n_azimuth=st.integers(1, 8192),
    n_range=st.integers(1, 8192),
    beamwidth_deg=st.floats(0, 10),
    scan_period_s=st.floats(0.1, 10),
    position_m=st.tuples(small, small),
)
sensor_config_msgs = st.builds(
    m.SensorConfigMsg,
    vessel=names,
    cameras=st.lists(camera_configs, max_size=3, unique_by=lambda c: c.name).map(tuple),
    radar=radar_configs,
    ref_lat_deg=lat,
    ref_lon_deg=lon,
    **header(),
)
fingerprints = st.text(alphabet="0123456789abcdef", min_size=16, max_size=16)

azimuth_model_msgs = st.builds(
    m.AzimuthModelMsg,
    camera=names,
    fingerprint=fingerprints,
    version=counts,
    width=st.integers(1, 8192),
    height=counts,
    coeffs=st.lists(finite, min_size=1, max_size=6).map(tuple),
    v_coeffs=st.lists(finite, max_size=4).map(tuple),
    inliers=counts,
    outliers=counts,
    converged=st.booleans(),
    rmse_deg=st.none() | nonneg,
    **header(),
)
ipm_params_msgs = st.builds(
    m.IpmParamsMsg,
    camera=names,
    fingerprint=fingerprints,
    version=counts,
    roll_deg=finite,
    pitch_deg=finite,
    yaw_deg=finite,
    cost=st.none() | finite,
    n_rays=counts,
    **header(),
)
json_values = st.recursive(
    st.none() | st.booleans() | ints | finite | free_text,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(free_text, inner, max_size=3),
    max_leaves=12,
)
calib_state_msgs = st.one_of(
    st.builds(
        m.CalibStateMsg,
        camera=names,
        fingerprint=fingerprints,
        version=counts,
        strategy=free_text,
        state=st.dictionaries(free_text, json_values, max_size=4),
        samples=counts,
        inliers=counts,
        converged=st.booleans(),
        **header(),
    ),
    st.builds(
        m.CalibStateMsg,
        camera=names,
        fingerprint=fingerprints,
        version=counts,
        state_bytes=st.binary(max_size=64),
        **header(),
    ),
)
calib_event_msgs = st.builds(
    m.CalibEventMsg,
    camera=names,
    fingerprint=fingerprints,
    version=counts,
    frame_index=counts,
    kind=st.just("relearn"),
    verdict=st.sampled_from(["shifted", "does_not_fit"]),
    offset_deg=finite,
    relearns=counts,
    reason=free_text,
    **header(),
)
fused_object_msgs = st.builds(
    m.FusedObjectMsg,
    kind=st.sampled_from(["fused", "camera_only", "radar_only"]),
    fwd_m=finite,
    stbd_m=finite,
    x_m=finite,
    y_m=finite,
    lat_deg=lat,
    lon_deg=lon,
    range_m=nonneg,
    azimuth_deg=finite,
    class_id=st.integers(0, 4),
    camera_refs=st.lists(st.builds(m.CameraRefMsg, camera=names, object_id=ints), max_size=3).map(
        tuple
    ),
    radar_id=st.none() | ints,
    score=finite,
    outline_map=outline_rings,
)
fused_objects_msgs = st.builds(
    m.FusedObjectsMsg,
    frame_index=counts,
    ref_lat_deg=lat,
    ref_lon_deg=lon,
    objects=st.lists(fused_object_msgs, max_size=4).map(tuple),
    **header(),
)
track_msgs = st.builds(
    m.TrackMsg,
    track_id=counts,
    status=st.sampled_from(["tentative", "confirmed", "coasting"]),
    sensors=st.sampled_from(["fused", "radar_only", "camera_only", "none"]),
    class_id=st.integers(0, 4),
    x_m=finite,
    y_m=finite,
    lat_deg=lat,
    lon_deg=lon,
    course_deg=finite,
    speed_mps=nonneg,
    range_m=nonneg,
    bearing_deg=finite,
    cpa_m=st.none() | nonneg,
    tcpa_s=st.none() | finite,
    position_sigma_m=nonneg,
    hits=counts,
    age_scans=counts,
    stamp_ns=stamps,
)
tracks_msgs = st.builds(
    m.TracksMsg,
    ref_lat_deg=lat,
    ref_lon_deg=lon,
    tracks=st.lists(track_msgs, max_size=4).map(tuple),
    **header(),
)
error_msgs = st.builds(
    m.ErrorMsg,
    service=names,
    key=free_text,
    reason=free_text,
    error_class=free_text,
    input_source=st.none() | free_text,
    input_seq=st.none() | counts,
    payload_bytes=counts,
    **header(),
)
status_msgs = st.builds(
    m.StatusMsg,
    service=names,
    instance=names,
    state=st.sampled_from(["starting", "running", "standby", "degraded", "stopping"]),
    uptime_s=nonneg,
    counters=st.dictionaries(names, counts, max_size=5),
    latency_p50_ms=st.none() | nonneg,
    latency_p99_ms=st.none() | nonneg,
    latency_max_ms=st.none() | nonneg,
    **header(),
)

MESSAGE_STRATEGIES: dict[type[m.Header], st.SearchStrategy[Any]] = {
    m.NavMsg: nav_msgs,
    m.RadarFrameMsg: radar_frame_msgs,
    m.CameraFrameMsg: camera_frame_msgs,
    m.FrameBundleMsg: frame_bundle_msgs,
    m.ChartMsg: chart_msgs,
    m.SensorConfigMsg: sensor_config_msgs,
    m.AzimuthModelMsg: azimuth_model_msgs,
    m.IpmParamsMsg: ipm_params_msgs,
    m.CalibStateMsg: calib_state_msgs,
    m.CalibEventMsg: calib_event_msgs,
    m.FusedObjectsMsg: fused_objects_msgs,
    m.TracksMsg: tracks_msgs,
    m.ErrorMsg: error_msgs,
    m.StatusMsg: status_msgs,
}
any_message = st.one_of(*MESSAGE_STRATEGIES.values())

# ------------------------------------------------------------------------------ core types
core_nav = st.builds(
    fr.NavSample,
    stamp_ns=stamps,
    x_m=finite,
    y_m=finite,
    heading_deg=finite,
    sog_mps=nonneg,
    cog_deg=finite,
)
core_radar_objects = st.builds(
    fr.RadarObject,
    object_id=ints,
    range_m=nonneg,
    azimuth_deg=st.floats(-180, 180),
    contour_vessel=contours_f32.map(lambda a: a.astype(np.float64)),
    area_m2=nonneg,
    class_id=st.integers(0, 3),
)
core_radar_frames = st.builds(
    fr.RadarFrame,
    stamp_ns=stamps,
    image=label_arrays,
    objects=st.lists(core_radar_objects, max_size=3).map(tuple),
)
core_camera_objects = st.builds(
    fr.CameraObject, object_id=ints, box_uv=boxes(), class_id=st.integers(0, 4), score=finite
)


def core_camera_frame(name: str) -> st.SearchStrategy[fr.CameraFrame]:
    return st.builds(
        fr.CameraFrame,
        camera=st.just(name),
        stamp_ns=stamps,
        image=label_arrays,
        objects=st.lists(core_camera_objects, max_size=3).map(tuple),
    )


core_camera_frames = names.flatmap(core_camera_frame)


@st.composite
def core_frames(draw: st.DrawFn) -> fr.Frame:
    cams = draw(st.lists(names, max_size=3, unique=True))
    return fr.Frame(
        index=draw(counts),
        stamp_ns=draw(stamps),
        nav=draw(core_nav),
        radar=draw(core_radar_frames),
        cameras={c: draw(core_camera_frame(c)) for c in cams},
    )


core_charts = st.builds(
    fr.Chart,
    buoys=st.lists(
        st.builds(fr.ChartBuoy, buoy_id=st.text(min_size=1, max_size=8), x_m=finite, y_m=finite),
        max_size=4,
    ).map(tuple),
    land_polygons_map=st.lists(convex_polygons(), max_size=3).map(tuple),
)
core_intrinsics = st.builds(
    lambda lens, **kw: fr.CameraIntrinsics(**kw, **lens),
    width=st.integers(1, 4096),
    height=st.integers(1, 4096),
    fx=st.floats(1.0, 1e4),
    fy=st.floats(1.0, 1e4),
    cx=finite,
    cy=finite,
    lens=lenses,
)
core_sensors = st.builds(
    fr.SensorConfig,
    vessel=names,
    cameras=st.lists(
        st.builds(
            fr.CameraConfig,
            name=names,
            intrinsics=core_intrinsics,
            position_m=st.tuples(small, small, small),
            nominal_yaw_deg=st.floats(-180, 180),
            hfov_deg=st.floats(1.0, 360.0),
        ),
        max_size=3,
        unique_by=lambda c: c.name,
    ).map(tuple),
    radar=st.builds(
        fr.RadarConfig,
        range_m=st.floats(1.0, 1e5),
        n_azimuth=st.integers(1, 8192),
        n_range=st.integers(1, 8192),
        beamwidth_deg=st.floats(0, 10),
        scan_period_s=st.floats(0.1, 10),
        position_m=st.tuples(small, small),
    ),
    ref_lat_deg=lat,
    ref_lon_deg=lon,
)
core_azimuth_models = st.builds(
    fr.AzimuthModel,
    camera=names,
    width=st.integers(1, 8192),
    coeffs=st.lists(finite, min_size=1, max_size=6).map(tuple),
    inliers=counts,
    outliers=counts,
    converged=st.booleans(),
    rmse_deg=st.just(float("nan")) | nonneg,
    height=counts,
    v_coeffs=st.lists(finite, max_size=4).map(tuple),
)
core_ipm_params = st.builds(
    fr.IpmParams,
    camera=names,
    roll_deg=finite,
    pitch_deg=finite,
    yaw_deg=finite,
    cost=st.just(float("nan")) | finite,
    n_rays=counts,
    stamp_ns=stamps,
)
core_fused_objects = st.builds(
    fr.FusedObject,
    kind=st.sampled_from(["fused", "camera_only", "radar_only"]),
    fwd_m=small,
    stbd_m=small,
    x_m=small,
    y_m=small,
    range_m=nonneg,
    azimuth_deg=st.floats(-180, 180),
    class_id=st.integers(0, 4),
    camera_refs=st.lists(st.tuples(names, ints), max_size=3).map(tuple),
    radar_id=st.none() | ints,
    score=finite,
    outline_map=outline_rings,
)
core_tracks = st.builds(
    fr.Track,
    track_id=counts,
    status=st.sampled_from(["tentative", "confirmed", "coasting"]),
    sensors=st.sampled_from(["fused", "radar_only", "camera_only", "none"]),
    class_id=st.integers(0, 4),
    x_m=small,
    y_m=small,
    course_deg=st.floats(0, 360, exclude_max=True),
    speed_mps=nonneg,
    range_m=nonneg,
    bearing_deg=st.floats(0, 360, exclude_max=True),
    cpa_m=st.just(float("nan")) | nonneg,
    tcpa_s=st.just(float("nan")) | finite,
    position_sigma_m=nonneg,
    hits=counts,
    age_scans=counts,
    stamp_ns=stamps,
)
