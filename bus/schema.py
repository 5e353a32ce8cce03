"""Typed wire messages: one msgspec Struct per message, JSON on the wire, schema in the encoding.

Every message class names its schema (``tt.<Name>``) and a version. The pair travels as the
Zenoh encoding ``application/json;tt.<Name>/<version>`` so a receiver can refuse a payload of
the wrong kind or version before decoding it. Decoding failures raise :class:`DecodeFailure`,
which names the schema, the field (a JSON path such as ``$.objects[2].position``) and the bad
value, so an error reply can tell the sender exactly what was wrong.

What a service receives is decoded with :func:`decode_request`, which bounds it first: an
empty payload is an error (never a default request), a payload over the type's
``MAX_BYTES`` is refused unread, and nesting deeper than the decoder can follow is a
DecodeFailure like any other, not a RecursionError that kills the worker reading it.
"""

from __future__ import annotations

import re
from typing import Any, ClassVar, TypeVar

import msgspec

ENCODING_PREFIX = "application/json"
MAX_REQUEST_BYTES = 64 * 1024  # what a service reads of one request; a type may allow more
_PATH_RE = re.compile(r" - at `(?P<path>\$[^`]*)`$")
_MISSING_RE = re.compile(r"missing required field `(?P<field>[^`]+)`")
_PATH_TOKEN_RE = re.compile(r"\.([^.\[]+)|\[(\d+|\.\.\.)\]")
_NULL_NUMBER = "Expected `float`, got `null`"
NON_FINITE_HINT = "a NaN or infinite number is sent as null, since JSON has neither"


class Message(msgspec.Struct, forbid_unknown_fields=True, omit_defaults=False, kw_only=True):
    """Base for every wire message. Subclasses set ``SCHEMA`` and ``VERSION``."""

    SCHEMA: ClassVar[str] = "tt.Message"
    VERSION: ClassVar[int] = 1
    MAX_BYTES: ClassVar[int] = MAX_REQUEST_BYTES  # the largest payload decode_request reads

    @classmethod
    def encoding(cls) -> str:
        """The Zenoh encoding string that names this schema and version."""
        return f"{ENCODING_PREFIX};{cls.SCHEMA}/{cls.VERSION}"


M = TypeVar("M", bound=Message)


class DecodeFailure(ValueError):
    """A payload that does not decode as the expected schema.

    ``field`` is a JSON path (``$`` for the whole payload) and ``value`` the offending value
    (``None`` when the field is missing or the payload is not JSON at all).
    """

    def __init__(self, schema: str, field: str, value: Any, reason: str) -> None:
        self.schema = schema
        self.field = field
        self.value = value
        self.reason = reason
        shown = _short_repr(value)
        super().__init__(f"bad {schema} payload: {reason} (field {field}, value {shown})")


def _short_repr(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _lookup(document: Any, path: str) -> Any:
    """Follow a msgspec error path (``$.a[1].b``) into a decoded JSON document.

    msgspec writes a dict value's key as ``[...]``; the lookup stops at that dict.
    """
    node = document
    for key, index in _PATH_TOKEN_RE.findall(path[1:]):
        if index == "...":
            return node
        try:
            node = node[int(index)] if index else node[key]
        except (KeyError, IndexError, TypeError):
            return None
    return node


def encode(message: Message) -> bytes:
    """Serialise a message to its JSON wire form."""
    return msgspec.json.encode(message)


def decode(payload: bytes, message_type: type[M], encoding: str | None = None) -> M:
    """Decode ``payload`` as ``message_type``; raise :class:`DecodeFailure` on any problem.

    ``encoding`` is the Zenoh encoding that came with the payload. When it names a schema,
    that schema and version must match ``message_type``; a bare or empty encoding is accepted
    so that hand-written payloads (``z_put`` from a shell) still work.
    """
    schema = message_type.SCHEMA
    _check_encoding(encoding, message_type)
    try:
        return msgspec.json.decode(payload, type=message_type)
    except msgspec.ValidationError as error:
        raise _explain(schema, payload, str(error)) from None
    except msgspec.DecodeError as error:
        raise DecodeFailure(schema, "$", _short_text(payload), f"not valid JSON: {error}") from None
    except RecursionError:
        raise DecodeFailure(schema, "$", _short_text(payload), "nested too deeply") from None


def decode_request(payload: bytes, message_type: type[M], encoding: str | None = None) -> M:
    """:func:`decode` for what a service receives from anyone on the bus: refuses an empty
    payload and one over ``message_type.MAX_BYTES`` before reading it."""
    schema, limit = message_type.SCHEMA, message_type.MAX_BYTES
    if not payload:
        raise DecodeFailure(schema, "$", "", f"empty payload: send a {schema} JSON object")
    if len(payload) > limit:
        raise DecodeFailure(
            schema, "$", _short_text(payload),
            f"payload of {len(payload)} bytes; at most {limit} are read",
        )  # fmt: skip
    return decode(payload, message_type, encoding)


def _short_text(payload: bytes) -> str:
    return payload[:60].decode("utf-8", errors="replace")


def _check_encoding(encoding: str | None, message_type: type[Message]) -> None:
    if not encoding or ";" not in encoding:
        return
    _, _, named = encoding.partition(";")
    if named and named != f"{message_type.SCHEMA}/{message_type.VERSION}":
        raise DecodeFailure(
            message_type.SCHEMA,
            "$",
            named,
            f"expected schema {message_type.SCHEMA}/{message_type.VERSION}, got {named}",
        )


def _explain(schema: str, payload: bytes, message: str) -> DecodeFailure:
    missing = _MISSING_RE.search(message)
    path_match = _PATH_RE.search(message)
    path = path_match.group("path") if path_match else "$"
    reason = _PATH_RE.sub("", message)
    if reason.startswith(_NULL_NUMBER):  # what a NaN in a float field looks like on the wire
        reason = f"{reason} ({NON_FINITE_HINT})"
    if missing:
        field = f"{path}.{missing.group('field')}" if path != "$" else f"$.{missing.group('field')}"
        return DecodeFailure(schema, field, None, reason)
    try:
        document = msgspec.json.decode(payload)
    except (msgspec.DecodeError, RecursionError):
        document = None
    return DecodeFailure(schema, path, _lookup(document, path), reason)
