"""Fleet: two vessel routers (deploy/zenoh/router.json5) joined by a shore router
(deploy/zenoh/shore-router.json5), real eclipse-zenoh routers on loopback. One subscriber on
the shore sees the tracks of both vessels, because the vessel name is in the key."""

from __future__ import annotations

import contextlib
import time

import zenoh
from anytimefusion.runtime.procinfo import free_port
from deploy_support import (
    ZENOH_DIR,
    Inbox,
    apply,
    client_overrides,
    load_config,
    opened,
    router_overrides,
)

VESSELS = ("vessel-a", "vessel-b")


def test_shore_subscriber_sees_every_vessel() -> None:
    ports = {v: free_port() for v in VESSELS}
    shore_port = free_port()
    with contextlib.ExitStack() as stack:
        for vessel in VESSELS:
            config = load_config(ZENOH_DIR / "router.json5")
            apply(config, router_overrides(f"tcp/127.0.0.1:{ports[vessel]}"))
            stack.enter_context(opened(config))
        shore = load_config(ZENOH_DIR / "shore-router.json5")
        vessel_endpoints = [f"tcp/127.0.0.1:{ports[v]}" for v in VESSELS]
        apply(shore, router_overrides(f"tcp/127.0.0.1:{shore_port}", connect=vessel_endpoints))
        stack.enter_context(opened(shore))

        # An app on shore, and one fusion stand-in per vessel, each a client of its own router.
        app = stack.enter_context(
            opened(apply(zenoh.Config(), client_overrides(f"tcp/127.0.0.1:{shore_port}")))
        )
        inbox = Inbox()
        app.declare_subscriber("anytimefusion/*/tracks", inbox)
        publishers = {}
        for vessel in VESSELS:
            client = apply(zenoh.Config(), client_overrides(f"tcp/127.0.0.1:{ports[vessel]}"))
            session = stack.enter_context(opened(client))
            publishers[vessel] = session.declare_publisher(f"anytimefusion/{vessel}/tracks")

        wanted = {f"anytimefusion/{v}/tracks" for v in VESSELS}
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not wanted <= inbox.keys():
            for vessel, pub in publishers.items():
                pub.put(f"tracks of {vessel}".encode())
            inbox.wait_for(lambda items: wanted <= {k for k, _ in items}, 0.2)
        for pub in publishers.values():
            pub.undeclare()

    assert inbox.keys() == wanted
    assert {b"tracks of vessel-a", b"tracks of vessel-b"} <= inbox.payloads()
