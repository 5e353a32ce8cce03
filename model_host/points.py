"""Table points in prompts: the model reads and writes ``<point>``, never the digits.

An l2 instruction ("Put <obj_2> at [0.12, -0.05].") names an exact table point, and the plan
must place there: `place <obj_2> at [0.12, -0.05]`. A small model asked to copy a dozen digit
tokens gets some of them wrong (fine-tuned 1,000 steps on the digits, it wrote "[0.2, 0.0]"
for every point), and one wrong digit puts the object somewhere else without anyone noticing.
So the point is bound like an entity: the prompt carries the token ``<point>`` where the
digits stood (instruction and steps so far alike), the model plans with it, and the host
writes the instruction's own digits back into the step it chose. A prompt names at most one
point (an instruction asks for one place).
"""

from __future__ import annotations

import re

POINT = "<point>"
POINT_RE = re.compile(r"\[\s*-?\d+(?:\.\d+)?\s*,\s*-?\d+(?:\.\d+)?\s*\]")


def hide_point(text: str) -> tuple[str, str | None]:
    """``text`` with its point written as POINT, and the point as it was written (None
    when there is none); ValueError when it names two different points."""
    found = {match.group(0) for match in POINT_RE.finditer(text)}
    if len(found) > 1:
        raise ValueError(f"a prompt names one table point, not {len(found)}: {sorted(found)}")
    if not found:
        return text, None
    (point,) = found
    return text.replace(point, POINT), point


def show_point(step: str, point: str | None) -> str:
    """The model's step with POINT written back as the prompt's point; ValueError when the
    model names a point the prompt did not give."""
    if POINT not in step:
        return step
    if point is None:
        raise ValueError(f"the step {step!r} places at a point, but the prompt named none")
    return step.replace(POINT, point)
