"""The secure router config (deploy/zenoh/router-secure.json5) and the generated client configs,
tried for real with eclipse-zenoh routers and clients on loopback: mutual TLS, user/password and
the access-control list."""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.messages import keys
from anytimefusion.runtime.procinfo import free_port
from deploy_support import (
    REFUSAL_TIMEOUT_MS,
    SECRETS_MOUNT,
    ZENOH_DIR,
    Inbox,
    apply,
    client_overrides,
    have_openssl,
    load_config,
    make_test_ca,
    opened,
    router_overrides,
    wait_matched,
)

pytestmark = pytest.mark.skipif(
    not have_openssl(), reason="openssl is not installed: make-test-ca.sh cannot make the test CA"
)

ROOT = "anytimefusion/ownship"
SERVICES = ("store", "ingest", "calibration", "ipm", "fusion", "nmea", "viewer", "shore")


@pytest.fixture(scope="module")
def secrets(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_test_ca(tmp_path_factory.mktemp("secrets"))


@pytest.fixture(scope="module")
def secure_router(secrets: Path) -> Iterator[str]:
    """The committed secure router config, its secret paths pointed at the test CA."""
    port = free_port()
    config = load_config(ZENOH_DIR / "router-secure.json5", {SECRETS_MOUNT: str(secrets)})
    apply(config, router_overrides(f"tls/127.0.0.1:{port}"))
    with opened(config):
        yield f"tls/localhost:{port}"


def client(
    secrets: Path, name: str, endpoint: str, timeout_ms: int = 3000, **changes: object
) -> zenoh.Config:
    """The generated client config of `name`, connecting to endpoint, with changes on top."""
    config = load_config(secrets / "clients" / f"{name}.json5")
    apply(config, client_overrides(endpoint, timeout_ms))
    for key, value in changes.items():
        config.insert_json5(key.replace("__", "/"), json.dumps(value))
    return config


def test_authorised_client_connects(secrets: Path, secure_router: str) -> None:
    """Within the refusal tests' timeout: their clients were refused, not just slow."""
    with opened(client(secrets, "fusion", secure_router, REFUSAL_TIMEOUT_MS)) as session:
        assert str(session.zid())


def test_client_without_certificate_is_refused(secrets: Path, secure_router: str) -> None:
    config = client(
        secrets,
        "fusion",
        secure_router,
        REFUSAL_TIMEOUT_MS,
        transport__link__tls__enable_mtls=False,
        transport__link__tls__connect_certificate=None,
        transport__link__tls__connect_private_key=None,
    )
    with pytest.raises(zenoh.ZError):
        zenoh.open(config).close()


def test_certificate_from_another_ca_is_refused(
    tmp_path: Path, secrets: Path, secure_router: str
) -> None:
    other = make_test_ca(tmp_path / "other", router_host="localhost")
    config = client(
        secrets,
        "fusion",
        secure_router,
        REFUSAL_TIMEOUT_MS,
        transport__link__tls__connect_certificate=str(other / "fusion.pem"),
        transport__link__tls__connect_private_key=str(other / "fusion-key.pem"),
    )
    with pytest.raises(zenoh.ZError):
        zenoh.open(config).close()


def test_plain_tcp_is_not_offered(secrets: Path, secure_router: str) -> None:
    port = secure_router.rsplit(":", 1)[1]
    config = zenoh.Config()
    apply(config, client_overrides(f"tcp/127.0.0.1:{port}", REFUSAL_TIMEOUT_MS))
    with pytest.raises(zenoh.ZError):
        zenoh.open(config).close()


def test_wrong_password_is_refused(secrets: Path, secure_router: str) -> None:
    config = client(
        secrets,
        "fusion",
        secure_router,
        REFUSAL_TIMEOUT_MS,
        transport__auth__usrpwd__password="wrong",
    )
    with pytest.raises(zenoh.ZError):
        zenoh.open(config).close()


def test_missing_credentials_are_refused(secrets: Path, secure_router: str) -> None:
    config = client(
        secrets,
        "fusion",
        secure_router,
        REFUSAL_TIMEOUT_MS,
        transport__auth__usrpwd__user=None,
        transport__auth__usrpwd__password=None,
    )
    with pytest.raises(zenoh.ZError):
        zenoh.open(config).close()


def _deliveries(secrets: Path, endpoint: str, puts: list[tuple[str, str]]) -> set[bytes]:
    """Each (user, key) puts a payload naming itself; returns the payloads the store received.

    Each put goes out once its publisher knows the store's subscriber. After its puts each user
    puts a marker on a key anyone may write: a session's messages arrive in order, so once
    every marker has arrived anything a user put before it would have arrived too."""
    inbox = Inbox()
    with opened(client(secrets, "store", endpoint)) as store:
        store.declare_subscriber(f"{ROOT}/**", inbox)
        users = sorted({user for user, _ in puts})
        sessions = {user: zenoh.open(client(secrets, user, endpoint)) for user in users}
        try:
            for user, key in puts:
                publisher = sessions[user].declare_publisher(key)
                wait_matched(publisher)
                publisher.put(f"{user}@{key}".encode())
            markers = set()
            for user in users:
                publisher = sessions[user].declare_publisher(f"{ROOT}/test/{user}")
                wait_matched(publisher)
                publisher.put(b"marker")
                markers.add(f"{ROOT}/test/{user}")
            assert inbox.wait_for(lambda items: markers <= {k for k, _ in items}, 60.0)
        finally:
            for s in sessions.values():
                s.close()
    return inbox.payloads()


def test_acl_only_calibration_and_ipm_write_calib(secrets: Path, secure_router: str) -> None:
    azimuth = f"{ROOT}/calib/cam0/azimuth"
    ipm = f"{ROOT}/calib/cam0/ipm"
    puts = [
        ("viewer", azimuth),
        ("ingest", azimuth),
        ("fusion", ipm),
        ("nmea", azimuth),
        ("shore", azimuth),
        ("calibration", azimuth),
        ("ipm", ipm),
        ("viewer", f"{ROOT}/status/viewer"),  # the viewer's other puts still go through
    ]
    got = _deliveries(secrets, secure_router, puts)
    assert f"calibration@{azimuth}".encode() in got
    assert f"ipm@{ipm}".encode() in got
    assert f"viewer@{ROOT}/status/viewer".encode() in got
    for user, key in puts[:5]:
        assert f"{user}@{key}".encode() not in got, f"{user}'s put on {key} was delivered"


def test_acl_only_fusion_writes_tracks(secrets: Path, secure_router: str) -> None:
    tracks = f"{ROOT}/tracks"
    puts = [(user, tracks) for user in ("calibration", "viewer", "ingest", "nmea", "fusion")]
    puts.append(("viewer", f"{ROOT}/fusion/objects"))
    got = _deliveries(secrets, secure_router, puts)
    assert got & {f"{u}@{k}".encode() for u, k in puts} == {f"fusion@{tracks}".encode()}


def test_acl_only_store_answers_calibration_queries(secrets: Path, secure_router: str) -> None:
    key = f"{ROOT}/calib/cam0/azimuth"

    def answer(name: str) -> Callable[[zenoh.Query], None]:
        def on_query(query: zenoh.Query) -> None:
            with query:
                query.reply(key, name.encode())

        return on_query

    with (
        opened(client(secrets, "store", secure_router)) as store,
        opened(client(secrets, "viewer", secure_router)) as forger,
        opened(client(secrets, "fusion", secure_router)) as fusion,
    ):
        store.declare_queryable(f"{ROOT}/calib/**", answer("store"))
        forger.declare_queryable(f"{ROOT}/calib/**", answer("forger"))
        # declared after the refused one on the same session: once fusion knows it, the router
        # has handled the forger's calibration queryable
        forger.declare_queryable(f"{ROOT}/test/forger", answer("forger"))
        wait_matched(fusion.declare_querier(f"{ROOT}/test/forger"))
        querier = fusion.declare_querier(key, timeout=10.0)
        wait_matched(querier)
        replies = {r.ok.payload.to_bytes() for r in querier.get() if r.ok is not None}
    assert replies == {b"store"}


def _query_reaches_store(secrets: Path, endpoint: str, user: str, ack_path: bool = False) -> bool:
    """Whether `user`'s query carrying a payload reaches a queryable declared by the store's
    identity: on a calibration key (a read, as any get), or with ``ack_path`` on the store's
    ack path of that key (a write: what runtime.durable.durable_put sends)."""
    key = f"{ROOT}/calib/cam0/state"
    target = keys.store_ack(ROOT, key) if ack_path else key
    seen: list[bytes] = []

    def on_query(query: zenoh.Query) -> None:
        with query:
            if query.payload is not None:
                seen.append(query.payload.to_bytes())
            query.reply(str(query.key_expr), b"ack")

    with (
        opened(client(secrets, "store", endpoint)) as store,
        opened(client(secrets, user, endpoint)) as writer,
    ):
        store.declare_queryable(f"{ROOT}/calib/**", on_query)
        store.declare_queryable(keys.store_ack_all(ROOT), on_query)
        querier = writer.declare_querier(target, timeout=10.0)
        wait_matched(querier)
        list(querier.get(parameters="ack=1", payload=f"{user}-write".encode()))
    return f"{user}-write".encode() in seen


def test_acl_ingest_and_nmea_cannot_query_calibration(secrets: Path, secure_router: str) -> None:
    assert _query_reaches_store(secrets, secure_router, "calibration")
    assert not _query_reaches_store(secrets, secure_router, "ingest")
    assert not _query_reaches_store(secrets, secure_router, "nmea")


def test_acl_readers_cannot_write_through_the_store_ack_path(
    secrets: Path, secure_router: str
) -> None:
    # the writers can; a reader of calibration (viewer, fusion) cannot; and a query on the calib
    # key itself is only a read for the store (services/store refuses a payload there)
    assert _query_reaches_store(secrets, secure_router, "calibration", ack_path=True)
    assert _query_reaches_store(secrets, secure_router, "ipm", ack_path=True)
    assert not _query_reaches_store(secrets, secure_router, "viewer", ack_path=True)
    assert not _query_reaches_store(secrets, secure_router, "fusion", ack_path=True)


def test_acl_names_every_user_where_it_must_be(secrets: Path) -> None:
    """A deny-by-user ACL is only as good as its lists: every user make-test-ca.sh creates must
    be in each 'not-…' subject unless it is the one allowed writer."""
    users = {line.split(":", 1)[0] for line in (secrets / "users.txt").read_text().split()}
    assert users == set(SERVICES)
    acl = json.loads(load_config(ZENOH_DIR / "router-secure.json5").get_json("access_control"))
    subjects = {s["id"]: set(s["usernames"]) for s in acl["subjects"]}
    allowed = {
        "not-calibration-writers": {"calibration", "ipm"},
        "not-calibration-servers": {"store"},
        "not-track-writers": {"fusion"},
    }
    assert subjects["not-calibration-readers"] == {"ingest", "nmea"}
    for subject, writers in allowed.items():
        assert subjects[subject] == users - writers, subject
    script = (ZENOH_DIR / "tls" / "make-test-ca.sh").read_text()
    default = re.search(r'SERVICES=\$\{SERVICES:-"([^"]+)"\}', script)
    assert default is not None and set(default.group(1).split()) == set(SERVICES)
