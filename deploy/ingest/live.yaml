# Ingest source "live": ownship navigation as NMEA 0183 over UDP on port 10110 of the container
# (docker-compose.yml publishes it on the host as AF_INGEST_NMEA_PORT). The project has no live
# camera/radar drivers yet: the sensor frames come from the simulator as a stand-in, and a
# sensor driver replaces `preset` when one exists.
nmea_udp: "0.0.0.0:10110"
preset: set1
exit_when_done: false
