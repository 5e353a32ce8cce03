"""The router's access control (Zenoh ``access_control``, default deny): what each identity
of a deployment (bus.credentials) may send or declare, by key.

Rules filter what the router receives from a process (``ingress``): its publications,
queries, replies, and the subscribers, queryables and liveliness tokens it declares.
Whatever the router delivers to a process (``egress``) is allowed: a process only receives
what its allowed declarations and queries asked for. So nobody but the model host can
answer on ``model/**``, nobody but the assistant can publish ``assistant/*/events``, and a
person can say things as themself, read their own events and profile, and look at (never
reset, disturb or drive) the robots' scenes.

Between sites (two routers meshed, bus.session's ``connect``/``peers``) only the robots
cross: a site may use another site's sims and model hosts (ask them, watch their scenes
and who is alive) and offers its own; people's messages, events and profiles, and the
assistant, stay at the site they are on. Each router applies these rules to what it
receives from the other site's router, known by its certificate's name.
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


SITE = "@sites"  # other sites' routers in the rules (no person or role has an @ in it)
ROBOT_SIDE = ("sim", "model", ROUTER)  # the services whose keys cross between sites


def site_grants() -> list[tuple[list[str], list[str]]]:
    """What another site's router may pass on: its robots' side (sims and model hosts
    serving, publishing scenes, alive, answering pings) and its people's use of this site's
    robots (asking them, watching scenes, who is alive, pinging)."""
    robots = [_k("sim", "**"), _k("model", "**")]
    return [
        (SERVE, [*robots, *(_k("info", role, "**") for role in ROBOT_SIDE)]),
        (PUBLISH, [_k("sim", "**")]),
        (["liveliness_token"], [_k("alive", role, "**") for role in ROBOT_SIDE]),
        (ASK, [*robots, _k("info", "**")]),
        (SUBSCRIBE, [_k("sim", "**")]),
        (WATCH, [_k("alive", "**")]),
    ]


def access_control(deployment: Deployment, peers: tuple[str, ...] = ()) -> dict[str, Any]:
    """The router's ``access_control`` section for ``deployment``, with ``peers`` (other
    sites' routers, by their certificates' names) under the site rules."""
    rules, subjects, policies = [], [], []
    grants = {role: role_grants(role) for role in deployment.roles}
    grants |= {person: person_grants(person) for person in deployment.people}
    if peers:
        grants[SITE] = site_grants()
    for identity, allowed in grants.items():
        if not allowed:
            continue
        ids = []
        for n, (messages, key_exprs) in enumerate(allowed):
            rule_id = f"{identity}-{n}"
            rules.append({"id": rule_id, "permission": "allow", "flows": ["ingress"],
                          "messages": messages, "key_exprs": key_exprs})  # fmt: skip
            ids.append(rule_id)
        who = {"cert_common_names": list(peers)} if identity == SITE else {"usernames": [identity]}
        subjects.append({"id": identity, **who})
        policies.append({"id": identity, "rules": ids, "subjects": [identity]})
    rules.append({"id": "deliver", "permission": "allow", "flows": ["egress"],
                  "messages": EVERYTHING, "key_exprs": [_k("**")]})  # fmt: skip
    subjects.append({"id": "anyone"})
    policies.append({"id": "deliver", "rules": ["deliver"], "subjects": ["anyone"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}  # fmt: skip
