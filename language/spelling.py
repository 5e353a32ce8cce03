"""Typos read as the words they stand for: one module for every reader that corrects them.

A typo here is one edit: a letter dropped, doubled, swapped with the next, or struck on a
neighbouring key (the slips people make on a keyboard), or, less often, any other letter
added or changed. ``Speller`` reads a word it does not know as the likeliest word of its
vocabulary one such edit away: the word's count in the reader's own corpus times how
likely the slip is (a noisy channel, as in Kernighan, Church and Gale 1990), so "bback" is
"back" (a doubled letter) rather than "black" (an unlikely substitution), and "qhere" is
"where" (a neighbouring key) rather than "there".
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from functools import lru_cache

# A QWERTY key's neighbours: a slip of the finger strikes one of these instead.
KEYBOARD_NEIGHBOURS = {
    "a": "qsz", "b": "vgn", "c": "xdv", "d": "sfe", "e": "wrd", "f": "dgr", "g": "fht",
    "h": "gjy", "i": "uok", "j": "hku", "k": "jli", "l": "kop", "m": "nk", "n": "bmj",
    "o": "ipl", "p": "ol", "q": "wa", "r": "etf", "s": "adw", "t": "ryg", "u": "yij",
    "v": "cbf", "w": "qes", "x": "zcs", "y": "tuh", "z": "xa",
}  # fmt: skip

LIKELY_SLIP = 1.0  # a dropped, doubled or swapped letter, or a neighbouring key
UNLIKELY_SLIP = 0.1  # any other letter added or changed
MIN_LENGTH = 3  # shorter words are one edit from too many others to be corrected
SPELL_CACHE = 65_536  # words remembered per speller (messages repeat their words)


def deletions(word: str) -> set[str]:
    """``word`` with each one of its letters left out."""
    return {word[:i] + word[i + 1 :] for i in range(len(word))}


def one_edit(a: str, b: str) -> bool:
    """Whether ``a`` and ``b`` differ by one letter added, dropped or changed, or two
    neighbours swapped ("blok" and "block" do, "bowel" and "bowl" do, "bowl" and "bowl" not)."""
    return slip(a, b) is not None


def slip(typed: str, word: str) -> float | None:
    """How likely ``typed`` is as one slip in typing ``word`` (LIKELY_SLIP or UNLIKELY_SLIP),
    or None when it is not one edit from it."""
    if typed == word or abs(len(typed) - len(word)) > 1:
        return None
    if len(typed) == len(word):
        diff = [i for i in range(len(word)) if typed[i] != word[i]]
        if len(diff) == 1:
            neighbour = typed[diff[0]] in KEYBOARD_NEIGHBOURS.get(word[diff[0]], "")
            return LIKELY_SLIP if neighbour else UNLIKELY_SLIP
        i, j = diff[0], diff[-1]
        swapped = len(diff) == 2 and j == i + 1 and typed[i] == word[j] and typed[j] == word[i]
        return LIKELY_SLIP if swapped else None
    if len(typed) < len(word):  # a letter dropped
        ok = any(word[:i] + word[i + 1 :] == typed for i in range(len(word)))
        return LIKELY_SLIP if ok else None
    for i in range(len(typed)):  # a letter added: doubled (likely) or any other
        if typed[:i] + typed[i + 1 :] == word:
            doubled = (i > 0 and typed[i - 1] == typed[i]) or (
                i + 1 < len(typed) and typed[i + 1] == typed[i]
            )
            return LIKELY_SLIP if doubled else UNLIKELY_SLIP
    return None


class Speller:
    """Corrects the words a reader's vocabulary does not hold towards those it does.

    ``counts`` is how often each word of the vocabulary occurs in the reader's corpus (equal
    counts when it has none); a word ``known`` as a word of its own (the encoder's tokenizer
    holds it whole: "rinse", "music") is left as it is, and so is a word whose likeliest
    readings tie."""

    def __init__(
        self, counts: Mapping[str, int], known: Callable[[str], bool] = lambda word: False,
        min_length: int = MIN_LENGTH,
    ) -> None:  # fmt: skip
        if min_length < 1:
            raise ValueError(f"bad min_length {min_length!r}: at least 1")
        self.counts = dict(counts)
        self.known = known
        self.min_length = min_length
        index: dict[str, set[str]] = {}
        for word in self.counts:
            for key in deletions(word) | {word}:
                index.setdefault(key, set()).add(word)
        self._index = {key: frozenset(ws) for key, ws in index.items()}
        self.correct = lru_cache(maxsize=SPELL_CACHE)(self._correct)

    def __call__(self, words: Iterable[str]) -> list[str]:
        """Each word corrected (lower-cased words, as agents.understanding.tags.words gives)."""
        return [self.correct(w) for w in words]

    def candidates(self, word: str) -> dict[str, float]:
        """Each vocabulary word ``word`` may be a slip of, with its score (count x slip)."""
        near: set[str] = set()
        for key in deletions(word) | {word}:
            near |= self._index.get(key, frozenset())
        scored = {c: slip(word, c) for c in near}
        return {c: self.counts[c] * s for c, s in scored.items() if s is not None}

    def _correct(self, word: str) -> str:
        if word in self.counts or len(word) < self.min_length or not word.isalpha():
            return word
        if self.known(word):
            return word
        ranked = sorted(self.candidates(word).items(), key=lambda kv: -kv[1])
        if not ranked or (len(ranked) > 1 and ranked[0][1] == ranked[1][1]):
            return word
        return ranked[0][0]
