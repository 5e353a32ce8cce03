"""Which task families make up each evaluation suite (ids as in DESIGN.md)."""

from __future__ import annotations

from tasks.base import Task
from tasks.langtable import BlockToBlock, OneSideTogether, SortIntoCorners
from tasks.mobile import Affordance, FailureDetection
from tasks.planning import (
    ConstrainedStack,
    GraspTask,
    PlaceTask,
    PointTask,
    StackOntoStack,
    StackTask,
)
from tasks.qa import ColorQuestion, FeasibilityQuestion, RelationQuestion, SideQuestion
from tasks.tidy import Tidy


def all_tasks() -> dict[str, Task]:
    tasks: list[Task] = [
        ColorQuestion(), SideQuestion(), RelationQuestion(), FeasibilityQuestion(),
        GraspTask(), StackTask(),
        PlaceTask(), BlockToBlock(), SortIntoCorners(), OneSideTogether(),
        Affordance(), FailureDetection(),
        Tidy(),
        ConstrainedStack("c1"), ConstrainedStack("c2"), ConstrainedStack("c3"),
        StackOntoStack(), PointTask(),
    ]  # fmt: skip
    return {t.id: t for t in tasks}


SUITES: dict[str, tuple[str, ...]] = {
    "tamp": ("q1", "q2", "q3", "q4", "p1", "p2"),
    "langtable": ("l1", "t1", "t2", "t3"),
    "mobile": ("af", "fd"),
    "tidy": ("ty",),
    "constraints": ("c1", "c2", "c3"),
    "assistant": ("p3", "l2"),  # what the assistant asks beyond PaLM-E's families
}
SUITES["all"] = tuple(t for suite in SUITES.values() for t in suite)
OBJECT_COUNTS = {"3-5": (3, 4, 5), "6": (6,), "8": (8,)}


def suite_tasks(suite: str) -> list[Task]:
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r} (known: {', '.join(SUITES)})")
    tasks = all_tasks()
    return [tasks[t] for t in SUITES[suite]]


def object_counts(spec: str) -> tuple[int, ...]:
    if spec not in OBJECT_COUNTS:
        raise ValueError(f"unknown object count {spec!r} (known: {', '.join(OBJECT_COUNTS)})")
    return OBJECT_COUNTS[spec]
