"""The compose run of test_compose_run.py with deploy/compose/secure.yml on top: the router on
deploy/zenoh/router-secure.json5 (mutual TLS, user/password, ACL), each service with its own
generated identity, exactly as an operator would run make-test-ca.sh and the override. The
authorised services still produce tracks; a client without a certificate cannot connect; an
unauthorised put on <root>/calib/** does not reach the store."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from anytimefusion.runtime.procinfo import free_port
from compose_run import ORDER, ComposeRun
from deploy_support import (
    REFUSAL_TIMEOUT_MS,
    REPO,
    SECRETS_MOUNT,
    apply,
    client_overrides,
    have_openssl,
    load_config,
    make_test_ca,
    opened,
    wait_matched,
)

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(not have_openssl(), reason="openssl is not installed (make-test-ca.sh)"),
]

ROOT = "anytimefusion/ownship"


@pytest.fixture(scope="module")
def secure_stack(
    tmp_path_factory: pytest.TempPathFactory, recording: Path
) -> Iterator[tuple[ComposeRun, Path]]:
    tmp = tmp_path_factory.mktemp("secure")
    # as an operator does it: certificates for the container paths and the router name
    secrets = make_test_ca(tmp / "secrets", router_host="router", mount_dir=SECRETS_MOUNT)
    run = ComposeRun(
        tmp / "run",
        [REPO / "docker-compose.yml", REPO / "deploy" / "compose" / "secure.yml"],
        shell_env={"AF_RECORDING_DIR": str(recording)},
        replace_sources={"./deploy/zenoh/tls/out": secrets},
        extra_env={
            "ingest": {"AF_INGEST_LOOP": "true", "AF_INGEST_SPEED": "4"},
            "nmea": {"AF_NMEA_PORT": "9"},
            "viewer": {"AF_VIEWER_PORT": str(free_port())},
        },
    )
    run.start_router()
    try:
        for name in ORDER:
            run.start(name)
        yield run, secrets
    finally:
        run.stop_all()
        print(f"router used: {run.router_kind}")
        print(run.logs())


def identity(
    run: ComposeRun, secrets: Path, user: str, timeout_ms: int = 3000, **changes: object
) -> zenoh.Config:
    """The generated client config of `user`, pointed at this run's router."""
    config = load_config(secrets / "clients" / f"{user}.json5", {SECRETS_MOUNT: str(secrets)})
    apply(config, client_overrides(f"tls/localhost:{run.router_port}", timeout_ms))
    for key, value in changes.items():
        config.insert_json5(key, json.dumps(value))
    return config


class Keys:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.samples: list[tuple[str, bytes]] = []

    def __call__(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.samples.append((str(sample.key_expr), sample.payload.to_bytes()))

    def wait(self, pred: object, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if pred(list(self.samples)):  # type: ignore[operator]
                    return True
            time.sleep(0.1)
        return False


def test_authorised_services_produce_tracks(secure_stack: tuple[ComposeRun, Path]) -> None:
    run, secrets = secure_stack
    seen = Keys()
    with opened(identity(run, secrets, "viewer")) as app:
        app.declare_subscriber(f"{ROOT}/tracks", seen)
        assert seen.wait(lambda s: len(s) >= 3, 90.0), run.logs()
    dead = [n for n, p in run.procs.items() if not p.alive()]
    assert not dead, f"exited: {dead}\n{run.logs()}"


def test_client_without_certificate_cannot_connect(secure_stack: tuple[ComposeRun, Path]) -> None:
    run, secrets = secure_stack
    config = identity(
        run,
        secrets,
        "viewer",
        REFUSAL_TIMEOUT_MS,
        **{
            "transport/link/tls/enable_mtls": False,
            "transport/link/tls/connect_certificate": None,
            "transport/link/tls/connect_private_key": None,
        },
    )
    with pytest.raises(zenoh.ZError):
        zenoh.open(config).close()
    plain_tcp = client_overrides(f"tcp/127.0.0.1:{run.router_port}", REFUSAL_TIMEOUT_MS)
    plain = apply(zenoh.Config(), plain_tcp)
    with pytest.raises(zenoh.ZError):
        zenoh.open(plain).close()


def test_unauthorised_calibration_put_does_not_reach_the_store(
    secure_stack: tuple[ComposeRun, Path],
) -> None:
    """The store reports every calibration value it rejects on <root>/errors/store. A bad
    value put by the viewer's identity is never reported (it never arrived); the same put by
    the calibration identity is (so the store would have told).

    Order, not time, makes the negative meaningful: the intruder's put goes out once its
    publisher knows the store's subscriber, then a marker on the same session; the control put
    goes out once the marker has come back, so the router had handled the intruder's put
    before it, and the store would have reported the intruder's value before the control's."""
    run, secrets = secure_stack
    errors = Keys()
    with (
        opened(identity(run, secrets, "viewer")) as watcher,
        opened(identity(run, secrets, "viewer")) as intruder,
        opened(identity(run, secrets, "calibration")) as control,
    ):
        watcher.declare_subscriber(f"{ROOT}/errors/store", errors)
        # the marker goes where the viewer's identity may write and read: its own status
        watcher.declare_subscriber(f"{ROOT}/status/viewer", errors)

        def control_reported(name: str) -> None:
            publisher = control.declare_publisher(f"{ROOT}/calib/{name}/azimuth")
            wait_matched(publisher)
            publisher.put(b"not a message")
            assert errors.wait(lambda s: any(f"calib/{name}".encode() in p for _, p in s), 60.0), (
                f"the store reported nothing for the control put {name}\n" + run.logs()
            )

        control_reported("control-before")  # the store's reports reach the watcher
        forged = intruder.declare_publisher(f"{ROOT}/calib/intruder/azimuth")
        wait_matched(forged)
        forged.put(b"forged")
        marker = intruder.declare_publisher(f"{ROOT}/status/viewer")
        wait_matched(marker)
        marker.put(b"intruder-marker")
        assert errors.wait(lambda s: any(p == b"intruder-marker" for _, p in s), 60.0)
        control_reported("control-after")
    with errors.lock:
        assert not any(b"calib/intruder" in p for _, p in errors.samples)


def test_healthchecks_pass_under_tls(secure_stack: tuple[ComposeRun, Path]) -> None:
    run, _ = secure_stack
    result = run.healthcheck("fusion")  # one is enough to show the gap; each try costs ~3 s
    assert result.returncode == 0, (result.stdout, result.stderr)
