"""MessagePack codec for the wire messages, with limits on untrusted input.

``decode`` is the one door through which bytes from the bus become messages. Whatever the
bytes are, it either returns a valid message or raises :class:`SchemaError` with a reason that
says what was wrong (and where); MessagePack and pydantic errors (OpenCV's among the latter)
are translated here.
Checks run cheapest first: payload size, then MessagePack container sizes while parsing, then
the ``schema`` tag; the rest is the models' validation with the limits in its context (object
counts before their items, PNG header dimensions before a PNG is decompressed).
"""

from __future__ import annotations

from typing import Any, Protocol, TypeVar

import msgpack
from pydantic import ValidationError

from anytimefusion.errors import SchemaError
from anytimefusion.io.messages.limits import DEFAULT_LIMITS, Limits
from anytimefusion.io.messages.models import Header

__all__ = ["DEFAULT_LIMITS", "Limits", "check_payload_size", "decode", "encode", "peek_schema"]

M = TypeVar("M", bound=Header)

_MAX_ERRORS_SHOWN = 3


def encode(message: Header) -> bytes:
    """Serialise a message to MessagePack bytes (a map keyed by the wire field names)."""
    if not isinstance(message, Header):
        raise SchemaError(f"encode expects a message model, got {type(message).__name__}")
    try:
        return msgpack.packb(message.model_dump(mode="python", by_alias=True), use_bin_type=True)
    except (TypeError, ValueError, OverflowError) as exc:
        raise SchemaError(f"cannot encode {type(message).__name__}: {exc}") from exc


def _reject_ext(code: int, data: bytes) -> Any:
    raise ValueError(f"MessagePack extension type {code} is not used by any message")


class SizedBytes(Protocol):
    """A payload that knows its size and copies itself out (``zenoh.ZBytes``)."""

    def __len__(self) -> int: ...

    def to_bytes(self) -> bytes: ...


Payload = bytes | bytearray | memoryview | SizedBytes


def check_payload_size(size: int, limits: Limits = DEFAULT_LIMITS) -> None:
    """Raise ``SchemaError`` for a payload of ``size`` bytes over ``limits.max_payload_bytes``."""
    if size > limits.max_payload_bytes:
        raise SchemaError(
            f"payload of {size} bytes exceeds the limit of {limits.max_payload_bytes} bytes"
        )


def _as_buffer(data: Any, limits: Limits) -> bytes | bytearray | memoryview:
    """Bytes-like payloads pass as they are; a ``zenoh.ZBytes`` (``len`` and ``to_bytes()``)
    is measured before it is copied out, so an oversized one is never copied."""
    if isinstance(data, bytes | bytearray | memoryview):
        return data
    to_bytes = getattr(data, "to_bytes", None)
    if callable(to_bytes) and not isinstance(data, int | bool):
        check_payload_size(len(data), limits)
        out = to_bytes()
        if isinstance(out, bytes):
            return out
    raise SchemaError(f"payload must be bytes, got {type(data).__name__}")


def _unpack(data: Any, limits: Limits) -> Any:
    data = _as_buffer(data, limits)
    size = memoryview(data).nbytes
    check_payload_size(size, limits)
    if size == 0:
        raise SchemaError("payload is empty")
    try:
        # unpackb reads the buffer in place (no copy of the payload); only bin fields are copied.
        return msgpack.unpackb(
            data,
            raw=False,
            use_list=True,
            strict_map_key=True,
            ext_hook=_reject_ext,
            max_bin_len=limits.max_payload_bytes,
            max_str_len=limits.max_str_len,
            max_array_len=limits.max_array_len,
            max_map_len=limits.max_map_len,
        )
    except (msgpack.UnpackException, ValueError, TypeError, OverflowError, RecursionError) as exc:
        detail = str(exc) or "malformed data"
        raise SchemaError(
            f"payload is not valid MessagePack: {type(exc).__name__}: {detail}"
        ) from exc


def peek_schema(data: Payload, limits: Limits = DEFAULT_LIMITS) -> str:
    """The ``schema`` tag of a payload, without validating the rest (for routing or logging)."""
    obj = _unpack(data, limits)
    if not isinstance(obj, dict) or not isinstance(obj.get("schema"), str):
        raise SchemaError("payload is not a message map with a string 'schema' field")
    return str(obj["schema"])


def describe(exc: ValidationError) -> str:
    """The first errors of a validation error, each as ``location: message``."""
    parts = []
    for err in exc.errors(include_url=False, include_input=False)[:_MAX_ERRORS_SHOWN]:
        where = ".".join(str(p) for p in err["loc"]) or "<message>"
        parts.append(f"{where}: {err['msg']}")
    more = exc.error_count() - _MAX_ERRORS_SHOWN
    if more > 0:
        parts.append(f"(and {more} more)")
    return "; ".join(parts)


def decode(data: Payload, model_cls: type[M], limits: Limits = DEFAULT_LIMITS) -> M:
    """Decode MessagePack bytes into ``model_cls``, checking ``limits`` before heavy work.

    Parameters
    ----------
    data
        The payload (a ``memoryview`` is read without copying it; a ``zenoh.ZBytes`` is
        measured, then copied out through its ``to_bytes()``).
    model_cls
        The expected message class, e.g. ``TracksMsg``.
    limits
        Size limits; see :class:`Limits`.

    Raises
    ------
    SchemaError
        For any payload that is not a valid ``model_cls`` message within ``limits``: too large,
        not MessagePack, not a map, the wrong ``schema`` (kind or version), missing, extra or
        mistyped fields, non-finite floats, too many objects or points, a label image that is
        not an 8-bit grayscale PNG of the declared size or does not decompress.
    """
    name = model_cls.__name__
    obj = _unpack(data, limits)
    if not isinstance(obj, dict):
        raise SchemaError(f"{name}: payload is a MessagePack {type(obj).__name__}, not a map")
    expected = model_cls.SCHEMA
    got = obj.get("schema")
    if got != expected:
        if got is None:
            raise SchemaError(f"{name}: the 'schema' field is missing (expected {expected!r})")
        raise SchemaError(f"{name}: wrong schema {got!r}, expected {expected!r}")
    try:
        message = model_cls.model_validate(obj, context={"limits": limits}, by_alias=True)
    except ValidationError as exc:
        raise SchemaError(f"{name}: {describe(exc)}") from exc
    return message
