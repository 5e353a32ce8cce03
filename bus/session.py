"""Session configuration and opening: one place that turns flags/environment into Zenoh config.

Multicast scouting is off everywhere: services find each other through the router named in
``TABLETALK_ROUTER`` (default ``tcp/127.0.0.1:7447``), never by broadcasting on the LAN.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import zenoh

from bus import certs, credentials
from bus.access import access_control

ROUTER_ENV = "TABLETALK_ROUTER"
MODE_ENV = "TABLETALK_MODE"
DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
Mode = Literal["client", "peer", "router"]
MODES: tuple[Mode, ...] = ("client", "peer", "router")


@dataclass(frozen=True)
class BusConfig:
    """Where the router is and how this process joins the bus: as ``user`` with
    ``password`` where the deployment has credentials (bus.credentials); a router with
    ``auth`` (the credentials folder) admits only those and applies bus.access's rules."""

    router: str = DEFAULT_ROUTER
    mode: Mode = "client"
    listen: tuple[str, ...] = field(default_factory=tuple)
    user: str = ""
    password: str = field(default="", repr=False)
    auth: str = ""  # a router's credentials folder ("" : it admits anyone)
    connect: tuple[str, ...] = ()  # a router's links to other sites' routers
    peers: tuple[str, ...] = ()  # other sites' routers, by their certificates' names

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"bad bus mode {self.mode!r}: expected one of {', '.join(MODES)}")
        for endpoint in (self.router, *self.listen, *self.connect):
            _check_endpoint(endpoint)
        if bool(self.user) != bool(self.password):
            raise ValueError(f"bad credentials for {self.user!r}: a user needs a password")
        if (self.connect or self.peers) and self.mode != "router":
            raise ValueError("only a router connects to other sites' routers (--connect, --peer)")
        if self.peers and not any(e.startswith("tls/") for e in (*self.listen, *self.connect)):
            raise ValueError(
                f"other sites' routers ({', '.join(self.peers)}) are known by their TLS "
                "certificates: listen and connect on tls/ endpoints"
            )

    @classmethod
    def from_env(
        cls, router: str | None = None, mode: str | None = None, person: str | None = None
    ) -> BusConfig:
        """Flags win over the environment, which wins over the defaults. Credentials come
        from the deployment's folder (bus.credentials), as ``person`` where they have their
        own, else as ``TABLETALK_IDENTITY`` (a service the supervisor started) or the
        operator."""
        endpoint = router_endpoint(router)
        chosen = mode or os.environ.get(MODE_ENV) or "client"
        folder, deployment = _deployment_for(endpoint)
        if deployment is None:
            return cls(router=endpoint, mode=chosen)  # type: ignore[arg-type]
        if person and person in deployment.people:
            identity = person
        else:
            identity = os.environ.get(credentials.IDENTITY_ENV) or credentials.ADMIN
        return cls(
            router=endpoint, mode=chosen, user=identity,  # type: ignore[arg-type]
            password=deployment.password(identity), auth=str(folder),
        )  # fmt: skip

    def for_router(
        self, listen: str | None = None, connect: tuple[str, ...] = (),
        peers: tuple[str, ...] = (),
    ) -> BusConfig:  # fmt: skip
        """The configuration of the router process itself: listen where clients connect, and
        link to the routers of other sites (``connect``), whose certificates' names are
        ``peers``: what crosses between sites is bus.access's site rules. A router that
        connects to another joins it as the deployment's router identity."""
        if peers and not self.auth:
            raise ValueError(
                "the rules for what crosses between sites need the deployment's credentials "
                f"(set {credentials.AUTH_ENV} to its folder)"
            )
        user = password = ""
        if connect and self.auth:
            user = credentials.ROUTER
            password = _deployment(Path(self.auth)).password(user)
        return BusConfig(
            router=self.router, mode="router", listen=(listen or self.router,), auth=self.auth,
            connect=connect, peers=peers, user=user, password=password,
        )  # fmt: skip

    def to_zenoh(self) -> zenoh.Config:
        config = zenoh.Config()
        config.insert_json5("mode", json.dumps(self.mode))
        config.insert_json5("scouting/multicast/enabled", "false")
        if any(e.startswith("tls/") for e in (self.router, *self.listen, *self.connect)):
            self._mutual_tls(config)
        usrpwd = {"user": self.user, "password": self.password} if self.user else {}
        if self.mode == "router":
            config.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
            config.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
            if self.auth:
                usrpwd |= self._admit_only_the_deployment(config)
        else:
            config.insert_json5("connect/endpoints", json.dumps([self.router]))
        if self.mode == "peer":
            config.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        if usrpwd:
            config.insert_json5("transport/auth/usrpwd", json.dumps(usrpwd))
        return config

    def _mutual_tls(self, config: zenoh.Config) -> None:
        """tls/ endpoints: show this host's certificate, accept only peers the deployment's
        CA signed (bus.certs)."""
        host = certs.load_host(certs.host_folder())
        tls = {"root_ca_certificate": str(host.ca), "enable_mtls": True}
        if self.mode in ("router", "peer"):
            tls |= {"listen_private_key": str(host.key), "listen_certificate": str(host.cert)}
        if self.mode in ("client", "peer") or self.connect:
            tls |= {"connect_private_key": str(host.key), "connect_certificate": str(host.cert)}
        config.insert_json5("transport/link/tls", json.dumps(tls))

    def _admit_only_the_deployment(self, config: zenoh.Config) -> dict[str, str]:
        """The access rules into ``config``; returns the usrpwd part that admits only the
        deployment's identities."""
        folder = Path(self.auth)
        rules = access_control(_deployment(folder), self.peers)
        config.insert_json5("access_control", json.dumps(rules))
        return {"dictionary_file": str(folder / credentials.DICTIONARY_FILE)}


