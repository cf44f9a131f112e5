"""``python -m services.store [--db PATH]``: settings from ``AF_`` / ``AF_STORE_`` variables."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from anytimefusion import bus

from services.store.app import StoreService, StoreSettings


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m services.store", description=__doc__)
    parser.add_argument("--db", help="SQLite file (AF_STORE_DB)")
    parser.add_argument("--connect", help="router endpoint (AF_CONNECT)")
    args = parser.parse_args(argv)
    overrides = {k: v for k, v in vars(args).items() if v is not None}
    settings = StoreSettings(**overrides)
    bus.configure_logging(settings.log_format, settings.log_level)
    return bus.run_service(lambda session: StoreService(settings, session), settings)


if __name__ == "__main__":
    sys.exit(main())
