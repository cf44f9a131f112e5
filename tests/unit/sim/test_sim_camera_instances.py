"""Camera objects are instances: a box bounds its own object's pixels only."""

import numpy as np
from anytimefusion.method.frames import CameraClass, CameraIntrinsics
from anytimefusion.sim.camera import LAND_ID, CameraRenderer
from anytimefusion.sim.scenario import CameraSegSpec


def test_touching_ships_get_their_own_boxes():
    intr = CameraIntrinsics(64, 48, 30.0, 30.0, 32.0, 24.0, (0.0, 0.0, 0.0, 0.0), "fisheye")
    cam = CameraRenderer("c", intr, (0.0, 0.0, 5.0), 0.0, 0.0, 0.0)
    ids = np.zeros((48, 64), np.int32)
    ids[10:20, 5:40] = 7  # a far ship
    ids[18:30, 20:30] = 9  # a nearer boat in front of it, touching
    ids[35:40, 50:60] = LAND_ID
    background = np.full((48, 64), int(CameraClass.SEA), np.uint8)
    class_of = {LAND_ID: int(CameraClass.LAND), 7: int(CameraClass.SHIP), 9: int(CameraClass.SHIP)}
    seg = CameraSegSpec(
        miss_area_px=(0.0, 0.0),
        confusion_prob=0.0,
        small_confusion_prob=0.0,
        false_per_frame=0.0,
        min_object_px=3,
    )
    shot = cam._segment(ids, background, class_of, seg, np.random.default_rng(0))
    boxes = {shot.source[o.object_id]: o.box_uv for o in shot.objects}
    assert boxes == {7: (5.0, 10.0, 40.0, 20.0), 9: (20.0, 18.0, 30.0, 30.0)}