def _deployment(folder: Path) -> credentials.Deployment:
    deployment = credentials.load(folder)
    if deployment is None:
        raise credentials.CredentialsError(f"no credentials in {folder}")
    return deployment


def router_endpoint(flag: str | None = None) -> str:
    """The router to join: the flag, else ``TABLETALK_ROUTER``, else the default."""
    return flag or os.environ.get(ROUTER_ENV) or DEFAULT_ROUTER


def _deployment_for(router: str) -> tuple[Path | None, credentials.Deployment | None]:
    """The credentials to join ``router`` with: ``TABLETALK_AUTH``'s (``off``: none), else
    those `tabletalk up` made on this machine for that very router."""
    if os.environ.get(credentials.AUTH_ENV) == "off":
        return None, None
    folder = credentials.folder_from_env()
    if folder is not None:
        return folder, credentials.wait_for(folder)
    folder = credentials.default_folder()
    deployment = credentials.load(folder)
    if deployment is None or deployment.router != router:
        return None, None
    return folder, deployment


def _check_endpoint(endpoint: str) -> None:
    proto, sep, address = endpoint.partition("/")
    host, colon, port = address.rpartition(":")
    if not sep or proto not in {"tcp", "udp", "tls", "quic", "unixsock-stream", "ws"}:
        raise ValueError(f"bad Zenoh endpoint {endpoint!r}: expected e.g. tcp/127.0.0.1:7447")
    if proto != "unixsock-stream" and (not colon or not host or not port.isdigit()):
        raise ValueError(f"bad Zenoh endpoint {endpoint!r}: expected e.g. tcp/127.0.0.1:7447")


class RouterUnreachable(ConnectionError):
    """No router answers at the configured endpoint, or it refused our credentials."""

    def __init__(self, router: str, reason: str, user: str = "") -> None:
        self.router = router
        who = (
            f" or it refused the credentials of {user!r} (a router restarted with new "
            "credentials, or a person added since it started: restart `tabletalk up`)"
            if user
            else " or it admits only a deployment's credentials (run this on the machine "
            "`tabletalk up` runs on, or set TABLETALK_AUTH to its credentials folder)"
        )
        super().__init__(
            f"cannot reach the router at {router} ({reason}); is the stack up,{who}? "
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
        raise RouterUnreachable(config.router, reason, config.user) from None
