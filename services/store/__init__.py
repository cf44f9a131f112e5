"""The store service: SQLite-backed Zenoh storage for calibration and chart keys."""
