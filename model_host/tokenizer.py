"""A real subword tokenizer: byte-level BPE trained with the `tokenizers` library on the task
prompts and answers, with entity tokens and the model's markers as atomic specials. Any input
string, unknown words included, tokenizes (bytes are the fallback alphabet)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers

from model_host.features import MAX_OBJECTS
from model_host.points import POINT

PAD, BOS, EOS, OBS = "<pad>", "<bos>", "<eos>", "<observation>"
ENTITIES = tuple(f"<obj_{i}>" for i in range(1, MAX_OBJECTS + 1))
SPECIALS = (PAD, BOS, EOS, OBS, *ENTITIES, POINT)
DEFAULT_VOCAB = 2048


def train(corpus: Iterable[str], vocab_size: int = DEFAULT_VOCAB) -> Tokenizer:
    tokenizer = Tokenizer(models.BPE())
    tokenizer.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    tokenizer.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=vocab_size,
        special_tokens=list(SPECIALS),
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
        show_progress=False,
    )
    tokenizer.train_from_iterator(corpus, trainer=trainer)
    return tokenizer


def load(path: str | Path) -> Tokenizer:
    return Tokenizer.from_file(str(path))


def with_point(tokenizer: Tokenizer) -> Tokenizer:
    """``tokenizer`` with the POINT special (appended, so every other id stays): what
    fine-tuning a checkpoint from before table points adds (model_host/points.py)."""
    if tokenizer.token_to_id(POINT) is None:
        tokenizer.add_special_tokens([POINT])
    return tokenizer


def knows_points(tokenizer: Tokenizer) -> bool:
    return tokenizer.token_to_id(POINT) is not None


def special_id(tokenizer: Tokenizer, token: str) -> int:
    token_id = tokenizer.token_to_id(token)
    if token_id is None:
        raise KeyError(f"tokenizer has no special token {token!r}")
    return token_id


def decode(tokenizer: Tokenizer, ids: list[int]) -> str:
    """Text for ``ids``, keeping entity tokens (they are specials) and dropping the markers."""
    markers = {special_id(tokenizer, t) for t in (PAD, BOS, EOS, OBS)}
    return tokenizer.decode([i for i in ids if i not in markers], skip_special_tokens=False)
