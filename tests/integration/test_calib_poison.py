"""A poisoned calibration on the bus: a schema-valid azimuth model that maps every column to
90 deg (version 1000000, source "evil-client") is rejected with a reason by the store, ipm and
fusion; the store keeps the good model, ipm goes on with every frame, and fusion fuses the
same objects on the same frames as without the poison."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.messages import AzimuthModelMsg, FusedObjectsMsg, convert, encode, keys
from anytimefusion.io.recording import open_recording
from anytimefusion.method import calibration
from anytimefusion.runtime.durable import durable_put
from anytimefusion.runtime.pubsub import decode_sample, get_samples
from svc_helpers import Launcher, decode_error, decode_status

pytestmark = pytest.mark.integration

#: fusion acknowledges every frame (lockstep) and uses the azimuth models only
FUSION_ENV = {"AF_LOCKSTEP": "fusion", "AF_FUSION_USE_IPM": "false"}
CONSUMERS = ("store", "ipm", "fusion")


def _left_fused(samples: list[zenoh.Sample]) -> dict[int, int]:
    """Per frame: the fused objects that came from the left camera."""
    out: Counter[int] = Counter()
    for s in samples:
        msg = decode_sample(s, FusedObjectsMsg)
        out[msg.frame_index] += sum(
            o.kind == "fused" and any(r.camera == "left" for r in o.camera_refs)
            for o in msg.objects
        )
    return dict(out)


def test_poisoned_model_is_rejected_everywhere_and_changes_nothing(
    launcher: Launcher,
    client: zenoh.Session,
    root: str,
    tmp_path: Path,
    short_recording: Path,
    watch,
) -> None:
    rec = open_recording(short_recording)
    n = len(rec)
    left = rec.sensors.camera("left")
    fp = calibration.camera_fingerprint(rec.sensors.vessel, left)
    key = keys.calib_azimuth(root, "left")
    good = convert.azimuth_model_to_msg(
        calibration.naive_model(left), version=1, fingerprint=fp, source="test", stamp_ns=1
    )
    poison = AzimuthModelMsg(
        source="evil-client",
        stamp_ns=2,
        camera="left",
        fingerprint=fp,
        version=1_000_000,
        width=left.intrinsics.width,
        coeffs=(0.0, 90.0),
    )
    errors = {s: watch(keys.errors(root, s)) for s in CONSUMERS}
    ipm_status = watch(keys.status(root, "ipm"))
    launcher.start("store", env={"AF_STORE_DB": str(tmp_path / "s.sqlite")})
    assert durable_put(client, key, encode(good)) == 1

    def run(poisoned: bool) -> dict[int, int]:
        fused = watch(keys.fusion_objects(root))
        fusion = launcher.start("fusion", env=FUSION_ENV)
        ingest = ("--recording", str(short_recording), "--speed", "4" if poisoned else "max")
        launcher.start("ingest", *ingest, env={"AF_LOCKSTEP": "fusion"}, wait=False)
        if poisoned:
            fused.wait_count(3, 60)  # mid-run, the model in use
            assert durable_put(client, key, encode(poison), timeout_s=3.0) is None
            for service, w in errors.items():
                w.wait(
                    lambda ss: any("not increasing" in decode_error(s).reason for s in ss),
                    30,
                    f"{service} to reject the poisoned model",
                )
        fused.wait_count(n, 90)
        fusion.terminate()
        return _left_fused(fused.samples)

    clean = run(poisoned=False)
    launcher.start("ipm")
    poisoned = run(poisoned=True)

    assert sorted(clean) == sorted(poisoned) == list(range(n))
    assert sum(clean.values()) > 0, "the left camera fuses nothing even with the good model"
    assert poisoned == clean
    # the store kept the good model only
    stored = [decode_sample(s, AzimuthModelMsg) for s in get_samples(client, f"{key}?history=all")]
    assert [(m.version, m.source) for m in stored] == [(1, "test")]
    # ipm rejected the model, not the frames: it went on to the last frame with no other error
    ipm_reasons = [decode_error(s).reason for s in errors["ipm"].samples]
    assert ipm_reasons and all("azimuth of left" in r for r in ipm_reasons), ipm_reasons
    ipm_status.wait(
        lambda ss: any(
            (m := decode_status(s)).counters.get("last_seq") == n - 1
            and m.counters.get("calib_rejected", 0) >= 1
            for s in ss
        ),
        60,
        "ipm to reach the last frame",
    )
    fusion_reasons = [decode_error(s).reason for s in errors["fusion"].samples]
    assert all("azimuth of left" in r for r in fusion_reasons), fusion_reasons
    print(f"left fused per run: {sum(clean.values())} clean, {sum(poisoned.values())} poisoned")
