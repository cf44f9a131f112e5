"""The IPM service: Stage III."""
