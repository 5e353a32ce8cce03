"""Typos read as the words they are one letter from ("lft" -> left, "drawr" -> drawer), for
the words the world is named by (bus.vocab): what the learned extraction reads a value span
with, and what the statement generator's typos inside a value are checked against."""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

from bus import vocab
from language.spelling import Speller

SPELL_MIN_LEN = 4  # a word this long or longer may be read as the vocabulary word one edit away


_NAMED = (*vocab.COLORS, *vocab.SHAPES, *vocab.RECEPTACLES, *vocab.OBJECTS, *vocab.CATEGORIES,
          *vocab.CATEGORY_ALIASES, "left", "right", "top", "bottom", "middle", "centre",
          "center", "corner", "upper", "lower")  # fmt: skip
_SPELL_WORDS = frozenset(word for name in _NAMED for word in name.split())


@cache
def _speller() -> Speller:
    """The vocabulary's words, for the candidates one edit from a word."""
    return Speller(dict.fromkeys(_SPELL_WORDS, 1))


def spelled(text: str, known: Callable[[str], bool] = lambda word: False) -> str:
    """``text`` with each word that is one typo from a vocabulary word read as that word
    ("teh reds top lft" -> "teh reds top left"). A word ``known`` as a word of its own (the
    encoder's tokenizer holds it whole: "back") is never read as another ("black")."""
    out = []
    for word in text.lower().split():
        if known(word):
            pass
        elif len(word) >= SPELL_MIN_LEN - 1 and word not in _SPELL_WORDS:
            near = list(_speller().candidates(word))
            if len(word) < SPELL_MIN_LEN:  # a short word only towards the shortest it may be
                near = [w for w in near if len(w) == SPELL_MIN_LEN]
            word = near[0] if len(near) == 1 else word
        out.append(word)
    return " ".join(out)
