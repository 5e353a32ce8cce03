"""`tabletalk eval --templates`: a person's wording runs on exactly the split's episodes, and
a file that cannot be measured is refused naming what is wrong."""

from __future__ import annotations

import random
import re

import pytest

from tasks.prompts import WordingError, custom_wording, parse_wording
from tasks.suites import all_tasks

MINE = {"p1": ("Grab {e} for me.", "I would like {e} in my hand."), "t2": ("Sweep it all up.",)}


def _episode(task_id: str, seed: int):
    return all_tasks()[task_id].sample(random.Random(seed), 4, "test", seed)


@pytest.mark.parametrize("task_id", ["p1", "t2"])
def test_a_custom_wording_keeps_the_episode_and_changes_only_the_words(task_id):
    for seed in range(12):
        own = _episode(task_id, seed)
        with custom_wording(MINE):
            mine = _episode(task_id, seed)
        assert mine.scene == own.scene and mine.goal == own.goal
        slots = {"e": f"<obj_{own.goal.target}>"} if task_id == "p1" else {}
        assert mine.question in {t.format(**slots) for t in MINE[task_id]}
        assert own.question not in {t.format(**slots) for t in MINE[task_id]}


def test_outside_the_block_the_split_wording_is_back():
    with custom_wording(MINE):
        pass
    question = _episode("p1", 3).question
    assert not question.startswith("Grab") and "in my hand" not in question


@pytest.mark.parametrize(
    ("raw", "says"),
    [
        ({"zz": ["x"]}, "unknown family 'zz'"),
        ({"p1": ["Grab {x}"]}, "the family's slots are ['e']"),
        ({"p1": []}, "non-empty list"),
        (["Grab {e}"], "non-empty object"),
        ({"p1": ["Grab {e"]}, "bad template"),
    ],
)
def test_a_file_that_cannot_be_measured_is_refused_by_name(raw, says):
    with pytest.raises(WordingError, match=re.escape(says)):
        parse_wording(raw)
