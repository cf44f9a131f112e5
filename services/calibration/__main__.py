"""``python -m services.calibration``: Stages I-II; settings ``AF_CALIBRATION_*``."""

import sys

from anytimefusion.runtime.service import service_main

from services.calibration.app import CalibrationService, CalibrationSettings

if __name__ == "__main__":
    sys.exit(
        service_main(
            CalibrationSettings,
            CalibrationService,
            options=("frame_depth", "grace_s", "strategy", "resume"),
            doc=__doc__,
        )
    )
