"""The calibration service: Stages I-II, hot-swappable."""
