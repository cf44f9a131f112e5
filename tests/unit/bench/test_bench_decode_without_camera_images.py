"""``frame_from_msg(..., camera_images=False)``: the hook behind 'PNG decode only where the
image is used'. Same frame as the default except the camera images; faster."""

import numpy as np
from anytimefusion.io.messages import FrameBundleMsg, codec, convert
from anytimefusion.io.messages.limits import Limits

from benchmarks.workloads import fusion_scene


def _payload():
    sc = fusion_scene(50, 20, seed=3)
    frame = sc.frame
    rng = np.random.default_rng(0)
    cams = {
        n: type(cf)(
            cf.camera, cf.stamp_ns, rng.integers(0, 5, (540, 960), dtype=np.uint8), cf.objects
        )
        for n, cf in frame.cameras.items()
    }
    frame = type(frame)(frame.index, frame.stamp_ns, frame.nav, frame.radar, cams)
    return frame, codec.encode(convert.frame_to_msg(frame, source="t"))


def test_same_frame_but_the_camera_images():
    frame, payload = _payload()
    full = convert.frame_from_msg(codec.decode(payload, FrameBundleMsg))
    lean = convert.frame_from_msg(
        codec.decode(payload, FrameBundleMsg, Limits(decode_images=False)), camera_images=False
    )
    np.testing.assert_array_equal(lean.radar.image, full.radar.image)
    assert lean.nav == full.nav
    assert [o.object_id for o in lean.radar.objects] == [o.object_id for o in full.radar.objects]
    for name, cf in full.cameras.items():
        np.testing.assert_array_equal(cf.image, frame.cameras[name].image)
        assert lean.cameras[name].objects == cf.objects
        assert lean.cameras[name].image.shape == (0, 0)
        assert not lean.cameras[name].image.flags.writeable
