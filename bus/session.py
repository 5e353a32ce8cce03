"""Session configuration and opening: one place that turns flags/environment into Zenoh config.

Multicast scouting is off everywhere: services find each other through the router named in
``TABLETALK_ROUTER`` (default ``tcp/127.0.0.1:7447``), never by broadcasting on the LAN.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Literal

import zenoh

ROUTER_ENV = "TABLETALK_ROUTER"
MODE_ENV = "TABLETALK_MODE"
DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
Mode = Literal["client", "peer", "router"]
MODES: tuple[Mode, ...] = ("client", "peer", "router")


@dataclass(frozen=True)
class BusConfig:
    """Where the router is and how this process joins the bus."""

    router: str = DEFAULT_ROUTER
    mode: Mode = "client"
    listen: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"bad bus mode {self.mode!r}: expected one of {', '.join(MODES)}")
        for endpoint in (self.router, *self.listen):
            _check_endpoint(endpoint)

    @classmethod
    def from_env(cls, router: str | None = None, mode: str | None = None) -> BusConfig:
        """Flags win over the environment, which wins over the defaults."""
        return cls(
            router=router or os.environ.get(ROUTER_ENV) or DEFAULT_ROUTER,
            mode=(mode or os.environ.get(MODE_ENV) or "client"),  # type: ignore[arg-type]
        )

    def for_router(self, listen: str | None = None) -> BusConfig:
        """The configuration of the router process itself: listen where clients connect."""
        return BusConfig(router=self.router, mode="router", listen=(listen or self.router,))

    def to_zenoh(self) -> zenoh.Config:
        config = zenoh.Config()
        config.insert_json5("mode", json.dumps(self.mode))
        config.insert_json5("scouting/multicast/enabled", "false")
        if self.mode == "router":
            config.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
            config.insert_json5("connect/endpoints", "[]")
        else:
            config.insert_json5("connect/endpoints", json.dumps([self.router]))
            if self.mode == "peer":
                config.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        return config


def _check_endpoint(endpoint: str) -> None:
    proto, sep, address = endpoint.partition("/")
    host, colon, port = address.rpartition(":")
    if not sep or proto not in {"tcp", "udp", "tls", "quic", "unixsock-stream", "ws"}:
        raise ValueError(f"bad Zenoh endpoint {endpoint!r}: expected e.g. tcp/127.0.0.1:7447")
    if proto != "unixsock-stream" and (not colon or not host or not port.isdigit()):
        raise ValueError(f"bad Zenoh endpoint {endpoint!r}: expected e.g. tcp/127.0.0.1:7447")


class RouterUnreachable(ConnectionError):
    """No router answers at the configured endpoint."""

    def __init__(self, router: str, reason: str) -> None:
        self.router = router
        super().__init__(
            f"cannot reach the router at {router} ({reason}); is the stack up? "
            "(start it with `tabletalk up`, or point --router / TABLETALK_ROUTER at it)"
        )


def open_session(config: BusConfig | None = None) -> zenoh.Session:
    """Open a Zenoh session; use it in a ``with`` block so it is always closed.

    Raises :class:`RouterUnreachable` when a client cannot reach its router."""
    config = config or BusConfig.from_env()
    try:
        return zenoh.open(config.to_zenoh())
    except zenoh.ZError as error:
        reason = str(error).split(" at /")[0].rstrip("!. ")
        raise RouterUnreachable(config.router, reason) from None
