"""The viewer's view model: messages in, the JSON-able view the page draws out."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest
from anytimefusion.io.messages import CalibStateMsg, convert
from anytimefusion.method.frames import (
    CameraFrame,
    CameraObject,
    Frame,
    FusedObject,
    NavSample,
    RadarFrame,
    Track,
)

from services.viewer.model import (
    ViewModel,
    box_status,
    json_clean,
    state_interval_counts,
    track_view,
)

T0 = 1_700_000_000_000_000_000


def _frame(index: int, heading: float = 90.0) -> Frame:
    cam = CameraFrame(
        "left",
        T0 + index,
        np.ones((20, 40), dtype=np.uint8),
        (CameraObject(0, (1.0, 2.0, 5.0, 9.0), 3), CameraObject(1, (10.0, 2.0, 15.0, 9.0), 4)),
    )
    return Frame(
        index,
        T0 + index,
        NavSample(T0 + index, 0.0, 0.0, heading),
        RadarFrame(T0 + index, np.zeros((36, 10), dtype=np.uint8), ()),
        {"left": cam},
    )


def _track(tid: int, x: float, y: float, course: float = 0.0) -> Track:
    return Track(
        tid,
        "confirmed",
        "fused",
        3,
        x,
        y,
        course,
        2.0,
        100.0,
        0.0,
        float("nan"),
        float("inf"),
        3.0,
        4,
        5,
        T0,
    )


def test_track_view_is_in_the_vessel_frame_of_its_nav() -> None:
    msg = convert.tracks_to_msg(
        [_track(4, 0.0, 100.0)], ref_lat_deg=35.0, ref_lon_deg=129.0, source="t", stamp_ns=T0
    )
    nav = convert.nav_to_msg(NavSample(T0, 0.0, 0.0, 90.0), source="t")
    view = track_view(msg.tracks[0], nav)
    # heading east, a target due north is abeam to port; its course north is 90 deg to port
    assert view["fwd_m"] == pytest.approx(0.0, abs=1e-9)
    assert view["stbd_m"] == pytest.approx(-100.0)
    assert view["rel_course_deg"] == pytest.approx(-90.0)
    assert view["vector_m"] == pytest.approx(120.0)
    assert view["cpa_m"] is None and view["tcpa_s"] is None  # non-finite on the wire -> None
    assert track_view(msg.tracks[0], None)["fwd_m"] is None


def test_box_status_only_for_the_same_frame() -> None:
    objs = (
        FusedObject("fused", 1, 1, 1, 1, 1, 0, 3, (("left", 0),), 5, 0.9),
        FusedObject("camera_only", 1, 1, 1, 1, 1, 0, 4, (("left", 1),)),
    )
    msg = convert.fused_objects_to_msg(
        objs, frame_index=3, ref_lat_deg=35.0, ref_lon_deg=129.0, source="t", stamp_ns=T0
    )
    assert box_status(msg, 3) == {("left", 0): "fused", ("left", 1): "camera_only"}
    assert box_status(msg, 4) == {}


def test_interval_counts_from_a_state_and_opaque_states() -> None:
    state = {
        "cam_u": [5.0, 15.0, 95.0, 96.0],
        "cam_inlier": [True, False, True, True],
        "width": 100,
    }
    msg = CalibStateMsg(
        source="t",
        stamp_ns=T0,
        camera="left",
        fingerprint="0123456789abcdef",
        version=1,
        state_bytes=json.dumps(state).encode(),
    )
    assert state_interval_counts(msg) == [1, 0, 0, 0, 0, 0, 0, 0, 0, 2]
    opaque = CalibStateMsg(
        source="t",
        stamp_ns=T0,
        camera="left",
        fingerprint="0123456789abcdef",
        version=1,
        state_bytes=b"\x00",
    )
    assert state_interval_counts(opaque) is None


def test_snapshot_pairs_boxes_with_their_fusion_result_and_is_strict_json() -> None:
    model = ViewModel("anytimefusion/ownship")
    for i in range(3):
        model.on_frame(convert.frame_to_msg(_frame(i), source="t"))
    fused = convert.fused_objects_to_msg(
        (FusedObject("fused", 1, 1, 1, 1, 1, 0, 3, (("left", 0),), 5, 0.9),),
        frame_index=1, ref_lat_deg=35.0, ref_lon_deg=129.0, source="t", stamp_ns=T0 + 1,
    )  # fmt: skip
    model.on_fused(fused)
    model.on_tracks(
        convert.tracks_to_msg(
            [_track(2, 0.0, 50.0)], ref_lat_deg=35.0, ref_lon_deg=129.0, source="t", stamp_ns=T0 + 1
        )
    )
    snap = model.snapshot()
    json.dumps(snap, allow_nan=False)
    assert snap["frame"]["index"] == 1  # the frame of the fusion result, not the newest
    assert [b["status"] for b in snap["frame"]["cameras"][0]["boxes"]] == ["fused", "unmatched"]
    assert [t["id"] for t in snap["tracks"]] == [2]
    assert model.radar_png(1) is not None and model.camera_png("left", 2) is not None
    assert model.camera_png("right", 2) is None
    assert json_clean({"a": [float("nan"), 1.0]}) == {"a": [None, 1.0]}


def test_snapshot_carries_the_outline_rings_of_the_frames_objects() -> None:
    model = ViewModel("anytimefusion/ownship")
    model.on_frame(convert.frame_to_msg(_frame(1), source="t"))
    ring = ((0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0), (0.0, 0.0))
    objs = (
        FusedObject("fused", 1, 1, 1, 0.5, 1, 0, 3, (("left", 0),), 5, 0.9, ring),
        FusedObject("radar_only", 1, 1, 9, 9, 1, 0, -1, (), 7),
    )
    kw = {"ref_lat_deg": 35.0, "ref_lon_deg": 129.0, "source": "t", "stamp_ns": T0 + 1}
    model.on_fused(convert.fused_objects_to_msg(objs, frame_index=1, **kw))
    outlines = model.snapshot()["frame"]["fusion"]["outlines"]
    assert outlines == [{"kind": "fused", "ring_map": [list(p) for p in ring]}]  # none: left out
    model.on_fused(convert.fused_objects_to_msg(objs, frame_index=9, **kw))  # another frame's
    assert model.snapshot()["frame"]["fusion"]["outlines"] == []


def test_wait_returns_on_change_and_on_close() -> None:
    model = ViewModel("r")
    v = model.version
    threading.Timer(0.05, lambda: model.on_alive("fusion", "a", True)).start()
    assert model.wait(v, 5.0) == v + 1
    assert model.snapshot()["services"]["fusion"]["alive"] == ["a"]
    threading.Timer(0.05, model.close).start()
    assert model.wait(model.version, 5.0) == v + 1
