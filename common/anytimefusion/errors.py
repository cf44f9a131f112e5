"""The one exception tree of the project.

``AnytimeFusionError`` is the documented root. The core raises these; a service shell catches
them at one place per message, reports the reason on ``<root>/errors/<service>`` and carries on.
Anything that is not an ``AnytimeFusionError`` (or ``NotReady``) is a bug: the shell logs it
and exits non-zero.
"""


class NotReady(Exception):
    """An input that arrived before the service could use it (no sensor configuration yet, a
    standby instance): not an error, counted as dropped, not as received."""


class AnytimeFusionError(Exception):
    """Root of every error this project raises on purpose."""


class InvalidInput(AnytimeFusionError, ValueError):
    """An input value is out of its domain (NaN, wrong shape, time going backwards, ...)."""


class SchemaError(InvalidInput):
    """Bytes that do not decode to the expected message (malformed, wrong version, too big)."""


class RecordingError(InvalidInput):
    """A recording on disk is malformed; the message names the frame and the field."""


class ScenarioError(InvalidInput):
    """A scenario file does not describe a valid vessel and world."""


class CalibrationError(AnytimeFusionError):
    """Calibration cannot produce a model from the data it has (yet)."""


class ConfigError(AnytimeFusionError, ValueError):
    """A setting is missing or inconsistent."""
