"""Stage IV leaves a camera object unfused when its waterline is hidden behind land."""

from __future__ import annotations

import numpy as np
from anytimefusion.method.frames import CameraClass, CameraFrame, CameraObject
from anytimefusion.method.fusion import fuse
from anytimefusion.method.fusion.rays import waterline_on_land
from test_fusion_stage4 import RADAR, box_for, camera, exact_models, frame_with, radar_blob, sensors


def test_waterline_on_land_reads_the_row_below_the_box():
    image = np.full((10, 20), CameraClass.SEA, np.uint8)
    image[6, 0:8] = CameraClass.LAND
    boxes = np.array([[0.0, 2.0, 6.0, 6.0], [10.0, 2.0, 16.0, 6.0], [0.0, 2.0, 6.0, 10.0]])
    # land below the first box; sea below the second; the third reaches the image bottom
    assert waterline_on_land(image, boxes).tolist() == [True, False, False]


def test_object_behind_land_is_not_fused_with_a_return_on_its_bearing():
    cam = camera("fwd", 0.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    blob = radar_blob(image, 1, 9.0, 12.0, 200.0, 210.0)
    box = box_for(cam, 10.5, 201.0, 8.0, 4.0)
    models, ipm = exact_models(cam)
    obj = CameraObject(1, box, int(CameraClass.SHIP))
    frame = frame_with(image, [blob], {"fwd": [obj]})
    assert [(o, r) for _, o, r, _ in fuse(frame, sensors(cam), models, ipm).pairs] == [(1, 1)]
    # the same box resting on land in the image: its bottom is the land's skyline
    labels = np.full((720, 1280), CameraClass.SEA, np.uint8)
    labels[int(np.floor(box[3])) :, :] = CameraClass.LAND
    on_land = frame_with(image, [blob], {})
    on_land.cameras["fwd"] = CameraFrame("fwd", 0, labels, (obj,))
    res = fuse(on_land, sensors(cam), models, ipm)
    assert res.pairs == ()
    assert sorted(o.kind for o in res.objects) == ["camera_only", "radar_only"]
