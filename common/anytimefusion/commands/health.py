"""``anytimefusion health SERVICE``: exit 0 iff a liveliness token of SERVICE exists."""

from __future__ import annotations

import argparse
import os

import zenoh

from anytimefusion.io.messages import keys
from anytimefusion.runtime.liveliness import alive_instances
from anytimefusion.runtime.session import zenoh_config
from anytimefusion.runtime.settings import DEFAULT_CONNECT

NAME = "health"
HELP = "exit 0 when a liveliness token <root>/alive/SERVICE/* exists (docker healthchecks)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("service", help="service name, e.g. fusion")
    parser.add_argument(
        "--connect",
        default=os.environ.get("AF_CONNECT", DEFAULT_CONNECT),
        help="router endpoint (default AF_CONNECT or %(default)s)",
    )
    parser.add_argument(
        "--zenoh-config",
        default=os.environ.get("AF_ZENOH_CONFIG") or None,
        help="json5 Zenoh config (TLS, credentials) under the overrides, as the services use "
        "(default AF_ZENOH_CONFIG)",
    )
    parser.add_argument("--vessel", default=os.environ.get("AF_VESSEL", keys.DEFAULT_VESSEL))
    parser.add_argument("--root", default=os.environ.get("AF_ROOT"), help="key root")
    parser.add_argument("--timeout", type=float, default=3.0, help="seconds to wait, total")
    parser.add_argument("--quiet", "-q", action="store_true")


def run(args: argparse.Namespace) -> int:
    root = args.root or keys.root(args.vessel)
    try:  # the services' config builder: the same TLS and credentials as theirs
        cfg = zenoh_config(mode="client", connect=args.connect, config_file=args.zenoh_config)
    except (zenoh.ZError, OSError, ValueError) as exc:
        if not args.quiet:
            print(f"unhealthy: Zenoh config {args.zenoh_config}: {exc}")
        return 1
    # a healthcheck must not wait for a router forever
    cfg.insert_json5("connect/timeout_ms", str(int(args.timeout * 1000)))
    try:
        session = zenoh.open(cfg)
    except zenoh.ZError as exc:
        if not args.quiet:
            print(f"unhealthy: no router at {args.connect}: {exc}")
        return 1
    try:
        found = alive_instances(session, keys.alive_all(root, args.service), args.timeout)
    finally:
        session.close()
    if not args.quiet:
        print("\n".join(found) if found else f"unhealthy: no {args.service} alive under {root}")
    return 0 if found else 1
