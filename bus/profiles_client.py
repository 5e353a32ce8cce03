"""The client of the profiles service (`tabletalk profiles`): one user's profile.

Used by the assistant, `tabletalk profile …` and the TUI's profile panel. A service that is
not running raises :class:`bus.rpc.ServiceUnavailable`; one that refuses a request raises
:class:`bus.rpc.ServiceError`.
"""

from __future__ import annotations

from typing import NamedTuple

import zenoh

from bus import keys
from bus.profile_messages import (
    ApplyReply,
    ApplyRequest,
    Counts,
    Example,
    ExportRequest,
    ForgetRequest,
    GetRequest,
    ImportRequest,
    InferReply,
    InferRequest,
    Operation,
    ProfileExport,
    ProfileView,
    RetrieveReply,
    RetrieveRequest,
    Scenario,
    SceneItem,
)
from bus.rpc import request
from bus.schema import M, Message
from bus.timeouts import PROFILES_IMPORT_TIMEOUT_S, PROFILES_MODEL_TIMEOUT_S, PROFILES_TIMEOUT_S

PROFILES_SERVICE = "profiles service"


class Route(NamedTuple):
    """Where a request goes (``tt/profiles/<user>/<operation>``) and how long to wait."""

    operation: str
    timeout_s: float


ROUTES: dict[type[Message], Route] = {
    GetRequest: Route("get", PROFILES_TIMEOUT_S),
    ApplyRequest: Route("apply", PROFILES_MODEL_TIMEOUT_S),
    RetrieveRequest: Route("retrieve", PROFILES_TIMEOUT_S),
    InferRequest: Route("infer", PROFILES_MODEL_TIMEOUT_S),
    ExportRequest: Route("export", PROFILES_TIMEOUT_S),
    ImportRequest: Route("import", PROFILES_IMPORT_TIMEOUT_S),
    ForgetRequest: Route("forget", PROFILES_TIMEOUT_S),
}


class ProfilesClient:
    """One user's profile: every call goes to ``tt/profiles/<user>/…``."""

    def __init__(self, session: zenoh.Session, user: str) -> None:
        self.session = session
        self.user = user

    def send(self, message: Message, reply_type: type[M]) -> M:
        """Any profile request, routed by its type (the CLI builds requests from its
        arguments; everyone else calls the typed methods below)."""
        route = ROUTES.get(type(message))
        if route is None:
            raise ValueError(f"not a profiles request: {type(message).__name__}")
        return request(
            self.session, keys.profiles(self.user, route.operation), message, reply_type,
            service=PROFILES_SERVICE, timeout_s=route.timeout_s,
        )  # fmt: skip

    def get(self, history: bool = False) -> ProfileView:
        return self.send(GetRequest(history=history), ProfileView)

    def apply(
        self,
        text: str,
        message_id: str = "",
        said_at: float = 0.0,
        dry_run: bool = False,
        operations: list[Operation] | None = None,
        examples: list[Example] | None = None,
    ) -> ApplyReply:
        message = ApplyRequest(
            text=text,
            message_id=message_id,
            said_at=said_at,
            operations=operations,
            examples=examples or [],
            dry_run=dry_run,
        )
        return self.send(message, ApplyReply)

    def retrieve(self, instruction: str, scene: list[SceneItem], limit: int) -> RetrieveReply:
        message = RetrieveRequest(instruction=instruction, scene=scene, limit=limit)
        return self.send(message, RetrieveReply)

    def infer(self, scenario: Scenario) -> list[list[str]]:
        """Where each unseen object of ``scenario`` goes, using the user's examples too."""
        message = InferRequest(scenarios=[scenario], use_profile=True)
        return self.send(message, InferReply).answers[0].placements

    def export(self) -> ProfileExport:
        return self.send(ExportRequest(), ProfileExport)

    def import_profile(self, profile: ProfileExport, replace: bool = False) -> Counts:
        return self.send(ImportRequest(profile=profile, replace=replace), Counts)

    def forget(self) -> Counts:
        return self.send(ForgetRequest(), Counts)
