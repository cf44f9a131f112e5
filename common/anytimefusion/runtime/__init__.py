"""The service runtime over Zenoh: session and config, pub/sub helpers, liveliness, health,
settings."""
