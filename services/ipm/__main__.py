"""``python -m services.ipm``: Stage III; settings ``AF_IPM_*``."""

import sys

from anytimefusion.runtime.service import service_main

from services.ipm.app import IpmService, IpmSettings

if __name__ == "__main__":
    sys.exit(
        service_main(
            IpmSettings,
            IpmService,
            options=("frame_depth", "seed", "full_every"),
            doc=__doc__,
        )
    )
