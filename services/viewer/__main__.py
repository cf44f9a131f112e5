"""``python -m services.viewer``: the live web viewer; settings ``AF_VIEWER_*``
(``--host``, ``--port``)."""

import sys

from anytimefusion.runtime.service import service_main

from services.viewer.app import ViewerService, ViewerSettings

if __name__ == "__main__":
    sys.exit(service_main(ViewerSettings, ViewerService, options=("host", "port"), doc=__doc__))
