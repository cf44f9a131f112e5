"""Eq. 10 metric definitions (DESIGN 4.8) on hand-made frames."""

from __future__ import annotations

import math

from anytimefusion.evaluation.metrics import Counts, count_frame, paper_row
from anytimefusion.io.truth import CameraObjectTruth, FrameTruth, OwnshipTruth


def truth(cam_objs: dict[int, int | None], radar: dict[int, int | None]) -> FrameTruth:
    """Camera 'left' objects -> physical id; radar objects -> physical id."""
    return FrameTruth(
        index=0,
        stamp_ns=0,
        ownship=OwnshipTruth(0.0, 0.0, 0.0, 0.0, 0.0),
        objects=(),
        camera_objects={
            "left": {cid: CameraObjectTruth(pid, 0.0, 100.0) for cid, pid in cam_objs.items()}
        },
        radar_objects=radar,
    )


def test_success():
    t = truth({1: 10}, {5: 10})
    c = count_frame([("left", 1, 5, 0.9)], t)
    assert (c.successes, c.id_switch, c.fp, c.fn, c.gt_pairs) == (1, 0, 0, 0, 1)
    assert c.accuracy == 1.0 and c.precision == 1.0 and c.f1 == 1.0


def test_split_radar_return_of_the_same_object_is_a_success():
    t = truth({1: 10}, {5: 10, 6: 10})  # two radar objects of one ship; gt pair is (1, 5)
    c = count_frame([("left", 1, 6)], t)
    assert (c.successes, c.id_switch, c.fn) == (1, 0, 0)


def test_id_switch():
    t = truth({1: 10}, {5: 10, 7: 11})
    c = count_frame([("left", 1, 7)], t)
    assert (c.successes, c.id_switch, c.fp, c.fn) == (0, 1, 0, 0)
    # fused with clutter (no physical object) is an ID switch too: the camera object had a partner
    c2 = count_frame([("left", 1, 8)], truth({1: 10}, {5: 10, 8: None}))
    assert (c2.id_switch, c2.fn) == (1, 0)


def test_false_positive_for_a_camera_object_without_partner():
    # false detection (no physical object) and an object the radar does not see
    t = truth({1: None, 2: 12}, {5: None, 6: 13})
    c = count_frame([("left", 1, 5), ("left", 2, 6)], t)
    assert (c.successes, c.id_switch, c.fp, c.fn, c.gt_pairs) == (0, 0, 2, 0, 0)
    assert math.isnan(c.accuracy)


def test_false_negative():
    t = truth({1: 10, 2: 11}, {5: 10, 6: 11})
    c = count_frame([("left", 1, 5)], t)
    assert (c.successes, c.fn, c.gt_pairs) == (1, 1, 2)
    assert c.accuracy == 0.5
    assert c.precision == 1.0
    assert abs(c.f1 - 2 * 0.5 / 1.5) < 1e-12


def test_counts_add_up_over_frames():
    a = Counts(1, 2, 3, 4, 10, 6)
    b = Counts(1, 0, 0, 1, 2, 1)
    assert a + b == Counts(2, 2, 3, 5, 12, 7)


def test_paper_rows():
    full = paper_row("set1", "error_polygon", True, True)
    assert full is not None and full["successes"] == 145 and full["gt_pairs"] == 147
    assert paper_row("set2", "azimuth", True, True)["fp"] == 89  # type: ignore[index]
    assert paper_row("set1", "euclidean", False, True) is None
