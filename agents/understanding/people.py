"""The held-out people's utterances (data/people.jsonl): messages written the way ten
different people talk, each labelled with its gold Request by the guide in data/PEOPLE.md.

They are never generated from the templates, so they measure how far the understanding
step carries beyond its own corpus; the writer is the split (hold out writers, not lines).
Decoding every label as a bus.request_messages.Request is what validates it.
"""

from __future__ import annotations

from pathlib import Path

import msgspec

from bus.request_messages import Request

PEOPLE_PATH = Path(__file__).resolve().parent / "data" / "people.jsonl"
TRAINING_PEOPLE_PATH = PEOPLE_PATH.with_name("people_train.jsonl")
WRITERS: tuple[str, ...] = tuple(f"w{n}" for n in range(1, 11))  # held out: dev and test
# Writers w1, w2, w9 and w10 are the people's dev split: they choose between trained models
# (for example the encoder layers read); w3..w8 are the test split, never trained or tuned
# on. w9 and w10 were written later, in the test writers' harder styles (hurried and
# casual; a chatty engineer), so that choosing on dev sees more than terse and polite.
DEV_WRITERS: tuple[str, ...] = ("w1", "w2", "w9", "w10")
TEST_WRITERS: tuple[str, ...] = tuple(f"w{n}" for n in range(3, 9))
# Writers w11..w32 (people_train.jsonl) are trained on: twenty-two more people, written later and
# apart from every held-out writer's lines, so that the tagger meets people's language and
# not only the templates'. No line of theirs is in the dev or test writers' file.
TRAIN_WRITERS: tuple[str, ...] = tuple(f"w{n}" for n in range(11, 33))


class PeopleExample(msgspec.Struct, forbid_unknown_fields=True, frozen=True, kw_only=True):
    """One labelled message. ``context`` is the previous turn, given only where the message
    leaves out its verb ("now the green one too") and so cannot be labelled alone."""

    writer: str  # w1 .. w10: who wrote it, the split
    text: str
    request: Request
    context: str = ""


class PeopleDataError(ValueError):
    """A line of people.jsonl that does not decode, or whose label disagrees with it."""


_DECODER = msgspec.json.Decoder(PeopleExample)


def load_people(
    path: Path = PEOPLE_PATH, writers: tuple[str, ...] = WRITERS
) -> list[PeopleExample]:
    """Every labelled message in file order, each by one of ``writers``; raises
    PeopleDataError naming the bad line."""
    examples = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            example = _DECODER.decode(line)
        except (msgspec.ValidationError, msgspec.DecodeError) as error:
            raise PeopleDataError(f"{path.name}:{number}: {error}") from None
        if example.writer not in writers:
            raise PeopleDataError(
                f"{path.name}:{number}: writer {example.writer!r} not one of {', '.join(writers)}"
            )
        if example.request.text != example.text:
            raise PeopleDataError(
                f"{path.name}:{number}: request.text {example.request.text!r} is not the "
                f"message {example.text!r}"
            )
        examples.append(example)
    return examples


def by_writer(examples: list[PeopleExample], writers: tuple[str, ...]) -> list[PeopleExample]:
    """The examples written by ``writers``: a held-out split."""
    unknown = set(writers) - set(WRITERS)
    if unknown:
        raise ValueError(f"unknown writers {sorted(unknown)}; the writers are {WRITERS}")
    return [example for example in examples if example.writer in writers]


def training_people() -> list[PeopleExample]:
    """The training writers' messages (people_train.jsonl, TRAIN_WRITERS): trained on."""
    return load_people(TRAINING_PEOPLE_PATH, TRAIN_WRITERS)
