"""Reading a profile for one turn: which preference says where an object goes, what the
favourite is, which constraints and policies hold. Profiles stores and retrieves; this
module only matches the structured values against objects in the scene."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from bus.profile_messages import Preference
from bus.sim_messages import ObjectState

# how specific a placement rule's subject is: the most specific rule that fits wins
SUBJECT_WEIGHT = {"object": 8, "color": 4, "shape": 2, "category": 1}


@dataclass
class Profile:
    """The active preferences of one user, as the turn starts."""

    preferences: list[Preference] = field(default_factory=list)

    def of_kind(self, kind: str) -> list[Preference]:
        return [p for p in self.preferences if p.kind == kind]

    def latest(self, kind: str) -> Preference | None:
        found = self.of_kind(kind)
        return max(found, key=lambda p: p.valid_from) if found else None

    def placement_for(self, obj: ObjectState) -> Preference | None:
        """The most specific placement rule whose subject fits ``obj`` (newest on a tie)."""
        best: tuple[int, float, Preference] | None = None
        for p in self.of_kind("placement"):
            score = subject_fit(p.value.get("subject", {}), obj)
            if score and (best is None or (score, p.valid_from) > best[:2]):
                best = (score, p.valid_from, p)
        return best[2] if best else None

    def favourite(self) -> Preference | None:
        return self.latest("favourite")

    def constraints(self) -> list[Preference]:
        return self.of_kind("constraint")

    def confirmation(self) -> str:
        p = self.latest("confirmation")
        return str(p.value.get("policy", "")) if p else ""

    def verbosity(self) -> str:
        p = self.latest("style")
        return str(p.value.get("verbosity", "")) if p else ""

    def name(self) -> str:
        p = self.latest("name")
        return str(p.value.get("name", "")) if p else ""


def subject_fit(subject: dict, obj: ObjectState) -> int:
    """0 when the subject does not fit the object, else how specific the fit is."""
    if not subject:
        return 0
    score = 0
    for key, value in subject.items():
        value = str(value).lower()
        if key == "object":
            ok = value in obj.name.lower() or obj.name.lower() in value
        elif key == "color":
            ok = obj.color == value
        elif key == "shape":
            ok = obj.shape == value
        elif key == "category":
            ok = obj.category == value or (value == "block" and obj.kind == "block")
        else:
            ok = False
        if not ok:
            return 0
        score += SUBJECT_WEIGHT.get(key, 1)
    return score


def when_said(p: Preference) -> str:
    """ "on 12 Dec": how an explanation dates a preference (the person's own clock)."""
    said = time.localtime(p.said_at or p.valid_from)
    return "on " + time.strftime("%d %b", said).lstrip("0")


def cite(p: Preference) -> str:
    """'on 12 Dec you said "red things go top left"' (after "because")."""
    verb = "corrected me" if p.source == "correction" else "said"
    return f'{when_said(p)} you {verb}: "{p.words}"'
