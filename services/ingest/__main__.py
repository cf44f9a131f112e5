"""``python -m services.ingest --recording DIR [--speed N|max]``; settings ``AF_INGEST_*``."""

import sys

from anytimefusion.runtime.service import service_main

from services.ingest.app import IngestService, IngestSettings

#: the settings that are also flags
OPTIONS = (
    *("recording", "preset", "seed", "record_to", "speed", "nmea_udp", "wait_ready"),
    *("max_frames", "max_in_flight", "loop", "exit_when_done"),
)

if __name__ == "__main__":
    sys.exit(service_main(IngestSettings, IngestService, options=OPTIONS, doc=__doc__))
