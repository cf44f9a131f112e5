"""Zenoh key expressions: the only place in the project where a key is spelled.

Every key lives under a *root*, ``anytimefusion/<vessel>`` by default (``AF_ROOT`` may set
another). Names that become one key chunk (vessel, camera, service, instance) are checked:
they must be non-empty and free of ``/`` and of Zenoh's special characters ``* $ ? #``, so a
camera called ``*`` cannot turn a ``put`` into a wildcard. Violations raise
:class:`~anytimefusion.errors.InvalidInput`.

============================  =========================================  ====================
function                      key expression                             payload
============================  =========================================  ====================
``frame(root)``               ``<root>/frame``                           ``FrameBundleMsg``
``nav(root)``                 ``<root>/nav``                             ``NavMsg``
``sensors(root)``             ``<root>/sensors``                         ``SensorConfigMsg``
``calib_azimuth(root, cam)``  ``<root>/calib/<cam>/azimuth``             ``AzimuthModelMsg``
``calib_ipm(root, cam)``      ``<root>/calib/<cam>/ipm``                 ``IpmParamsMsg``
``calib_state(root, cam)``    ``<root>/calib/<cam>/state``               ``CalibStateMsg``
``calib_event(root, cam)``    ``<root>/calib/<cam>/event``               ``CalibEventMsg``
``chart(root)``               ``<root>/chart``                           ``ChartMsg``
``fusion_objects(root)``      ``<root>/fusion/objects``                  ``FusedObjectsMsg``
``tracks(root)``              ``<root>/tracks``                          ``TracksMsg``
``errors(root, service)``     ``<root>/errors/<service>``                ``ErrorMsg``
``status(root, service)``     ``<root>/status/<service>``                ``StatusMsg``
``alive(root, svc, inst)``    ``<root>/alive/<service>/<instance>``      liveliness token
``tracker_state(root)``       ``<root>/state/fusion/tracker``            tracker state
``lockstep(root, service)``   ``<root>/lockstep/<service>``              frame acknowledged
``store_ack(root, key)``      ``<root>/store/ack/<key under root>``      query: the value
============================  =========================================  ====================

``of_fingerprint(selector, fp)`` adds the store's ``fingerprint=`` parameter to a calibration
selector: only what was learned on that camera.

The store's ack path (``runtime.durable``) is a key space of its own, so an access-control
list can let every reader of calibration ``get`` it while only its writers may ask the store to
persist a value (a query with a payload).
"""

from __future__ import annotations

from anytimefusion.errors import InvalidInput

PREFIX = "anytimefusion"
"""First chunk of every default root."""

DEFAULT_VESSEL = "ownship"

_FORBIDDEN = frozenset("*$/?#")
_MAX_CHUNK_CHARS = 128


def _chunk(name: str, what: str) -> str:
    """Check that ``name`` can be one literal key chunk."""
    if not isinstance(name, str):
        raise InvalidInput(f"{what} name must be a string, got {type(name).__name__}")
    if not name:
        raise InvalidInput(f"{what} name must not be empty")
    if len(name) > _MAX_CHUNK_CHARS:
        raise InvalidInput(f"{what} name longer than {_MAX_CHUNK_CHARS} characters: {name[:40]!r}…")
    bad = sorted(set(name) & _FORBIDDEN)
    if bad:
        raise InvalidInput(
            f"{what} name {name!r} contains {''.join(bad)!r}; "
            "key chunks may not contain any of '* $ / ? #'"
        )
    if any(ch.isspace() or not ch.isprintable() for ch in name):
        raise InvalidInput(f"{what} name {name!r} contains whitespace or control characters")
    return name


def check_root(root: str) -> str:
    """Return ``root`` if it is a literal key expression of one or more valid chunks."""
    if not isinstance(root, str) or not root:
        raise InvalidInput("root key must be a non-empty string")
    if root.startswith("/") or root.endswith("/"):
        raise InvalidInput(f"root key {root!r} must not start or end with '/'")
    for part in root.split("/"):
        _chunk(part, "root key chunk")
    return root


def root(vessel: str = DEFAULT_VESSEL) -> str:
    """``anytimefusion/<vessel>``: the default root of one vessel's keys."""
    return f"{PREFIX}/{_chunk(vessel, 'vessel')}"


