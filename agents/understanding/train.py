"""Train the understanding heads: `python -m agents.understanding.train --help`.

Generated utterances of the TRAIN template families, and with ``--people-repeat N`` the
training writers' lines (people.TRAIN_WRITERS, tagged by align.py) N times each, are encoded
once (frozen MiniLM word states, cached as fp16 under runs/understanding/), the heads train
on them, the epoch is picked on the DEV families, and the report is on the TEST families
(never seen in training or tuning) and on the people's utterances by the test writers (the
dev writers' are reported beside, to choose between runs), beside today's rules on the same
messages. The best epoch's weights are written to agents/understanding/checkpoint/ with the
training log.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import msgspec
import numpy as np
import torch

from agents.understanding import vocabulary
from agents.understanding.align import align
from agents.understanding.evaluate import (
    Gold,
    Scores,
    generated,
    model_readings,
    people,
    previous_verbs,
    rules_readings,
    score,
)
from agents.understanding.model import ModelConfig, UnderstandingModel, pad, pad_pieces
from agents.understanding.people import DEV_WRITERS, training_people
from agents.understanding.tags import TAG_INDEX, words
from agents.understanding.understander import CHECKPOINT, encoder_inputs
from language.encoder import TextModel, WordPieces
from language.run_log import Log
from language.spelling import Speller

RUNS = Path("runs/understanding")
LOG_FILE = "train.log"
REPORT_FILE = "report.json"
ENCODE_CHUNK = 2048  # utterances per encoder call, so progress shows
PROGRESS_EVERY = 200  # training steps between progress lines


@dataclass(frozen=True)
class TrainConfig:
    train: int = 40_000  # generated training utterances (train families)
    dev: int = 3_000  # to pick the epoch on (dev families)
    test: int = 3_000  # the report (test families, held out)
    epochs: int = 10
    batch: int = 128
    lr: float = 2e-3
    weight_decay: float = 0.01
    word_dropout: float = 0.1  # share of training words whose state is zeroed (read context)
    top_lr: float = 1e-4  # a tuned top's peak learning rate (pretrained: moved gently)
    threads: int = 2  # torch threads for encoding and training
    people_repeat: int = 0  # times each training writer's message (people.TRAIN_WRITERS) is
    # in the training set beside the generated ones; 0 trains on the templates alone
    spell_training: bool = False  # correct the training messages' typos too (1), or only the
    # messages it is measured and served on (0: it trains on typos as typed, and chose so on
    # dev: families 0.9810 vs 0.9740, the same seed)
    seed: int = 0
    out: Path = RUNS
    checkpoint: Path = CHECKPOINT
    model: ModelConfig = field(default_factory=ModelConfig)

    def __post_init__(self) -> None:
        for name in ("train", "dev", "test", "epochs", "batch", "threads"):
            if getattr(self, name) < 1:
                raise ValueError(f"bad {name} {getattr(self, name)!r}: at least 1")
        if self.people_repeat < 0:
            raise ValueError(f"bad people_repeat {self.people_repeat!r}: 0 or more")
        if not 0.0 <= self.word_dropout < 1.0:
            raise ValueError(f"bad word_dropout {self.word_dropout!r}: within [0, 1)")
        for name in ("lr", "top_lr"):
            if not getattr(self, name) > 0:
                raise ValueError(f"bad {name} {getattr(self, name)!r}: must be positive")


class Report(msgspec.Struct):
    """What training measured: the chosen epoch and every split's scores beside the rules'."""

    epoch: int
    train_utterances: int
    dev_utterances: int
    parameters: int
    seconds: float
    train: Scores
    dev: Scores
    test: Scores
    people: Scores  # the test writers (people.TEST_WRITERS)
    people_dev: Scores  # the dev writers (people.DEV_WRITERS): may choose between runs
    rules_test: Scores
    rules_people: Scores
    people_train: Scores | None = None  # the training writers, where trained on (their train)


def _cache_path(
    encoder: TextModel, messages: list[list[str]], out: Path, stem: str, what: str
) -> Path:  # fmt: skip
    """The cache file of these exact messages encoded by this encoder into ``what``."""
    key = hashlib.sha256(f"{encoder.version} {what}".encode())
    for ws in messages:
        key.update("\x1f".join(ws).encode() + b"\x1e")
    return out / f"{stem}-{key.hexdigest()[:12]}.npz"


def encode_cached(
    encoder: TextModel, messages: list[list[str]], out: Path, name: str,
    log: Callable[[str], None], layers: tuple[int, ...] = (-1,),
) -> list[np.ndarray]:  # fmt: skip
    """Each message's word states, read from ``out`` when these exact messages were encoded
    before by this encoder, else encoded and written there (fp16)."""
    path = _cache_path(encoder, messages, out, f"states-{name}", f"layers {layers}")
    if path.exists():
        cached = np.load(path)
        flat, offsets = cached["states"], cached["offsets"]
        log(f"{name}: {len(messages)} messages' states from {path}")
    else:
        chunks: list[np.ndarray] = []
        for start in range(0, len(messages), ENCODE_CHUNK):
            chunk = messages[start : start + ENCODE_CHUNK]
            part = encoder.token_states(chunk, layers)
            chunks += [s.astype(np.float16) for s in part]
            log(f"{name}: encoded {min(start + ENCODE_CHUNK, len(messages))}/{len(messages)}")
        offsets = np.cumsum([0, *(len(c) for c in chunks)])
        flat = np.concatenate(chunks)
        out.mkdir(parents=True, exist_ok=True)
        np.savez(path, states=flat, offsets=offsets)
        log(f"{name}: cached {flat.shape[0]} word states ({flat.nbytes / 1e6:.0f} MB) to {path}")
    return [flat[offsets[i] : offsets[i + 1]] for i in range(len(messages))]


def encode_pieces_cached(
    encoder: TextModel, messages: list[list[str]], out: Path, name: str,
    log: Callable[[str], None], layer: int,
) -> list[WordPieces]:  # fmt: skip
    """Each message's wordpiece states after the encoder's first ``layer`` layers (what a
    tuned top reads), cached in ``out`` like ``encode_cached``."""
    path = _cache_path(encoder, messages, out, f"pieces-{name}", f"pieces {layer}")
    if path.exists():
        cached = np.load(path)
        log(f"{name}: {len(messages)} messages' wordpiece states from {path}")
    else:
        parts: list[WordPieces] = []
        for start in range(0, len(messages), ENCODE_CHUNK):
            chunk = messages[start : start + ENCODE_CHUNK]
            parts += encoder.wordpiece_states(chunk, layer)
            log(f"{name}: encoded {min(start + ENCODE_CHUNK, len(messages))}/{len(messages)}")
        cached = {
            "states": np.concatenate([p.states.astype(np.float16) for p in parts]),
            "offsets": np.cumsum([0, *(len(p.states) for p in parts)]),
            "first": np.concatenate([p.first for p in parts]),
            "word_offsets": np.cumsum([0, *(len(p.first) for p in parts)]),
        }
        out.mkdir(parents=True, exist_ok=True)
        np.savez(path, **cached)
        log(f"{name}: cached {len(cached['states'])} wordpiece states to {path}")
    states, offsets = cached["states"], cached["offsets"]
    first, word_offsets = cached["first"], cached["word_offsets"]
    return [
        WordPieces(
            states[offsets[i] : offsets[i + 1]], first[word_offsets[i] : word_offsets[i + 1]]
        )
        for i in range(len(messages))
    ]


def encoded(
    encoder: TextModel, golds: list[Gold], config: TrainConfig, name: str,
    log: Callable[[str], None], speller: Speller,
) -> list:  # fmt: skip
    """What the model reads of each message, its typos corrected by ``speller``: word
    states (frozen heads) or wordpiece states under a tuned top."""
    model = config.model
    messages = [speller(g.words) for g in golds]
    if model.tune_top:
        return encode_pieces_cached(encoder, messages, config.out, name, log, model.frozen_layer)
    return encode_cached(encoder, messages, config.out, name, log, model.layers)


def people_to_train_on(log: Callable[[str], None]) -> list[Gold]:
    """The training writers' messages, each with the tags :func:`align` lays its label onto
    (None where none decode back to it: such a message still teaches intent and kind)."""
    golds = [
        Gold(e.text, words(e.text), e.request,
             align(e.text, e.request, follows_turn=bool(e.context)), e.context)
        for e in training_people()
    ]  # fmt: skip
    aligned = sum(g.tags is not None for g in golds)
    log(f"training writers: {len(golds)} messages, {aligned} with tags aligned to their labels")
    return golds


def targets(golds: list[Gold], config: ModelConfig) -> tuple[np.ndarray, np.ndarray, list]:
    """Label indices: intents, question kinds (-1 for a message that is not a question), tags."""
    intent_index = {k: i for i, k in enumerate(config.intents)}
    kind_index = {k: i for i, k in enumerate(config.question_kinds)}
    intents = np.array([intent_index[g.request.intent] for g in golds])
    kinds = np.array(
        [kind_index[g.request.question.kind] if g.request.question else -1 for g in golds]
    )
    tags = [np.array([TAG_INDEX[t] for t in g.tags or []]) for g in golds]
    return intents, kinds, tags


def evaluate(
    model: UnderstandingModel, golds: list[Gold], inputs: list, batch: int = 512,
    encoder: TextModel | None = None, speller: Speller | None = None,
) -> Scores:  # fmt: skip
    """Scores of ``model`` on ``golds``, read from ``encoded``'s inputs; a message with a
    context turn gets that turn's verb as the model reads it (``encoder`` encodes it,
    through ``speller``)."""
    predictions = []
    for start in range(0, len(golds), batch):
        chunk = inputs[start : start + batch]
        predictions += model.predict_inputs(chunk)
    previous = None
    if encoder is not None:
        spell = speller or Speller({})
        previous = previous_verbs(
            golds,
            lambda said: model.predict_inputs(encoder_inputs(encoder, model.config, said, spell)),
        )
    return score(golds, model_readings(golds, predictions, previous))


def main(config: TrainConfig, log: Log | None = None) -> Report:
    log = log or Log(config.out / LOG_FILE)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    started = time.perf_counter()
    log(f"config {json.dumps(asdict(config), default=str)}")
    sets = {
        "train": generated("train", config.train),
        "dev": generated("dev", config.dev),
        "test": generated("test", config.test),
    }
    log(f"generated {', '.join(f'{k} {len(v)}' for k, v in sets.items())}")
    writers = people_to_train_on(log) if config.people_repeat else []
    encoder = TextModel(threads=config.threads)
    torch.set_num_threads(config.threads)
    known = vocabulary.build()
    speller = Speller(known, known=encoder.knows)
    log(f"vocabulary: {len(known)} words (typos are read as these)")
    unspelled = Speller({})
    states = {
        k: encoded(encoder, v, config, k, log,
                   speller if k != "train" or config.spell_training else unspelled)
        for k, v in sets.items()
    }  # fmt: skip
    if writers:  # the people's lines after the generated ones (train's report reads those)
        said = encoded(encoder, writers, config, "people-train", log, unspelled)
        sets["train"] = sets["train"] + writers * config.people_repeat
        states["train"] = states["train"] + said * config.people_repeat

    model = UnderstandingModel(config.model)
    for i, block in enumerate(model.top):  # a tuned top starts as the encoder's own layers
        block.copy_from(encoder.layers[config.model.frozen_layer + i])
    parameters = sum(p.numel() for p in model.parameters())
    log(f"model: {parameters:,} parameters, {len(config.model.tags)} tags, "
        f"{config.model.tune_top} encoder layers tuned")  # fmt: skip
    intents, kinds, tags = targets(sets["train"], config.model)
    top = list(model.top.parameters())
    rest = [p for n, p in model.named_parameters() if not n.startswith("top.")]
    groups = [{"params": rest, "lr": config.lr}] + (
        [{"params": top, "lr": config.top_lr}] if top else []
    )
    optimiser = torch.optim.AdamW(groups, weight_decay=config.weight_decay)
    steps_per_epoch = -(-len(sets["train"]) // config.batch)
    schedule = torch.optim.lr_scheduler.OneCycleLR(
        optimiser, max_lr=[g["lr"] for g in groups], total_steps=config.epochs * steps_per_epoch
    )
    best: tuple[float, int, dict] | None = None
    trained_from = time.perf_counter()
    for epoch in range(1, config.epochs + 1):
        model.train()
        order = rng.permutation(len(sets["train"]))
        totals: dict[str, float] = {}
        for step in range(steps_per_epoch):
            index = order[step * config.batch : (step + 1) * config.batch]
            if model.top:
                pieces, real, first = pad_pieces([states["train"][i] for i in index])
                batch = model.word_features(pieces, real, first)
                lengths = torch.tensor([len(states["train"][i].first) for i in index])
            else:
                batch, lengths = pad([states["train"][i].astype(np.float32) for i in index])
            batch = batch.masked_fill(
                (torch.rand(batch.shape[:2]) < config.word_dropout)[..., None], 0.0
            )
            tag_batch = torch.full(batch.shape[:2], -1, dtype=torch.long)
            for row, i in enumerate(index):
                tag_batch[row, : len(tags[i])] = torch.from_numpy(tags[i])
            losses = model.losses(
                batch, lengths, torch.from_numpy(intents[index]),
                torch.from_numpy(kinds[index]), tag_batch,
            )  # fmt: skip
            optimiser.zero_grad(set_to_none=True)
            losses["total"].backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            optimiser.step()
            schedule.step()
            for k, v in losses.items():
                totals[k] = totals.get(k, 0.0) + v.item() / steps_per_epoch
            if (step + 1) % PROGRESS_EVERY == 0:
                done = (epoch - 1) * steps_per_epoch + step + 1
                spent = time.perf_counter() - trained_from
                eta = spent / done * (config.epochs * steps_per_epoch - done)
                log(f"epoch {epoch} step {step + 1}/{steps_per_epoch} loss "
                    f"{losses['total'].item():.4f} (training ETA {eta / 60:.0f} min)")  # fmt: skip
        dev = evaluate(model, sets["dev"], states["dev"])
        log(
            f"epoch {epoch}/{config.epochs} loss {totals['total']:.4f} (intent "
            f"{totals['intent']:.4f} kind {totals['kind']:.4f} tags {totals['tags']:.4f}) | dev "
            f"intent {dev.intent_accuracy:.4f} slots {dev.slot_exact_match:.4f} request "
            f"{dev.request_exact_match:.4f}"
        )
        if best is None or dev.request_exact_match > best[0]:
            snapshot = {k: v.detach().clone() for k, v in model.state_dict().items()}
            best = (dev.request_exact_match, epoch, snapshot)
    assert best is not None
    model.load_state_dict(best[2])
    model.eval()
    log(f"chosen epoch {best[1]} (dev request exact match {best[0]:.4f})")

    people_golds, people_dev = people(), people(DEV_WRITERS)
    people_states, people_dev_states = (
        encoder_inputs(encoder, config.model, [g.words for g in golds], speller)
        for golds in (people_golds, people_dev)
    )
    trained_people = None
    if writers:
        said = encoder_inputs(encoder, config.model, [g.words for g in writers], speller)
        trained_people = evaluate(model, writers, said, encoder=encoder, speller=speller)
    report = Report(
        epoch=best[1],
        train_utterances=len(sets["train"]),
        dev_utterances=len(sets["dev"]),
        parameters=parameters,
        seconds=round(time.perf_counter() - started, 1),
        train=evaluate(model, sets["train"][: config.test], states["train"][: config.test]),
        dev=evaluate(model, sets["dev"], states["dev"]),
        test=evaluate(model, sets["test"], states["test"]),
        people=evaluate(model, people_golds, people_states, encoder=encoder, speller=speller),
        people_dev=evaluate(model, people_dev, people_dev_states, encoder=encoder, speller=speller),
        people_train=trained_people,
        rules_test=score(sets["test"], rules_readings(sets["test"])),
        rules_people=score(people_golds, rules_readings(people_golds)),
    )
    for name in ("train", "people_train", "dev", "test", "people_dev", "people", "rules_test",
                 "rules_people"):  # fmt: skip
        s: Scores | None = getattr(report, name)
        if s is None:
            continue
        slots = "-" if s.slot_exact_match is None else f"{s.slot_exact_match:.4f}"
        log(
            f"{name:<12} n {s.n:>5} intent {s.intent_accuracy:.4f} slots {slots} request "
            f"{s.request_exact_match:.4f} (with said {s.request_exact_match_said:.4f})"
        )
    model.save(config.checkpoint)
    vocabulary.save(known, config.checkpoint)
    (config.out / REPORT_FILE).write_bytes(msgspec.json.format(msgspec.json.encode(report)))
    log(f"saved {config.checkpoint} and {config.out / REPORT_FILE}")
    (config.checkpoint / LOG_FILE).write_text(log.path.read_text(encoding="utf-8"))
    return report


FLAGS = ("train", "dev", "test", "epochs", "batch", "threads", "seed", "lr", "word_dropout",
         "top_lr", "out", "checkpoint", "dropout", "layers", "tune_top",
         "spell_training", "people_repeat")  # fmt: skip
FLOAT_FLAGS = frozenset({"lr", "word_dropout", "dropout", "top_lr"})
PATH_FLAGS = frozenset({"out", "checkpoint"})


def config_from(args: argparse.Namespace) -> TrainConfig:
    """The TrainConfig the flags name (a flag left out keeps TrainConfig's default); a bad
    value exits naming it. `tabletalk train-understanding` and `-m` both parse into this."""
    given = {k: getattr(args, k) for k in FLAGS if getattr(args, k, None) is not None}
    for k in PATH_FLAGS & set(given):
        given[k] = Path(given[k])
    if "spell_training" in given:
        given["spell_training"] = bool(given["spell_training"])
    model = {k: given.pop(k) for k in ("dropout", "layers", "tune_top") if k in given}
    if "layers" in model:
        model["layers"] = tuple(int(k) for k in str(model["layers"]).split(","))
    if model:
        given["model"] = ModelConfig(**model)
    try:
        return TrainConfig(**given)
    except ValueError as error:
        raise SystemExit(f"train-understanding: {error}") from None


if __name__ == "__main__":
    cli = argparse.ArgumentParser(
        prog="python -m agents.understanding.train", description=__doc__.split("\n\n")[0]
    )
    defaults = {**asdict(TrainConfig()), **asdict(ModelConfig())}
    for flag in FLAGS:
        kind = float if flag in FLOAT_FLAGS else str if flag in PATH_FLAGS | {"layers"} else int
        cli.add_argument(f"--{flag.replace('_', '-')}", type=kind, help=f"default {defaults[flag]}")
    main(config_from(cli.parse_args()))
