"""The ingest service: recordings, the simulator and NMEA navigation onto the bus."""
