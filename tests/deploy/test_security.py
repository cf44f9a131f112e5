"""The secure router config (deploy/zenoh/router-secure.json5) and the generated client configs,
tried for real with eclipse-zenoh routers and clients on loopback: mutual TLS, user/password and
the access-control list (key by key in test_acl.py)."""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, cast

import pytest
import zenoh
from anytimefusion.io.messages import keys
from anytimefusion.runtime.procinfo import free_port
from anytimefusion.runtime.settings import CommonSettings
from deploy_support import (
    REFUSAL_TIMEOUT_MS,
    SECRETS_MOUNT,
    ZENOH_DIR,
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
        round_trip(forger, "viewer")  # the router has handled (refused) the forger's queryable
        querier = fusion.declare_querier(key, timeout=10.0)
        wait_matched(querier)
        replies = {r.ok.payload.to_bytes() for r in querier.get() if r.ok is not None}
    assert replies == {b"store"}


def _query_reaches_store(
    secrets: Path, endpoint: str, user: str, ack_path: bool = False, kind: str = "state"
) -> bool:
    """Whether `user`'s query carrying a payload reaches a queryable declared by the store's
    identity: on a calibration key (a read, as any get), or with ``ack_path`` on the store's
    ack path of that key (a write: what runtime.durable.durable_put sends)."""
    key = f"{ROOT}/calib/cam0/{kind}"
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
        round_trip(store, "store")  # the router has the store's queryables
        # a refused query is dropped without an answer: the querier waits its timeout
        querier = writer.declare_querier(target, timeout=3.0)
        list(querier.get(parameters="ack=1", payload=f"{user}-write".encode()))
    return f"{user}-write".encode() in seen


def test_acl_ingest_and_nmea_cannot_query_calibration(secrets: Path, secure_router: str) -> None:
    assert _query_reaches_store(secrets, secure_router, "calibration")
    assert not _query_reaches_store(secrets, secure_router, "ingest")
    assert not _query_reaches_store(secrets, secure_router, "nmea")


def test_acl_shore_gets_calibration_events_only(secrets: Path, secure_router: str) -> None:
    """The shore may ask the store for the calibration events, not for the calibration."""
    assert _query_reaches_store(secrets, secure_router, "shore", kind="event")
    assert not _query_reaches_store(secrets, secure_router, "shore", kind="state")


def test_acl_readers_cannot_write_through_the_store_ack_path(
    secrets: Path, secure_router: str
) -> None:
    # the writers can; a reader of calibration (viewer, fusion) cannot; and a query on the calib
    # key itself is only a read for the store (services/store refuses a payload there)
    assert _query_reaches_store(secrets, secure_router, "calibration", ack_path=True)
    assert _query_reaches_store(secrets, secure_router, "calibration", ack_path=True, kind="event")
    assert _query_reaches_store(secrets, secure_router, "ipm", ack_path=True, kind="ipm")
    assert not _query_reaches_store(secrets, secure_router, "ipm", ack_path=True)  # not its key
    assert not _query_reaches_store(secrets, secure_router, "viewer", ack_path=True)
    assert not _query_reaches_store(secrets, secure_router, "ipm", ack_path=True, kind="event")
    assert not _query_reaches_store(secrets, secure_router, "fusion", ack_path=True)


def round_trip(session: zenoh.Session, user: str) -> None:
    """Returns once the router has handled everything ``session`` sent before (a liveliness
    query on the user's own tokens, which the router answers itself)."""
    list(session.liveliness().get(f"{ROOT}/alive/{user}/*", timeout=30.0))


def _acl() -> dict[str, Any]:
    config = load_config(ZENOH_DIR / "router-secure.json5")
    return cast(dict[str, Any], json.loads(config.get_json("access_control")))


def test_acl_denies_by_default_and_names_every_user() -> None:
    """Deny by default; every user make-test-ca.sh creates is a subject of its own (its user
    name and its certificate's common name) with a policy of its own rules."""
    acl = _acl()
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert {r["permission"] for r in acl["rules"]} == {"allow"}
    subjects = {s["id"]: s for s in acl["subjects"]}
    assert set(subjects) == set(SERVICES)
    for name, subject in subjects.items():
        assert subject["usernames"] == [name] and subject["cert_common_names"] == [name]
    rules = {r["id"] for r in acl["rules"]}
    for policy in acl["policies"]:
        assert policy["subjects"] == [policy["id"]]
        assert all(rule.startswith(policy["id"] + "-") for rule in policy["rules"])
        assert set(policy["rules"]) <= rules
    script = (ZENOH_DIR / "tls" / "make-test-ca.sh").read_text()
    default = re.search(r'SERVICES=\$\{SERVICES:-"([^"]+)"\}', script)
    assert default is not None and set(default.group(1).split()) == set(SERVICES)


def test_acl_one_writer_per_key() -> None:
    """No key expression is published by two identities; viewer and nmea publish only their
    own keys, the shore nothing; only the store declares queryables outside ``@adv``."""
    acl = _acl()
    rules = {r["id"]: r for r in acl["rules"]}
    writers: dict[str, str] = {}
    for name in SERVICES:
        rule = rules.get(f"{name}-publishes")
        for key in [] if rule is None else rule["key_exprs"]:
            assert writers.setdefault(key, name) == name, f"{key}: {writers[key]} and {name}"
            if name in ("viewer", "nmea"):
                assert key.split("/")[3] == name, key  # status/<name>, alive/<name>/* ...
    assert "shore-publishes" not in rules and "shore-declares" not in rules
    for rule in rules.values():
        ingress = rule["flows"] == ["ingress"]
        if ingress and "declare_queryable" in rule["messages"] and rule["id"] != "store-serves":
            assert all("/@adv/" in k or "/alive/" in k for k in rule["key_exprs"]), rule["id"]


def test_router_limits_message_size_to_the_payload_limit() -> None:
    config = load_config(ZENOH_DIR / "router-secure.json5")
    rx = json.loads(config.get_json("transport/link/rx"))
    limit = CommonSettings().max_payload_bytes
    assert limit < rx["max_message_size"] <= limit + (1 << 20)
