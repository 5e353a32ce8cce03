"""What an instruction asks for, before personalisation: "put the red block on the blue one"
→ stack(subject="the red block", target="the blue one").

Only the shape of the request is read here; which objects the phrases mean is grounding's
job (against the live scene), and what "where I like it" means is the profile's.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Literal

from bus import vocab

Action = Literal["stack", "place", "put_in", "grasp", "tidy", "sort", "place_preferred"]

# constraint clauses a person may add; the model's own wording of each (tasks.prompts)
CLAUSES: tuple[tuple[re.Pattern[str], str], ...] = (
    (
        re.compile(
            r",?\s*(without touching|but (leave|don't touch)|but do not touch|and don't "
            r"touch|and do not touch|avoiding)\s+(?P<obj>the [a-z ]+?)(\s+alone)?(?=$|,| and )"
        ),
        "no_touch",
    ),
    (
        re.compile(r",?\s*(and )?(never|don't|do not) stack (more than|over) (two|2) high"),
        "max_height",
    ),
    (
        re.compile(
            r",?\s*(and )?keep the (centre|center|middle)( of the table)? (clear|free|empty)"
        ),
        "keep_clear",
    ),
)
PREFERRED_RE = re.compile(
    r"\b(where (i|we) (like|want|prefer) (it|them)|where (it|they) (belongs?|goes?|should go)"
    r"|in (its|their) (usual |proper )?places?|(its|their) usual spot|away)\b"
)
TIDY_RE = re.compile(
    r"\b(tidy|clean up|clear up|clean the table|put (everything|things|it all|"
    r"the things|all the things) away)\b"
)
SORT_RE = re.compile(r"\bsort\b.*\b(colou?rs?)\b.*\bcorners?\b")
GRASP_RE = re.compile(
    r"^(pick up|pick|grab|grasp|hold|lift|take|get hold of)\s+(?P<s>.+?)(\s+up)?$"
)
STACK_RE = re.compile(
    r"^(put|place|stack|set|move|lay)\s+(?P<s>.+?)\s+(on top of|onto|on to|on)\s+(?P<t>.+)$"
)
PUT_IN_RE = re.compile(
    r"^(put|place|drop|move|throw|toss)\s+(?P<s>.+?)\s+(into|in)\s+(?P<t>the [a-z ]*?(bin|tray))$"
)
PLACE_RE = re.compile(
    r"^(put|place|move|bring|push|slide|take|set)\s+(?P<s>.+?)\s+(in|to|into|at|over to|towards?)"
    r"\s+(?P<t>.+)$"
)
PREFERRED_SUBJECT_RE = re.compile(
    r"^(put|place|move|bring|take|set)\s+(?P<s>.+?)\s+" + PREFERRED_RE.pattern
)
VERB_RE = re.compile(
    r"^(please |could you |can you |would you |now )*(put|place|stack|set|move|"
    r"lay|pick|grab|grasp|hold|lift|take|get hold|bring|push|slide|drop|"
    r"throw|toss|tidy|clean|clear|sort)\b"
)
RELATIVE_RE = re.compile(
    r"\b(left|right) of\b|\bnext to\b|\bbeside\b|\bbehind\b|\bin front of\b|\bbetween\b"
)
SECOND_ACTION_RE = re.compile(
    r"(\band|\bthen|,)\s+(then\s+)?(put|place|stack|set|move|lay|pick|grab|grasp|hold|lift|take"
    r"|bring|push|slide|drop|throw|toss|tidy|sort)\b"
)
POLITE_RE = re.compile(r"^(please |could you |can you |would you |now |ok |okay )+")


@dataclass
class Clause:
    kind: str  # no_touch | max_height | keep_clear
    object: str = ""  # the phrase of the object not to touch


@dataclass
class Request:
    action: Action
    subject: str = ""  # a phrase: "the red block"
    target: str = ""  # a phrase ("the blue one", "the blue bin") or ""
    region: str = ""  # a region name for place: "top_left"
    clauses: list[Clause] = field(default_factory=list)
    text: str = ""  # what the person said


def normalise(text: str) -> str:
    low = text.strip().lower().rstrip(".!?")
    low = re.sub(r"\s+", " ", low)
    low = POLITE_RE.sub("", low)
    return re.sub(r"\s*,?\s*please$", "", low)


def looks_like_instruction(text: str) -> bool:
    return bool(VERB_RE.match(text.strip().lower()))


def _clauses(low: str) -> tuple[str, list[Clause]]:
    found = []
    for pattern, kind in CLAUSES:
        m = pattern.search(low)
        if m:
            found.append(Clause(kind, m.groupdict().get("obj") or ""))
            low = (low[: m.start()] + low[m.end() :]).strip()
    return low.strip(" ,"), found


def parse(text: str) -> Request | None:
    """The request in ``text``, or None when it is not an instruction we know (several
    actions in one message are not: said so, rather than read as one odd phrase)."""
    low, clauses = _clauses(normalise(text))
    if SECOND_ACTION_RE.search(low):
        return None
    if SORT_RE.search(low):
        return Request("sort", clauses=clauses, text=text)
    if TIDY_RE.search(low):
        return Request("tidy", clauses=clauses, text=text)
    m = PREFERRED_SUBJECT_RE.match(low)
    if m:
        return Request("place_preferred", subject=m["s"], clauses=clauses, text=text)
    m = GRASP_RE.match(low)
    if m:
        return Request("grasp", subject=m["s"], clauses=clauses, text=text)
    m = PUT_IN_RE.match(low)
    if m:
        return Request("put_in", subject=m["s"], target=m["t"], clauses=clauses, text=text)
    m = STACK_RE.match(low)
    if m and not vocab.find_region(m["t"]):
        return Request("stack", subject=m["s"], target=m["t"], clauses=clauses, text=text)
    m = PLACE_RE.match(low)
    if m and not RELATIVE_RE.search(m["t"]):  # "to the left of the cube" is not a region
        region = vocab.find_region(m["t"])
        if region:
            return Request("place", subject=m["s"], region=region, clauses=clauses, text=text)
    return None
