"""Train the learned extraction's heads (profiles.extraction_model) on generated statements
(profiles.statements), choosing the epoch on the held-out dev writers' messages.

The encoder is frozen, so its word states are computed once and the heads train in minutes
on two cores. The held-out test writers are never read here: `tabletalk bench profiles`
scores them. `tabletalk train-extraction --help` lists the flags.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import random
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from language.run_log import Log
from profiles.extraction_align import align
from profiles.extraction_model import CHECKPOINT, ExtractionConfig, ExtractionModel
from profiles.extraction_sets import heldout_messages, score_extraction, training_messages
from profiles.statements import CLASS_INDEX, TAG_INDEX, Statement, generate, words

DATA_SEED = 1  # the generated statements' draw (the batch order has its own seed)
LOG_FILE = "train.log"
STATES_CHUNK = 2_000  # statements encoded per progress line


@dataclass(frozen=True)
class TrainConfig:
    train: int = 40_000
    epochs: int = 6
    batch: int = 64
    lr: float = 2e-3
    word_dropout: float = 0.1  # share of training words whose state is zeroed
    people_repeat: int = 0  # times each training writer's aligned message is trained on
    # beside the generated statements (extraction_sets.TRAIN_WRITERS); 0: statements alone
    seed: int = 0
    threads: int = 2
    out: Path = Path("runs/extraction")
    checkpoint: Path = CHECKPOINT
    model: ExtractionConfig = field(default_factory=ExtractionConfig)

    def __post_init__(self) -> None:
        for name in ("train", "epochs", "batch", "threads"):
            if getattr(self, name) < 1:
                raise ValueError(f"bad {name} {getattr(self, name)!r}: at least 1")
        if not 0 < self.lr < 1:
            raise ValueError(f"bad lr {self.lr!r}: within (0, 1)")
        if self.people_repeat < 0:
            raise ValueError(f"bad people_repeat {self.people_repeat!r}: 0 or more")
        if not 0 <= self.word_dropout < 1:
            raise ValueError(f"bad word_dropout {self.word_dropout!r}: within [0, 1)")


def _states(encoder, texts: list[list[str]], layers, cache: Path, log: Log) -> list[np.ndarray]:
    """Each statement's word states (float16), cached in ``cache`` under a hash of the
    encoder's version, the layers and the words, so a rerun with other training flags
    skips the encoder."""
    said = json.dumps([encoder.version, list(layers), texts])
    key = hashlib.sha256(said.encode()).hexdigest()[:12]
    path = cache / f"states-{key}.npz"
    if path.exists():
        saved = np.load(path)
        log(f"word states from {path}")
        return np.split(saved["states"], saved["offsets"][1:-1])
    out: list[np.ndarray] = []
    for i in range(0, len(texts), STATES_CHUNK):
        chunk = encoder.token_states(texts[i : i + STATES_CHUNK], layers)
        out.extend(s.astype(np.float16) for s in chunk)
        log(f"encoded {min(i + STATES_CHUNK, len(texts))} of {len(texts)} statements")
    offsets = np.cumsum([0, *(len(s) for s in out)])
    cache.mkdir(parents=True, exist_ok=True)
    np.savez(path, states=np.concatenate(out), offsets=offsets)
    return out


def people_statements(understanding, log: Log) -> list[Statement]:
    """The training writers' messages as statements: each label's class and the value spans
    profiles.extraction_align finds for it; a message whose spans do not decode to its
    label is left out (its class alone would teach its tags wrong)."""
    kept: list[Statement] = []
    messages = training_messages()
    for item in messages:
        got = align(item.text, item.ops, understanding.subject_of, understanding.model.knows)
        if got is not None and got.tags is not None:
            kept.append(Statement(item.text, words(item.text), got.tags, got.label))
    log(f"training writers: {len(kept)} of {len(messages)} messages aligned to their labels")
    return kept


def _batch(
    states: list[np.ndarray], rows: list[int], word_dropout: float, rng: np.random.Generator
):
    longest = max(len(states[i]) for i in rows)
    width = states[rows[0]].shape[1]
    x = np.zeros((len(rows), longest, width), np.float32)
    mask = np.zeros((len(rows), longest), bool)
    for k, i in enumerate(rows):
        n = len(states[i])
        x[k, :n] = states[i]
        mask[k, :n] = True
    if word_dropout:
        x[rng.random(mask.shape) < word_dropout] = 0.0
    return torch.from_numpy(x), torch.from_numpy(mask)


def main(config: TrainConfig, log: Log | None = None) -> dict:
    from language.encoder import TextModel
    from profiles.understanding import Understanding

    log = log or Log(config.out / LOG_FILE)
    torch.manual_seed(config.seed)
    torch.set_num_threads(config.threads)
    rng = np.random.default_rng(config.seed)
    shown = {k: v for k, v in vars(config).items() if k != "model"}
    log(f"config {shown}; heads {config.model.layers=} {config.model.hidden=}")
    encoder = TextModel(threads=config.threads)
    statements = generate(config.train, DATA_SEED)
    log(f"generated {len(statements)} statements")
    states = _states(encoder, [s.words for s in statements], config.model.layers, config.out, log)
    if config.people_repeat:  # encoded once, trained on people_repeat times
        people = people_statements(Understanding(encoder, learned=None), log)
        said = _states(encoder, [s.words for s in people], config.model.layers, config.out, log)
        statements += people * config.people_repeat
        states += said * config.people_repeat
    classes = torch.tensor([CLASS_INDEX[s.label] for s in statements])
    tags = [torch.tensor([TAG_INDEX[t] for t in s.tags]) for s in statements]
    dev = heldout_messages("dev")

    model = ExtractionModel(config.model)
    optimiser = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=0.01)
    steps = config.epochs * math.ceil(len(statements) / config.batch)
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimiser, lambda s: min(1.0, (s + 1) / 200) * 0.5 * (1 + math.cos(math.pi * s / steps))
    )
    understanding = Understanding(encoder, learned=model)
    best: tuple[float, int, dict] = (-1.0, 0, {})
    order = list(range(len(statements)))
    shuffle = random.Random(config.seed)
    for epoch in range(1, config.epochs + 1):
        model.train()
        shuffle.shuffle(order)
        total = 0.0
        for b in range(0, len(order), config.batch):
            rows = order[b : b + config.batch]
            x, mask = _batch(states, rows, config.word_dropout, rng)
            y_tags = torch.zeros(mask.shape, dtype=torch.long)
            for k, i in enumerate(rows):
                y_tags[k, : len(tags[i])] = tags[i]
            class_loss, tag_loss = model.loss(x, mask, classes[rows], y_tags)
            loss = class_loss + tag_loss
            optimiser.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            optimiser.step()
            schedule.step()
            total += float(loss.detach()) * len(rows)
        model.eval()
        score = score_extraction(understanding.extract_learned, dev)
        log(f"epoch {epoch}/{config.epochs} loss {total / len(order):.4f} | dev writers "
            f"P {score.precision:.4f} R {score.recall:.4f} F1 {score.f1:.4f}")  # fmt: skip
        if score.f1 > best[0]:
            best = (score.f1, epoch, copy.deepcopy(model.state_dict()))
    model.load_state_dict(best[2])
    model.eval()
    log(f"chosen epoch {best[1]} (dev writers F1 {best[0]:.4f})")
    sample = generate(2_000, DATA_SEED + 1)  # generated, not trained on: the templates' ceiling
    sample_states = encoder.token_states([s.words for s in sample], config.model.layers)
    hits = sum(model.read(x).label == s.label for x, s in zip(sample_states, sample, strict=True))
    log(f"generated held-out draw: class accuracy {hits / len(sample):.4f}")
    model.save(config.checkpoint)
    (config.checkpoint / LOG_FILE).write_text(log.path.read_text())
    log(f"saved {config.checkpoint}")
    return {"epoch": best[1], "dev_f1": best[0]}
