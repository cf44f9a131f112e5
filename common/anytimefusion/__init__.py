"""AnytimeFusion: camera-radar sensor fusion for ships.

The package is the functional core (geometry, simulator, the four stages of the method,
tracking, evaluation) plus the thin pieces every service and client shares (messages, keys,
recording, bus helpers). Algorithm modules never import Zenoh, read files or the clock.
"""

__version__ = "0.1.0"
