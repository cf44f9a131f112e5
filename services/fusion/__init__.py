"""The fusion service: Stage IV and tracks."""
