"""``python -m services.nmea``: tracks -> NMEA 0183 TTM/TLL over UDP; settings ``AF_NMEA_*``."""

import sys

from anytimefusion.runtime.service import service_main

from services.nmea.app import NmeaService, NmeaSettings

if __name__ == "__main__":
    options = ("host", "port", "talker", "tll", "tentative")
    sys.exit(service_main(NmeaSettings, NmeaService, options=options, doc=__doc__))
