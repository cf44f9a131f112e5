"""Data in and out: wire messages, the recording format and its ground truth, NMEA 0183,
the Autoferry benchmark adapter."""
