"""``python -m services.fusion``: Stage IV and tracks; settings ``AF_FUSION_*``."""

import sys

from anytimefusion.runtime.service import service_main

from services.fusion.app import FusionService, FusionSettings

if __name__ == "__main__":
    sys.exit(
        service_main(
            FusionSettings,
            FusionService,
            options=("frame_depth", "score", "use_azimuth", "use_ipm", "tracks"),
            doc=__doc__,
        )
    )
