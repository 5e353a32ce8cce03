"""What the agents tests share: the shipped model, answering as the model host does."""

from __future__ import annotations

import pytest

from model_host.datagen import qa_prompt
from model_host.planner import DEFAULT_CHECKPOINT, LoadedModel


@pytest.fixture(scope="session")
def model():
    """The model's answer to a question about an observation (``Q: … A:``, greedy)."""
    loaded = LoadedModel(DEFAULT_CHECKPOINT)
    return lambda question, o: loaded.complete(qa_prompt(question), o)


@pytest.fixture(scope="session")
def reader():
    """The assistant's reader: the shipped understanding model, rules when it is unsure."""
    from agents.understanding.reader import Reader

    return Reader()