def frame(root: str) -> str:
    """Frame bundles from ingest (one per radar scan)."""
    return f"{check_root(root)}/frame"


def nav(root: str) -> str:
    """Ownship navigation samples."""
    return f"{check_root(root)}/nav"


def sensors(root: str) -> str:
    """The vessel's sensor configuration."""
    return f"{check_root(root)}/sensors"


def calib_azimuth(root: str, cam: str) -> str:
    """Stage II azimuth model of camera ``cam``."""
    return f"{check_root(root)}/calib/{_chunk(cam, 'camera')}/azimuth"


def calib_ipm(root: str, cam: str) -> str:
    """Stage III IPM parameters of camera ``cam``."""
    return f"{check_root(root)}/calib/{_chunk(cam, 'camera')}/ipm"


def calib_state(root: str, cam: str) -> str:
    """Persisted calibration state of camera ``cam`` (for hot swap)."""
    return f"{check_root(root)}/calib/{_chunk(cam, 'camera')}/state"


def calib_event(root: str, cam: str) -> str:
    """Calibration events of camera ``cam`` (Stage II learns again)."""
    return f"{check_root(root)}/calib/{_chunk(cam, 'camera')}/event"


def calib_all(root: str) -> str:
    """Everything under ``<root>/calib/**`` (what the store persists)."""
    return f"{check_root(root)}/calib/**"


def calib_azimuth_all(root: str) -> str:
    """Azimuth models of every camera: ``<root>/calib/*/azimuth``."""
    return f"{check_root(root)}/calib/*/azimuth"


def calib_ipm_all(root: str) -> str:
    """IPM parameters of every camera: ``<root>/calib/*/ipm``."""
    return f"{check_root(root)}/calib/*/ipm"


def calib_state_all(root: str) -> str:
    """Calibration states of every camera: ``<root>/calib/*/state``."""
    return f"{check_root(root)}/calib/*/state"


FINGERPRINT_PARAM = "fingerprint"
"""The store's selector parameter that restricts a calibration query to one camera
fingerprint."""


def of_fingerprint(selector: str, fingerprint: str) -> str:
    """``selector`` (a calibration key or wildcard) asking the store only for what was learned
    on the camera of ``fingerprint``: ``<selector>?fingerprint=<fingerprint>``."""
    if not (len(fingerprint) == 16 and all(c in "0123456789abcdef" for c in fingerprint)):
        raise InvalidInput(f"fingerprint {fingerprint!r} is not 16 lowercase hex digits")
    return f"{selector}?{FINGERPRINT_PARAM}={fingerprint}"


def chart(root: str) -> str:
    """The nautical chart."""
    return f"{check_root(root)}/chart"


def chart_all(root: str) -> str:
    """``<root>/chart/**`` (also matches ``<root>/chart`` itself)."""
    return f"{check_root(root)}/chart/**"


def fusion_objects(root: str) -> str:
    """Stage IV fused objects, one message per frame."""
    return f"{check_root(root)}/fusion/objects"


def tracks(root: str) -> str:
    """Tracks: what other applications on the vessel subscribe to."""
    return f"{check_root(root)}/tracks"


def tracks_all_vessels() -> str:
    """``anytimefusion/*/tracks``: tracks of every vessel under the default prefix."""
    return f"{PREFIX}/*/tracks"


def errors(root: str, service: str) -> str:
    """Rejected inputs of ``service``."""
    return f"{check_root(root)}/errors/{_chunk(service, 'service')}"


def errors_all(root: str) -> str:
    """Rejected inputs of every service: ``<root>/errors/*``."""
    return f"{check_root(root)}/errors/*"


def status(root: str, service: str) -> str:
    """Status and counters of ``service``."""
    return f"{check_root(root)}/status/{_chunk(service, 'service')}"


def status_all(root: str) -> str:
    """Status of every service: ``<root>/status/*``."""
    return f"{check_root(root)}/status/*"


def alive(root: str, service: str, instance: str) -> str:
    """Liveliness token of one instance of ``service``."""
    return f"{check_root(root)}/alive/{_chunk(service, 'service')}/{_chunk(instance, 'instance')}"


