"""Request/reply over Zenoh queryables: typed, always with a timeout, errors that say who and what.

A client calls :func:`request`; it returns the decoded reply or raises
:class:`ServiceUnavailable` (nobody answered, or not in time) or :class:`ServiceError` (the
service answered with an error). A service calls :func:`serve`: queries are handed from the
Zenoh callback to a channel and handled on the caller's own thread, never inside the callback,
and a request that does not decode gets an error reply naming the field and the bad value.
"""

from __future__ import annotations

import logging
import os
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from bus.messages import ErrorReply
from bus.schema import DecodeFailure, M, Message, decode, decode_request, encode

DEFAULT_TIMEOUT_S = 5.0
STALL_ENV = "TABLETALK_STALL_S"
STALL_S = 120.0  # a handler busy this long has stalled: the process exits to be restarted
STALL_EXIT_CODE = 70  # EX_SOFTWARE
NOBODY_ANSWERS_FRACTION = 0.5  # a get that ends this early found no queryable to ask
QUERY_CHANNEL_DEPTH = 256
log = logging.getLogger(__name__)


class RequestFailed(RuntimeError):
    """Base of every request failure; ``service`` names whom we asked."""

    def __init__(self, service: str, message: str) -> None:
        self.service = service
        super().__init__(message)


class ServiceUnavailable(RequestFailed):
    """No service answered: none is running on that key, or it did not reply in time."""


class ServiceError(RequestFailed):
    """The service answered with an error reply."""

    def __init__(self, service: str, reply: ErrorReply) -> None:
        self.reply = reply
        where = f" (field {reply.field}, value {reply.value})" if reply.field else ""
        super().__init__(service, f"{service} refused the request: {reply.error}{where}")


class RequestRejected(Exception):
    """Raised by a handler to send an error reply (e.g. an unknown object id)."""

    def __init__(self, error: str, field: str = "", value: object = "") -> None:
        self.error = error
        self.field = field
        self.value = "" if value == "" else repr(value)
        super().__init__(error)


def request(
    session: zenoh.Session,
    key: str,
    message: Message,
    reply_type: type[M],
    *,
    service: str | None = None,
    timeout_s: float = DEFAULT_TIMEOUT_S,
) -> M:
    """Send ``message`` to the queryable on ``key`` and return its decoded reply."""
    if timeout_s <= 0:
        raise ValueError(f"bad timeout {timeout_s!r}: must be > 0 seconds")
    name = service or key
    sent = time.monotonic()
    replies = session.get(
        key,
        payload=encode(message),
        encoding=zenoh.Encoding(message.encoding()),
        timeout=timeout_s,
        target=zenoh.QueryTarget.BEST_MATCHING,
    )
    for reply in replies:
        if reply.ok is not None:
            sample = reply.ok
            try:
                return decode(sample.payload.to_bytes(), reply_type, str(sample.encoding))
            except DecodeFailure as failure:
                raise RequestFailed(
                    name, f"{name} sent a reply we cannot read: {failure}"
                ) from None
        error = reply.err
        raw = error.payload.to_bytes()
        try:
            raise ServiceError(name, decode(raw, ErrorReply, str(error.encoding)))
        except DecodeFailure:
            text = raw.decode("utf-8", errors="replace")
            if "timeout" in text.lower():
                break
            raise RequestFailed(name, f"{name} failed: {text}") from None
    if time.monotonic() - sent < NOBODY_ANSWERS_FRACTION * timeout_s:  # no queryable at all
        raise ServiceUnavailable(name, f"{name} is not running: nothing answers on {key}")
    raise ServiceUnavailable(
        name, f"{name} did not answer on {key} within {timeout_s:g} s (is it running?)"
    )


@dataclass
class Served:
    """A running queryable; ``close()`` (or leaving the ``with`` block) stops it."""

    queryable: zenoh.Queryable
    thread: threading.Thread

    def close(self) -> None:
        self.queryable.undeclare()
        self.thread.join(timeout=2.0)

    def __enter__(self) -> Served:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def serve(
    session: zenoh.Session,
    key: str,
    request_type: type[M],
    handler: Callable[[M], Message],
    *,
    service: str,
) -> Served:
    """Declare a queryable on ``key`` and answer each query with ``handler`` on a worker thread.

    The handler gets a decoded request and returns the reply message. It raises
    :class:`RequestRejected` for a request it understands but cannot serve. Any other
    exception becomes an error reply too; the service keeps serving.
    """
    return serve_keyed(
        session, key, request_type, lambda _key, request: handler(request), service=service
    )


