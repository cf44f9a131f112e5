"""Live viewer: a web page with the PPI, tracks, camera images and calibration status."""
