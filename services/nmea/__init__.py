"""NMEA bridge: confirmed tracks as TTM/TLL over UDP, as an ARPA radar feeds a chart plotter."""