def serve_keyed(
    session: zenoh.Session,
    key: str,
    request_type: type[M],
    handler: Callable[[str, M], Message],
    *,
    service: str,
) -> Served:
    """:func:`serve` for a wildcard key: the handler also gets the key each query was sent
    to (e.g. the user in ``tt/profiles/<user>/get``)."""
    queryable = session.declare_queryable(key, zenoh.handlers.FifoChannel(QUERY_CHANNEL_DEPTH))

    stall_s = float(os.environ.get(STALL_ENV) or STALL_S)

    def loop() -> None:
        for query in queryable:
            watchdog = threading.Timer(stall_s, _stalled, (service, key, stall_s))
            watchdog.daemon = True
            watchdog.start()
            try:
                _answer(query, request_type, handler, service)
            finally:
                watchdog.cancel()
                query.drop()

    thread = threading.Thread(target=loop, name=f"serve:{key}", daemon=True)
    thread.start()
    return Served(queryable, thread)


def _stalled(service: str, key: str, stall_s: float) -> None:
    """A handler that never returns holds its queryable's queue (and, in the sim, every
    queryable behind the one physics worker) while the liveliness token says all is well:
    exit, so the token goes and the supervisor starts the service afresh."""
    log.critical("%s: a request on %s has run %g s: stalled; exiting to be restarted",
                 service, key, stall_s)  # fmt: skip
    logging.shutdown()
    os._exit(STALL_EXIT_CODE)


def _answer(
    query: zenoh.Query,
    request_type: type[M],
    handler: Callable[[str, M], Message],
    service: str,
) -> None:
    try:
        reply = handler(str(query.key_expr), read_request(query, request_type))
    except Exception as exc:
        reply_failure(query, service, exc)
        return
    send_reply(query, reply)


def read_request(query: zenoh.Query, request_type: type[M]) -> M:
    """Decode a query's payload as ``request_type``; :class:`DecodeFailure` names the field
    (an empty or oversized payload is refused too: see bus.schema.decode_request)."""
    payload = query.payload.to_bytes() if query.payload is not None else b""
    encoding = str(query.encoding) if query.encoding is not None else None
    return decode_request(payload, request_type, encoding)


def send_reply(query: zenoh.Query, reply: Message) -> None:
    query.reply(query.key_expr, encode(reply), encoding=zenoh.Encoding(reply.encoding()))


def reply_failure(query: zenoh.Query, service: str, failure: BaseException) -> None:
    """Answer with an :class:`ErrorReply` that says what was wrong: the field and value of a
    payload that did not decode, a handler's :class:`RequestRejected`, or an internal error."""
    if isinstance(failure, DecodeFailure):
        error = ErrorReply(
            service=service, error=str(failure), field=failure.field, value=repr(failure.value)
        )
    elif isinstance(failure, RequestRejected):
        error = ErrorReply(
            service=service, error=failure.error, field=failure.field, value=failure.value
        )
    else:
        log.error(
            "%s: handler failed on %s\n%s",
            service,
            query.key_expr,
            "".join(traceback.format_exception(failure)),
        )
        error = ErrorReply(
            service=service, error=f"internal error: {type(failure).__name__}: {failure}"
        )
    query.reply_err(encode(error), encoding=zenoh.Encoding(error.encoding()))


def queue_queries(
    session: zenoh.Session, key: str, put: Callable[[zenoh.Query], None]
) -> zenoh.Queryable:
    """Declare a queryable whose Zenoh callback only hands each query to ``put`` (e.g.
    ``queue.SimpleQueue.put``, which never blocks), for services that answer later, from
    their own worker: reply with :func:`send_reply` / :func:`reply_failure`, then
    ``query.drop()``."""
    return session.declare_queryable(key, put)
