"""``python -m services.store [--db PATH]``: settings from ``AF_`` / ``AF_STORE_`` variables."""

import sys

from anytimefusion.runtime.service import service_main

from services.store.app import StoreService, StoreSettings

if __name__ == "__main__":
    sys.exit(service_main(StoreSettings, StoreService, options=("db",), doc=__doc__))
