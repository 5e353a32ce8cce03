"""Wire messages every service shares: health pings, service info, error replies."""

from __future__ import annotations

from bus.schema import Message


class Ping(Message):
    """A health probe; ``seq`` comes back in the answer so round trips can be matched."""

    SCHEMA = "tt.Ping"

    seq: int
    sent_ns: int = 0


class ServiceInfo(Message):
    """What a service says about itself; ``doctor`` prints it."""

    SCHEMA = "tt.ServiceInfo"

    role: str
    id: str
    version: str
    pid: int
    started_at: float  # unix seconds
    seq: int  # echoed from the Ping
    details: dict[str, str] = {}  # e.g. the model's checkpoint hash


class ErrorReply(Message):
    """Sent with ``reply_err`` when a service cannot serve a request; says what was wrong."""

    SCHEMA = "tt.ErrorReply"

    service: str
    error: str
    field: str = ""
    value: str = ""
