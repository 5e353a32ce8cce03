"""The router's access control (Zenoh ``access_control``, default deny): what each identity
of a deployment (bus.credentials) may send or declare, by key.

Rules filter what the router receives from a process (``ingress``): its publications,
queries, replies, and the subscribers, queryables and liveliness tokens it declares.
Whatever the router delivers to a process (``egress``) is allowed: a process only receives
what its allowed declarations and queries asked for. So nobody but the model host can
answer on ``model/**``, nobody but the assistant can publish ``assistant/*/events``, and a
person can say things as themself, read their own events and profile, and look at (never
reset, disturb or drive) the robots' scenes.
"""

from __future__ import annotations

from typing import Any

from bus import keys
from bus.credentials import ADMIN, ROUTER, Deployment

EVERYTHING = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
              "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"]  # fmt: skip
SERVE = ["declare_queryable", "reply"]
PUBLISH = ["put"]
SUBSCRIBE = ["declare_subscriber"]
ASK = ["query"]
WATCH = ["liveliness_query", "declare_liveliness_subscriber"]


def _k(*parts: str) -> str:
    return "/".join((keys.namespace(), *parts))


def _service(role: str) -> list[tuple[list[str], list[str]]]:
    """What every service does: hold its liveliness token, answer its info pings, watch
    who is alive and ping the others (doctor, waiting for a service to come back)."""
    return [
        (["liveliness_token"], [_k("alive", role, "**")]),
        (SERVE, [_k("info", role, "**")]),
        (WATCH, [_k("alive", "**")]),
        (ASK, [_k("info", "**")]),
    ]


def role_grants(role: str) -> list[tuple[list[str], list[str]]]:
    """(messages, key expressions) a service role may send or declare."""
    sim, model, profiles = _k("sim", "**"), _k("model", "**"), _k("profiles", "**")
    scene = [_k("sim", "*", "state"), _k("sim", "*", "frame")]
    if role == ADMIN:
        return [(EVERYTHING, [_k("**")])]
    if role == ROUTER:  # its own session is inside the router: no remote to filter
        return []
    own = {
        "sim": [(SERVE + PUBLISH + SUBSCRIBE, [sim])],
        "model": [(SERVE, [model]), (ASK, scene)],
        "profiles": [(SERVE + PUBLISH, [profiles])],
        "assistant": [
            (SUBSCRIBE, [_k("assistant", "*", "in"), _k("sim", "**")]),
            (PUBLISH, [_k("assistant", "*", "events")]),
            (ASK, [sim, model, profiles]),
        ],
        "recorder": [(SUBSCRIBE, [_k("**")]), (ASK, scene)],
    }
    if role not in own:
        raise ValueError(f"unknown role {role!r}")
    return own[role] + _service(role)


def person_grants(name: str) -> list[tuple[list[str], list[str]]]:
    """A person: say things as themself, read their events and profile, look at scenes."""
    looks = [keys.sim_all("obs"), _k("sim", "*", "camera", "*")]
    own = [keys.assistant(name, "events"), keys.profiles_changed(name)]
    asks = [_k("profiles", name, "*"), keys.sim_all("state"), keys.sim_all("frame")]
    return [
        (PUBLISH, [keys.assistant(name, "in")]),
        (SUBSCRIBE, own + looks),
        (ASK, [*asks, _k("info", "**")]),
        (WATCH, [_k("alive", "**")]),
    ]


def access_control(deployment: Deployment) -> dict[str, Any]:
    """The router's ``access_control`` section for ``deployment``."""
    rules, subjects, policies = [], [], []
    grants = {role: role_grants(role) for role in deployment.roles}
    grants |= {person: person_grants(person) for person in deployment.people}
    for identity, allowed in grants.items():
        if not allowed:
            continue
        ids = []
        for n, (messages, key_exprs) in enumerate(allowed):
            rule_id = f"{identity}-{n}"
            rules.append({"id": rule_id, "permission": "allow", "flows": ["ingress"],
                          "messages": messages, "key_exprs": key_exprs})  # fmt: skip
            ids.append(rule_id)
        subjects.append({"id": identity, "usernames": [identity]})
        policies.append({"id": identity, "rules": ids, "subjects": [identity]})
    rules.append({"id": "deliver", "permission": "allow", "flows": ["egress"],
                  "messages": EVERYTHING, "key_exprs": [_k("**")]})  # fmt: skip
    subjects.append({"id": "anyone"})
    policies.append({"id": "deliver", "rules": ["deliver"], "subjects": ["anyone"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}  # fmt: skip
