"""``frame_from_msg(..., camera_images=False)``: the hook behind 'PNG decode only where the
image is used' (issue 9). Same frame as the default except the camera images; faster."""

import time

import numpy as np
from anytimefusion.bench.workloads import fusion_scene
from anytimefusion.io.messages import FrameBundleMsg, codec, convert
from anytimefusion.io.messages.limits import Limits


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


def test_without_camera_images_is_faster():
    _, payload = _payload()

    def best(fn):
        times = []
        for _ in range(7):
            t0 = time.thread_time()
            fn()
            times.append(time.thread_time() - t0)
        return min(times)

    full = best(lambda: convert.frame_from_msg(codec.decode(payload, FrameBundleMsg)))
    lean = best(
        lambda: convert.frame_from_msg(
            codec.decode(payload, FrameBundleMsg, Limits(decode_images=False)),
            camera_images=False,
        )
    )
    assert lean < full  # CPU time, best of 7: robust to load
