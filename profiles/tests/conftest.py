"""One real all-MiniLM-L6-v2 for the whole test session (loading takes seconds)."""

from __future__ import annotations

import pytest

from language.encoder import TextModel


@pytest.fixture(scope="session")
def model() -> TextModel:
    return TextModel()
