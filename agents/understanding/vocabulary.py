"""The words an understanding model was trained on, saved with it: what a typo in a message
is corrected towards before the encoder reads it (language.spelling.Speller).

Typos are words the encoder's tokenizer can only cut into pieces ("bback" -> b, ##back),
so the heads see states they were rarely trained on; the same word spelled right gives the
states they know. The vocabulary is the training corpus's words that are common in it (the
generator's own seeded typos are rare, so they fall under MIN_SHARE); the message's words
as said are kept for its Request (each ``said``), only the encoder reads the corrected ones.

`python -m agents.understanding.vocabulary --help` writes one for a checkpoint.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from collections.abc import Callable, Iterable
from pathlib import Path

from language.spelling import Speller

VOCABULARY_FILE = "vocabulary.json"
MIN_SHARE = 1 / 4000  # a word in at least one of 4,000 training utterances is the corpus's
VOCABULARY_UTTERANCES = 20_000  # generated train-family utterances counted by the CLI


def count_words(messages: Iterable[list[str]]) -> dict[str, int]:
    """The corpus's common words (alphabetic, said at least MIN_SHARE times per message
    over all its messages) with how often each is said."""
    counts: Counter[str] = Counter()
    n = 0
    for ws in messages:
        counts.update(ws)
        n += 1
    if n == 0:
        raise ValueError("no messages to count words in")
    least = max(1, round(MIN_SHARE * n))
    return {w: c for w, c in sorted(counts.items()) if c >= least and w.isalpha()}


def build(utterances: int = VOCABULARY_UTTERANCES, seed: int = 0) -> dict[str, int]:
    """The vocabulary of ``utterances`` generated train-family messages: what training saves
    with a checkpoint and the command writes."""
    from agents.understanding.generator import generate

    return count_words(e.words for e in generate(utterances, seed, "train"))


def save(counts: dict[str, int], folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / VOCABULARY_FILE).write_text(json.dumps(counts, indent=0, sort_keys=True) + "\n")


def load(folder: Path) -> dict[str, int]:
    """The checkpoint's vocabulary; a checkpoint saved without one corrects nothing."""
    path = folder / VOCABULARY_FILE
    if not path.exists():
        return {}
    counts = json.loads(path.read_text())
    if not isinstance(counts, dict):
        raise ValueError(f"{path}: a word -> count object, not {type(counts).__name__}")
    bad = [(w, c) for w, c in counts.items() if not isinstance(c, int) or c < 1]
    if bad:
        raise ValueError(f"{path}: counts must be positive integers, not {bad[:3]}")
    return counts


def speller(folder: Path, known: Callable[[str], bool]) -> Speller:
    """The speller of the checkpoint in ``folder``; ``known`` is the encoder's
    TextModel.knows, so a real word outside the corpus ("sister") is left alone."""
    return Speller(load(folder), known=known)


def main() -> None:
    from agents.understanding.understander import CHECKPOINT

    parser = argparse.ArgumentParser(
        prog="python -m agents.understanding.vocabulary",
        description="Write a checkpoint's vocabulary (what typos are corrected towards) "
        "from generated utterances of the train template families.",
    )
    parser.add_argument("--checkpoint", type=Path, default=CHECKPOINT)
    parser.add_argument("--utterances", type=int, default=VOCABULARY_UTTERANCES)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.utterances < 1:
        parser.error(f"bad --utterances {args.utterances}: at least 1")
    counts = build(args.utterances, args.seed)
    save(counts, args.checkpoint)
    print(f"{len(counts)} words written to {args.checkpoint / VOCABULARY_FILE}")


if __name__ == "__main__":
    main()
