"""The key space: the only module that knows key strings (see DESIGN.md, "Key space").

Every key starts with a namespace, ``tt`` unless ``TABLETALK_NAMESPACE`` says otherwise, so
two deployments can share one router without hearing each other.
"""

from __future__ import annotations

import os
import re

NAMESPACE_ENV = "TABLETALK_NAMESPACE"
DEFAULT_NAMESPACE = "tt"
_CHUNK_RE = re.compile(r"^[A-Za-z0-9_.\-]+$")


def _chunk(value: str, what: str) -> str:
    """Refuse values that would change the shape of a key (``/``, wildcards, spaces)."""
    if not _CHUNK_RE.match(value):
        raise ValueError(f"bad {what} {value!r}: use letters, digits, '_', '-' or '.'")
    return value


def namespace() -> str:
    ns = os.environ.get(NAMESPACE_ENV, DEFAULT_NAMESPACE) or DEFAULT_NAMESPACE
    for part in ns.split("/"):
        _chunk(part, f"{NAMESPACE_ENV} part")
    return ns


def _key(*parts: str) -> str:
    return "/".join((namespace(), *parts))


def _parse_area_key(
    area: str, key: str, leaves: frozenset[str], what: str = "user"
) -> tuple[str, str]:
    """``tt/<area>/<name>/<leaf>`` → (name, leaf); ValueError for any other key."""
    prefix = _key(area) + "/"
    rest = key[len(prefix) :] if key.startswith(prefix) else ""
    name, _, leaf = rest.partition("/")
    if not name or leaf not in leaves:
        raise ValueError(f"not {'an' if area[0] in 'aeiou' else 'a'} {area} key: {key!r}")
    return _chunk(name, what), leaf


# liveliness and health
def alive(role: str, service_id: str) -> str:
    return _key("alive", _chunk(role, "role"), _chunk(service_id, "service id"))


def alive_all() -> str:
    return _key("alive", "**")


def parse_alive(key: str) -> tuple[str, str]:
    """``tt/alive/<role>/<id>`` → (role, id); ValueError for any other key."""
    prefix = _key("alive") + "/"
    rest = key[len(prefix) :] if key.startswith(prefix) else ""
    role, _, service_id = rest.partition("/")
    if not role or not service_id or "/" in service_id:
        raise ValueError(f"not a liveliness key: {key!r}")
    return role, service_id


def info(role: str, service_id: str) -> str:
    return _key("info", _chunk(role, "role"), _chunk(service_id, "service id"))


# sim host
SIM_LEAVES = frozenset({"obs", "reset", "skill", "state", "disturb", "frame"})


def sim(robot: str, leaf: str) -> str:
    if leaf not in SIM_LEAVES:
        raise ValueError(f"unknown sim key {leaf!r}")
    return _key("sim", _chunk(robot, "robot id"), leaf)


def sim_camera(robot: str, camera: str) -> str:
    return _key("sim", _chunk(robot, "robot id"), "camera", _chunk(camera, "camera name"))


def sim_all(leaf: str) -> str:
    """Every robot's ``leaf``: ``tt/sim/*/<leaf>``."""
    if leaf not in SIM_LEAVES:
        raise ValueError(f"unknown sim key {leaf!r}")
    return _key("sim", "*", leaf)


def sim_camera_all() -> str:
    """Every camera of every robot: ``tt/sim/*/camera/*``."""
    return _key("sim", "*", "camera", "*")


def parse_sim(key: str) -> tuple[str, str]:
    """``tt/sim/<robot>/<leaf>`` → (robot, leaf); ValueError for any other key."""
    return _parse_area_key("sim", key, SIM_LEAVES, "robot id")


def parse_sim_camera(key: str) -> tuple[str, str]:
    """``tt/sim/<robot>/camera/<name>`` → (robot, camera); ValueError for any other key."""
    prefix = _key("sim") + "/"
    parts = key[len(prefix) :].split("/") if key.startswith(prefix) else []
    if len(parts) != 3 or parts[1] != "camera" or not parts[0] or not parts[2]:
        raise ValueError(f"not a sim camera key: {key!r}")
    return _chunk(parts[0], "robot id"), _chunk(parts[2], "camera name")


# model host
def model(leaf: str) -> str:
    if leaf not in {"step", "plan", "answer"}:
        raise ValueError(f"unknown model key {leaf!r}")
    return _key("model", leaf)


# profiles
PROFILE_OPERATIONS = frozenset(
    {"get", "apply", "retrieve", "infer", "export", "import", "forget", "changed"}
)


def profiles(user: str, operation: str) -> str:
    if operation not in PROFILE_OPERATIONS:
        known = ", ".join(sorted(PROFILE_OPERATIONS))
        raise ValueError(f"unknown profile operation {operation!r} (known: {known})")
    return _key("profiles", _chunk(user, "user"), operation)


def profiles_all(operation: str) -> str:
    """One queryable for every user: ``tt/profiles/*/<operation>``."""
    if operation not in PROFILE_OPERATIONS:
        raise ValueError(f"unknown profile operation {operation!r}")
    return _key("profiles", "*", operation)


def parse_profiles(key: str) -> tuple[str, str]:
    """``tt/profiles/<user>/<operation>`` → (user, operation); ValueError for any other key."""
    return _parse_area_key("profiles", key, PROFILE_OPERATIONS)


def profiles_changed(user: str) -> str:
    return profiles(user, "changed")


# assistant
ASSISTANT_LEAVES = frozenset({"in", "events"})


def assistant(user: str, leaf: str) -> str:
    if leaf not in ASSISTANT_LEAVES:
        raise ValueError(f"unknown assistant key {leaf!r}")
    return _key("assistant", _chunk(user, "user"), leaf)


def assistant_all(leaf: str) -> str:
    """Every user's conversation: ``tt/assistant/*/<leaf>``."""
    if leaf not in ASSISTANT_LEAVES:
        raise ValueError(f"unknown assistant key {leaf!r}")
    return _key("assistant", "*", leaf)


def parse_assistant(key: str) -> tuple[str, str]:
    """``tt/assistant/<user>/<leaf>`` → (user, leaf); ValueError for any other key."""
    return _parse_area_key("assistant", key, ASSISTANT_LEAVES)


# benchmarks
def bench(leaf: str) -> str:
    return _key("bench", _chunk(leaf, "bench key"))
