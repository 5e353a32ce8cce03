"""Reading a profile for one turn: which preference says where an object goes, what the
favourite is, which constraints and policies hold. Profiles stores and retrieves; this
module only matches the structured values against objects in the scene."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from bus.preference_values import Confirmation, Name, Placement, Style, Subject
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
            score = subject_fit(p.value.subject, obj) if isinstance(p.value, Placement) else 0
            if score and (best is None or (score, p.valid_from) > best[:2]):
                best = (score, p.valid_from, p)
        return best[2] if best else None

    def favourite(self) -> Preference | None:
        return self.latest("favourite")

    def constraints(self) -> list[Preference]:
        return self.of_kind("constraint")

    def confirmation(self) -> str:
        """The confirmation policy: "always", "never", or "" when the person has not said."""
        p = self.latest("confirmation")
        return p.value.policy if p is not None and isinstance(p.value, Confirmation) else ""

    def verbosity(self) -> str:
        """The newest verbosity said ("brief", "detailed"), else ""; a tone is not one."""
        said = [(p.valid_from, p.value.verbosity) for p in self.of_kind("style")
                if isinstance(p.value, Style) and p.value.verbosity is not None]  # fmt: skip
        return max(said)[1] if said else ""

    def name(self) -> str:
        p = self.latest("name")
        return p.value.name if p is not None and isinstance(p.value, Name) else ""


def subject_fit(subject: Subject, obj: ObjectState) -> int:
    """0 when the subject does not fit the object, else how specific the fit is."""
    name = obj.name.lower()
    fits = {
        "object": lambda v: v in name or name in v,
        "color": lambda v: obj.color == v,
        "shape": lambda v: obj.shape == v,
        "category": lambda v: obj.category == v or (v == "block" and obj.kind == "block"),
    }
    score = 0
    for field_name, value in subject.fields().items():
        if not fits[field_name](value.lower()):
            return 0
        score += SUBJECT_WEIGHT[field_name]
    return score


def when_said(p: Preference) -> str:
    """ "on 12 Dec": how an explanation dates a preference (the person's own clock)."""
    said = time.localtime(p.said_at or p.valid_from)
    return "on " + time.strftime("%d %b", said).lstrip("0")


def cite(p: Preference) -> str:
    """'on 12 Dec you said "red things go top left"' (after "because")."""
    verb = "corrected me" if p.source == "correction" else "said"
    return f'{when_said(p)} you {verb}: "{p.words}"'
