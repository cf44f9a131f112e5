"""The shipped access-control list (deploy/zenoh/router-secure.json5), identity by identity and
key by key, against a real router process: every identity opens its session with its own
certificate and password, subscribes to every key and puts on every key; what arrives where is
compared with the intended table (:data:`WRITES`, :data:`READS`). The table of what was
observed is printed and written to ``acl-table.md`` in the test's tmp dir.

A refused message leaves no trace, so nothing here waits for an absence: after its puts each
writer makes a round trip to the router (a liveliness query, answered by the router after it
has handled everything the session sent before), then each reader waits for a sentinel put on
a key it may read. The router forwards in order on a link, so once a reader has its sentinel
everything sent to it before has arrived."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import zenoh
from anytimefusion.runtime.procinfo import free_port
from deploy_support import (
    REFUSAL_TIMEOUT_MS,
    SECRETS_MOUNT,
    ZENOH_DIR,
    apply,
    client_overrides,
    have_openssl,
    load_config,
    make_test_ca,
)

pytestmark = pytest.mark.skipif(
    not have_openssl(), reason="openssl is not installed: make-test-ca.sh cannot make the test CA"
)

ROOT = "anytimefusion/ownship"
ROUTER_PROC = Path(__file__).with_name("router_proc.py")
SERVICES = ("store", "ingest", "calibration", "ipm", "fusion", "nmea", "viewer")
IDENTITIES = (*SERVICES, "shore")


def _own(service: str) -> list[str]:
    return [f"status/{service}", f"errors/{service}", f"lockstep/{service}"]


#: the one writer of each key (under the root); every service also writes its own status,
#: errors and lockstep keys (:func:`_own`) and nothing else
WRITES: dict[str, list[str]] = {
    "ingest": ["frame", "nav", "sensors", "chart"],
    "calibration": ["calib/cam0/azimuth", "calib/cam0/state", "calib/cam0/event"],
    "ipm": ["calib/cam0/ipm"],
    "fusion": ["fusion/objects", "tracks", "state/fusion/tracker"],
}
#: what each identity may subscribe to (key expressions under the root)
READS: dict[str, list[str]] = {
    "store": ["sensors", "calib/**", "chart/**", "state/**"],
    "ingest": ["lockstep/*"],
    "calibration": ["frame", "sensors", "chart", "calib/*/azimuth", "calib/*/state", "lockstep/*"],
    "ipm": ["frame", "sensors", "calib/*/azimuth", "calib/*/ipm", "lockstep/*"],
    "fusion": [
        "frame", "sensors", "chart", "calib/*/azimuth", "calib/*/ipm", "state/**", "lockstep/*",
    ],
    "nmea": ["tracks"],
    "viewer": [
        "frame", "sensors", "calib/**", "fusion/objects", "tracks", "status/*", "errors/*",
    ],
    "shore": ["tracks", "fusion/objects", "calib/*/event", "status/*"],
}  # fmt: skip
#: concrete keys each identity puts on and subscribes to
KEYS = [
    *(k for ks in WRITES.values() for k in ks),
    *(k for s in SERVICES for k in _own(s)),
]
#: wildcard subscriptions tried besides the keys (nothing is put on them), each on a session of
#: its own: a session hands what it receives to all its matching subscribers
PATTERNS = ["calib/**", "status/*", "**"]
#: where each reader's sentinel comes from: a key it reads, under another vessel's root (so
#: that no subscription under ROOT matches the sentinel)
SENTINEL_ROOT = "anytimefusion/sentinel"
SENTINEL = {
    "store": "calib/cam0/azimuth",
    "ingest": "lockstep/calibration",
    "calibration": "frame",
    "ipm": "frame",
    "fusion": "frame",
    "nmea": "tracks",
    "viewer": "frame",
    "shore": "tracks",
}


def writer_of(key: str) -> str:
    for service in SERVICES:
        if key in WRITES.get(service, []) or key in _own(service):
            return service
    raise AssertionError(f"no writer for {key}")


def may_read(identity: str, key: str) -> bool:
    return any(
        zenoh.KeyExpr(f"{ROOT}/{p}").includes(zenoh.KeyExpr(f"{ROOT}/{key}"))
        for p in READS[identity]
    )


def liveliness_key(identity: str) -> str:
    """A key ``identity`` may ask the liveliness of (its own token; the shore: every token)."""
    return f"{ROOT}/alive/{'*' if identity == 'shore' else identity}/*"


class Received:
    """The payloads each subscription of one session got, and whether its sentinel came."""

    def __init__(self, session: zenoh.Session, identity: str, subs: list[str]) -> None:
        self.lock = threading.Lock()
        self.got: dict[str, set[str]] = {}
        self.done = threading.Event()
        for sub in subs:
            session.declare_subscriber(f"{ROOT}/{sub}", self.on(sub))
        sentinel = f"{SENTINEL_ROOT}/{SENTINEL[identity]}"
        session.declare_subscriber(sentinel, lambda _: self.done.set())

    def on(self, sub: str) -> Callable[[zenoh.Sample], None]:
        def callback(sample: zenoh.Sample) -> None:
            with self.lock:
                self.got.setdefault(sub, set()).add(sample.payload.to_bytes().decode())

        return callback

    def from_(self, sub: str) -> set[str]:
        with self.lock:
            return set(self.got.get(sub, set()))


@pytest.fixture(scope="module")
def secrets(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_test_ca(tmp_path_factory.mktemp("acl-secrets"))


@pytest.fixture(scope="module")
def router(secrets: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The committed secure router config in a router process of its own, its secret paths
    pointed at the test CA; yields the endpoint clients connect to."""
    tmp = tmp_path_factory.mktemp("acl-router")
    config = tmp / "router-secure.json5"
    text = (ZENOH_DIR / "router-secure.json5").read_text()
    config.write_text(text.replace(SECRETS_MOUNT, str(secrets)))
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("AF_")}
    proc = subprocess.Popen(
        [sys.executable, str(ROUTER_PROC), str(config), f"tls/127.0.0.1:{port}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=env,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()  # "ready", or the error it died of (EOF)
        assert line.strip() == b"ready", line + proc.stdout.read()
        yield f"tls/localhost:{port}"
    finally:
        proc.terminate()
        proc.wait(20)


def client(secrets: Path, name: str, endpoint: str, timeout_ms: int = 10_000) -> zenoh.Config:
    config = load_config(secrets / "clients" / f"{name}.json5")
    return apply(config, client_overrides(endpoint, timeout_ms))


def round_trip(session: zenoh.Session, identity: str) -> None:
    """Returns once the router has handled everything ``session`` sent before."""
    list(session.liveliness().get(liveliness_key(identity), timeout=30.0))


def observe(secrets: Path, endpoint: str) -> dict[tuple[str, str], Received]:
    """Every identity subscribes to every key on one session and to each pattern on a session
    of its own, and puts on every key from another one (a session hands its own puts to its
    own subscribers without the router). Returns what (identity, key or pattern) got."""
    opened: list[tuple[str, zenoh.Session]] = []

    def session(name: str) -> zenoh.Session:
        opened.append((name, zenoh.open(client(secrets, name, endpoint))))
        return opened[-1][1]

    try:
        listeners = [(name, KEYS, Received(session(name), name, KEYS)) for name in IDENTITIES]
        listeners += [
            (name, [p], Received(session(name), name, [p])) for name in IDENTITIES for p in PATTERNS
        ]
        writers = {name: session(name) for name in IDENTITIES}
        for name, s in opened:
            round_trip(s, name)  # every subscription is declared, or refused
        block = zenoh.CongestionControl.BLOCK
        for name, s in writers.items():
            for key in KEYS:
                s.put(f"{ROOT}/{key}", name.encode(), congestion_control=block)
            round_trip(s, name)  # every put is forwarded, or refused
        for name in IDENTITIES:
            key = SENTINEL[name]
            s = writers[writer_of(key)]
            s.put(f"{SENTINEL_ROOT}/{key}", b"sentinel", congestion_control=block)
        for name, subs, listener in listeners:
            assert listener.done.wait(60.0), f"{name} ({subs[0]}...) never got its sentinel"
        return {(name, sub): listener for name, subs, listener in listeners for sub in subs}
    finally:
        for _, s in opened:
            s.close()


def table(received: dict[tuple[str, str], Received]) -> list[str]:
    """Markdown: one row per key, one column per identity; ``P`` its put arrived, ``S`` its
    subscription received the writer's put, ``-`` refused."""
    head = ["key", *IDENTITIES]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key in (*KEYS, *PATTERNS):
        arrived = set().union(*(received[n, key].from_(key) for n in IDENTITIES))
        cells = []
        for name in IDENTITIES:
            put = "P" if name in arrived else "-"
            sub = "S" if received[name, key].from_(key) else "-"
            cells.append(put + sub if key in KEYS else sub)
        lines.append(f"| `{key}` | " + " | ".join(cells) + " |")
    return lines


def test_acl_key_by_key(secrets: Path, router: str, tmp_path: Path) -> None:
    """Each subscription gets the puts of exactly the one writer of each key it may read; a
    put of anyone else reaches nobody (nav has no reader on the vessel: nobody's put on it
    arrives anywhere)."""
    received = observe(secrets, router)
    lines = table(received)
    (tmp_path / "acl-table.md").write_text("\n".join(lines) + "\n")
    print("\n" + "\n".join(lines))
    wrong = []
    for sub in (*KEYS, *PATTERNS):
        pattern = zenoh.KeyExpr(f"{ROOT}/{sub}")
        for name in IDENTITIES:
            got = received[name, sub].from_(sub)
            want = set()
            if may_read(name, sub):
                want = {
                    writer_of(k)
                    for k in KEYS
                    if may_read(name, k) and pattern.includes(zenoh.KeyExpr(f"{ROOT}/{k}"))
                }
            if got != want:
                wrong.append(f"{name} subscribed to {sub} got puts of {sorted(got)}, not {want}")
    assert not wrong, "\n".join(wrong)


def test_anonymous_client_is_refused(router: str) -> None:
    """No certificate and no password: the TLS handshake fails, the session never opens."""
    config = apply(zenoh.Config(), client_overrides(router, REFUSAL_TIMEOUT_MS))
    with pytest.raises(zenoh.ZError):
        zenoh.open(config).close()
