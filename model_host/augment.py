"""Entity relabelling: the same example with its objects renamed.

A scene of n objects always comes from the sim as <obj_1>..<obj_n>, so a model trained on
3-5 objects would never learn <obj_6>..<obj_16>. Relabelling maps the ids, in order, onto a
random increasing subset of 1..MAX_OBJECTS, and rewrites the observation, the prompt and
the answer alike. The map keeps the ids' order, so whatever the oracle decided by id order
(which block first) stays a consistent target.
"""

from __future__ import annotations

import random
import re

import msgspec

from bus.sim_messages import Observation
from model_host.features import MAX_OBJECTS

ENTITY_RE = re.compile(r"<obj_(\d+)>")


def relabel_map(ids: list[int], rng: random.Random) -> dict[int, int]:
    """Old id → new id: the sorted ids onto a random sorted subset of 1..MAX_OBJECTS."""
    old = sorted(ids)
    new = sorted(rng.sample(range(1, MAX_OBJECTS + 1), len(old)))
    return dict(zip(old, new, strict=True))


def relabel_text(text: str, mapping: dict[int, int]) -> str:
    return ENTITY_RE.sub(lambda m: f"<obj_{mapping[int(m.group(1))]}>", text)


def relabel_observation(obs: Observation, mapping: dict[int, int]) -> Observation:
    objects = [
        msgspec.structs.replace(
            o,
            id=mapping[o.id],
            entity=f"<obj_{mapping[o.id]}>",
            resting_on=None if o.resting_on is None else mapping[o.resting_on],
        )
        for o in obs.objects
    ]
    held = obs.gripper.holding
    gripper = msgspec.structs.replace(obs.gripper, holding=None if held is None else mapping[held])
    return msgspec.structs.replace(obs, objects=objects, gripper=gripper)


def relabel(
    body: str, answer: str, obs: Observation, rng: random.Random
) -> tuple[str, str, Observation]:
    mapping = relabel_map([o.id for o in obs.objects], rng)
    return (
        relabel_text(body, mapping),
        relabel_text(answer, mapping),
        relabel_observation(obs, mapping),
    )