def alive_all(root: str, service: str) -> str:
    """Liveliness tokens of every instance of ``service``: ``<root>/alive/<service>/*``."""
    return f"{check_root(root)}/alive/{_chunk(service, 'service')}/*"


def _tail(root: str, key: str) -> list[str]:
    prefix = check_root(root) + "/"
    if not isinstance(key, str) or not key.startswith(prefix):
        raise InvalidInput(f"key {key!r} is not under root {root!r}")
    return key[len(prefix) :].split("/")


#: the last chunk of each ``<root>/calib/<cam>/<kind>`` key
CALIB_KINDS = ("azimuth", "ipm", "state", "event")


def parse_calib(root: str, key: str) -> tuple[str, str]:
    """Split ``<root>/calib/<cam>/<kind>`` into ``(cam, kind)``; kind is azimuth, ipm, state
    or event."""
    parts = _tail(root, key)
    if len(parts) != 3 or parts[0] != "calib" or parts[2] not in CALIB_KINDS:
        raise InvalidInput(
            f"key {key!r} is not a <root>/calib/<camera>/<{'|'.join(CALIB_KINDS)}> key"
        )
    return _chunk(parts[1], "camera"), parts[2]


def parse_alive(root: str, key: str) -> tuple[str, str]:
    """Split ``<root>/alive/<service>/<instance>`` into ``(service, instance)``."""
    parts = _tail(root, key)
    if len(parts) != 3 or parts[0] != "alive":
        raise InvalidInput(f"key {key!r} is not a <root>/alive/<service>/<instance> key")
    return _chunk(parts[1], "service"), _chunk(parts[2], "instance")


#: first chunks (under the root) of the keys the store persists
PERSISTED = ("calib", "chart", "state")


def tracker_state(root: str) -> str:
    """The fusion service's tracker state (persisted by the store, restored on a restart)."""
    return f"{check_root(root)}/state/fusion/tracker"


def lockstep(root: str, service: str) -> str:
    """Where a lockstep stage acknowledges the frames it handled: ``<root>/lockstep/<service>``."""
    return f"{check_root(root)}/lockstep/{_chunk(service, 'service')}"


def lockstep_all(root: str) -> str:
    """Every lockstep stage's acknowledgements: ``<root>/lockstep/*``."""
    return f"{check_root(root)}/lockstep/*"


def state_all(root: str) -> str:
    """Every service state the store persists: ``<root>/state/**``."""
    return f"{check_root(root)}/state/**"


def store_ack(root: str, key: str) -> str:
    """The store's ack-path key of the persisted ``key``: ``<root>/store/ack/<rest of key>``
    (``<root>/calib/left/azimuth`` → ``<root>/store/ack/calib/left/azimuth``)."""
    parts = _tail(root, key)
    if parts[0] not in PERSISTED or any(not p for p in parts):
        raise InvalidInput(f"key {key!r} is not one the store persists ({', '.join(PERSISTED)})")
    for part in parts:
        _chunk(part, "key chunk")
    return f"{check_root(root)}/store/ack/{'/'.join(parts)}"


def store_ack_all(root: str) -> str:
    """The store's whole ack path: ``<root>/store/ack/**`` (its queryable)."""
    return f"{check_root(root)}/store/ack/**"


def parse_store_ack(root: str, ack_key: str) -> str:
    """The persisted key an ack-path key stands for (inverse of :func:`store_ack`)."""
    parts = _tail(root, ack_key)
    if len(parts) < 3 or parts[:2] != ["store", "ack"] or parts[2] not in PERSISTED:
        raise InvalidInput(f"key {ack_key!r} is not on the store's ack path")
    key = f"{check_root(root)}/{'/'.join(parts[2:])}"
    store_ack(root, key)  # checks the chunks
    return key


def store_ack_of(key: str) -> str:
    """:func:`store_ack` of ``key`` with the root found in it: the chunks before the first
    persisted section (``calib``, ``chart``, ``state``)."""
    if not isinstance(key, str):
        raise InvalidInput(f"key must be a string, got {type(key).__name__}")
    parts = key.split("/")
    for i, part in enumerate(parts[1:], start=1):
        if part in PERSISTED:
            return store_ack("/".join(parts[:i]), key)
    raise InvalidInput(f"key {key!r} is not one the store persists ({', '.join(PERSISTED)})")
