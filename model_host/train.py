"""`tabletalk train`: oracle data → tokenizer → EmbodiedLM, with progress, checkpoints,
resume and a loss curve. Configs are plain data (nanoGPT style)."""

from __future__ import annotations

import json
import random
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Literal

import torch
from safetensors.torch import load_file, save_file

from bus.images import rgb_from_png
from model_host import text_path, wording
from model_host import tokenizer as tok
from model_host.augment import relabel
from model_host.batching import Encoded, PromptFormat, collate, encode_example, full_prompt
from model_host.datagen import DataMix, Example, build
from model_host.features import STATE_DIM
from model_host.model import EmbodiedLM, EmbodiedLMConfig
from model_host.plot import loss_png
from model_host.text_path import TEXT_DIM
from tasks.suites import SUITES

CHECKPOINT = "model.safetensors"
TRAIN_STATE = "train_state.pt"
LOG = "loss.csv"
IMAGE_SIZE = 64  # camera frames for the ViT encoder, pixels square


@dataclass(frozen=True)
class TrainConfig:
    name: str
    episodes_per_task: int
    steps: int
    qa_episodes: int = 0  # extra episodes per question family (one example each)
    color_episodes: int = 0  # per object-naming family, objects named by colour
    disturb_episodes: int = 0  # per planning family, an object moved after the first step
    relabel_fraction: float = 0.5  # share of each batch with objects renamed (augment.py)
    reword_fraction: float = 0.0  # share of each batch asked with a wide template (wording.py)
    # "examples": uniform over examples, so a family weighs what its episodes yield (a plan
    # gives one example per step); "tasks": each family equally often
    sampling: Literal["examples", "tasks"] = "examples"
    # with sampling "tasks": (family, weight) pairs; a family not named weighs 1, so
    # (("l1", 6.0),) draws l1 six times as often as each other family; 0 draws it never
    # (its data stays in the cache, which is keyed by the families generated)
    task_weights: tuple[tuple[str, float], ...] = ()
    # word pairs whose (tied input/output) token embeddings are pushed apart once, before
    # this run's first step: see _separate
    separate: tuple[tuple[str, str], ...] = ()
    position_shift: float = 0.0  # share of rows whose positions start at a random offset
    referrals: bool = True  # entity referrals "Obj j is <obj_j>" (False: PaLM-E's ablation)
    text_path: bool = False  # instructions read by the pretrained text encoder (text_path.py)
    object_names: bool = False  # with the text path: each referral carries its object's name
    data_workers: int = 2  # processes generating oracle episodes
    batch_size: int = 32
    lr: float = 3e-4
    weight_decay: float = 0.01
    warmup: int = 20
    counts: tuple[int, ...] = (3, 4, 5)  # the train split: 3-5 objects
    tasks: tuple[str, ...] = SUITES["all"]
    vocab_size: int = 1024
    n_layer: int = 4
    n_head: int = 4
    n_embd: int = 128
    block_size: int = 320
    log_every: int = 10
    checkpoint_every: int = 200
    seed: int = 0


CONFIGS = {
    "tiny": TrainConfig("tiny", episodes_per_task=2, steps=150, batch_size=16, lr=1e-3,
                        n_layer=2, n_embd=64, vocab_size=512, checkpoint_every=50,
                        data_workers=1),
    "default": TrainConfig("default", episodes_per_task=300, steps=8000, qa_episodes=900,
                           color_episodes=150, disturb_episodes=100),
    # a quarter of the data and half the steps: the ViT row, whose frames cost ~18 ms each
    "small": TrainConfig("small", episodes_per_task=100, steps=4000, qa_episodes=200,
                         color_episodes=40, disturb_episodes=25, data_workers=1),
}  # fmt: skip
# the shipped model's last fine-tuning phase, for the l1 top corners (docs/MODEL.md): the
# default data, families balanced but l1 drawn 4x as often, and " top"/" bottom" pushed
# apart: their embeddings had collapsed into one (cosine 0.98), so "top" was never planned
CONFIGS["default-l1x4"] = replace(CONFIGS["default"], name="default-l1x4", sampling="tasks",
                                  task_weights=(("l1", 4.0),),
                                  separate=(("top", "bottom"),))  # fmt: skip
# issue 14: l2 (put an object at a table point: relative placement, undo), fine-tuned into
# the shipped model with --init, every family balanced and at a sixth of phase 1's rate.
# p3 (stack onto a block that stands on another) is generated but not drawn: fine-tuned in
# at 1e-4 (drawn 3x, and again 1.5x with p2 3x) it took p3 from 0 to 90-100% but p2 from
# 20/20 to 16/20 (11/20 mid-way): "leave the stack under the bottom block" undid "clear
# what covers it". p2, p1 and l1 are drawn 2x to keep them.
CONFIGS["default-assist"] = replace(
    CONFIGS["default"], name="default-assist", sampling="tasks", position_shift=0.5,
    steps=2000, lr=5e-5, warmup=50,
    task_weights=(("p2", 2.0), ("p1", 2.0), ("l1", 2.0), ("l2", 1.5), ("p3", 0.0)),
)  # fmt: skip


# issue 14: the pretrained text path (model_host/text_path.py) fine-tuned into the shipped
# model with --init: the instruction's words now arrive as projected MiniLM states instead of
# the model's own token embeddings, so the decoder re-learns to read them; the new projection
# starts from scratch, hence a higher rate than default-assist's. The same data and weights.
CONFIGS["default-text"] = replace(
    CONFIGS["default-assist"], name="default-text", text_path=True, steps=3000, lr=2e-4,
    warmup=100,
)  # fmt: skip

# issue 14 item 2: the same with half of every batch asked in one of the wide templates
# (model_host/data/instruction_templates.json, wording.py), and its ablation without the
# text path: the same rewording read by the model's own token embeddings
CONFIGS["default-text-wide"] = replace(CONFIGS["default-text"], name="default-text-wide",
                                       reword_fraction=0.5)  # fmt: skip
CONFIGS["default-wide"] = replace(CONFIGS["default-text-wide"], name="default-wide",
                                  text_path=False)  # fmt: skip
# issue 14, colour binding: the probe found "the red block" was not bound to the red
# object. Each object's referral now also carries its name ("small red cube") as the text
# encoder reads it, through the same projection as the instruction's words; no new weights,
# fine-tuned from the shipped default-text-wide checkpoint with --init
# issue 13's towers (issue 14 item 3's diagnosis): p3 fine-tuned in undid p2's cover
# clearing because a stack's two blocks looked alike from their own rows; each object now
# also says whether something rests on it (features.object_vector's ``covered``, read with
# zero weights at first). p3 drawn, p2 kept at 3x, from the shipped default-text-wide model
CONFIGS["default-text-towers"] = replace(
    CONFIGS["default-text-wide"], name="default-text-towers", steps=2000, lr=1e-4, warmup=50,
    task_weights=(("p2", 3.0), ("p1", 2.0), ("l1", 2.0), ("l2", 1.5), ("p3", 2.0)),
)  # fmt: skip
# the same, continued from default-text-towers' checkpoint once p3 drew taller towers (two to
# four blocks under the top one: tasks.planning.StackOntoStack), so "stack everything" in a
# five-block scene is planned storey by storey
CONFIGS["default-text-towers-tall"] = replace(
    CONFIGS["default-text-towers"], name="default-text-towers-tall", steps=1000
)  # fmt: skip
CONFIGS["default-text-names"] = replace(CONFIGS["default-text-wide"], name="default-text-names",
                                        object_names=True, steps=2000)  # fmt: skip


def data_mix(config: TrainConfig, encoder: str = "state") -> DataMix:
    frame_size = IMAGE_SIZE if encoder in ("vit", "both") else 0
    return DataMix(config.episodes_per_task, config.qa_episodes, config.color_episodes,
                   config.disturb_episodes, config.counts, config.seed, frame_size)  # fmt: skip


def _encode(
    tokenizer, example: Example, fmt: PromptFormat, rng: random.Random | None,
    reworded: bool = False,
) -> Encoded:  # fmt: skip
    """One training sequence; with ``rng`` the objects are renamed (augment.py), and when
    ``reworded`` the instruction is first asked another way (wording.py)."""
    body, answer, obs = example.body, example.answer, example.observation
    if reworded and rng is not None and (cut := text_path.split_body(body)) is not None:
        said = wording.reword(example.task, cut.instruction, obs, rng)
        body = f"{cut.before}{said}{cut.after}"
    if rng is not None:
        body, answer, obs = relabel(body, answer, obs, rng)
    image = rgb_from_png(example.frame) if fmt.image_tokens else None
    return encode_example(tokenizer, body, answer, obs, fmt, image)


def _row(
    tokenizer, config: TrainConfig, example: Example, plain: Encoded, fmt: PromptFormat,
    rng: random.Random,
) -> Encoded:  # fmt: skip
    """One batch row: the example as generated, or renamed and/or reworded."""
    reworded = rng.random() < config.reword_fraction
    if reworded or rng.random() < config.relabel_fraction:
        return _encode(tokenizer, example, fmt, rng, reworded)
    return plain


def _tokenizer_corpus(examples: list[Example], referrals: bool, rng: random.Random):
    """Every prompt and answer, plus relabelled copies so ids up to 16 are in the corpus."""
    for e in examples:
        yield full_prompt(e.observation, e.body, referrals)
        yield e.answer
    for e in rng.sample(examples, min(len(examples), 2000)):
        body, answer, obs = relabel(e.body, e.answer, e.observation, rng)
        yield full_prompt(obs, body, referrals)
        yield answer


def _pick(config: TrainConfig, by_task: dict[str, list[int]], n: int, rng: random.Random):
    """A batch's example indices under ``config.sampling``."""
    if config.sampling == "tasks":
        tasks = sorted(by_task)
        if not config.task_weights:
            return [rng.choice(by_task[rng.choice(tasks)]) for _ in range(config.batch_size)]
        weights = dict(config.task_weights)
        drawn = rng.choices(tasks, [weights.get(t, 1.0) for t in tasks], k=config.batch_size)
        return [rng.choice(by_task[t]) for t in drawn]
    return rng.sample(range(n), min(config.batch_size, n))


def _position_offsets(config: TrainConfig, shape, rng: random.Random) -> torch.Tensor | None:
    """Random start positions for ``config.position_shift`` of the rows, 0 for the rest."""
    if not config.position_shift:
        return None
    rows, length = shape
    room = config.block_size - length
    return torch.tensor([rng.randint(0, room) if rng.random() < config.position_shift else 0
                         for _ in range(rows)])  # fmt: skip


def _separate(model: EmbodiedLM, tokenizer, pairs, seed: int) -> None:
    """Move each pair's token embeddings apart: ± one random vector of 3/4 their mean norm.

    With a tied LM head, two words the model often cannot tell apart in its answers (which
    corner a rule-driven family picks) are driven to equal logits, i.e. to one embedding;
    then the instruction's word carries nothing either, and the gradient that would separate
    them again is second order (a saddle). This starts them apart, for the data to keep."""
    weight = model.transformer.wte.weight
    generator = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for a, b in pairs:
            ids = []
            for word in (a, b):
                encoded = tokenizer.encode(" " + word).ids
                if len(encoded) != 1:
                    raise ValueError(f"separate: {word!r} is not one token ({len(encoded)})")
                ids.append(encoded[0])
            direction = torch.randn(weight.shape[1], generator=generator)
            length = 0.75 * weight[ids].norm(dim=1).mean()
            weight[ids[0]] += direction / direction.norm() * length
            weight[ids[1]] -= direction / direction.norm() * length


def _lr(config: TrainConfig, step: int) -> float:
    if step < config.warmup:
        return config.lr * (step + 1) / config.warmup
    return config.lr * max(0.1, 1 - step / config.steps)


def main(
    config: TrainConfig, out: Path, encoder: str = "state", resume: bool = False,
    progress: Callable[[str], None] = print, init: Path | None = None,
    freeze_backbone: bool = False, rerun_path: Path | None = None,
) -> dict:  # fmt: skip
    """Train and checkpoint into ``out``. ``init`` starts from another checkpoint's weights
    and tokenizer (whatever matches: e.g. a state model's language backbone under a new ViT
    encoder); ``freeze_backbone`` then trains only the encoders, as PaLM-E does with its
    frozen LLM. ``rerun_path`` also records the loss curve as a rerun .rrd file."""
    out.mkdir(parents=True, exist_ok=True)
    if freeze_backbone and init is None:
        raise ValueError("--freeze-backbone needs --init CHECKPOINT: a random backbone is useless")
    unknown = sorted({t for t, _ in config.task_weights} - set(config.tasks))
    if unknown:
        raise ValueError(f"task_weights names families not trained: {', '.join(unknown)}")
    if any(w < 0 for _, w in config.task_weights) or not any(
        dict(config.task_weights).get(t, 1.0) > 0 for t in config.tasks
    ):
        raise ValueError("task_weights must be >= 0 (0: not drawn), and some family drawn")
    if config.task_weights and config.sampling != "tasks":
        raise ValueError("task_weights weigh families: they need sampling 'tasks'")
    torch.manual_seed(config.seed)
    examples = build(data_mix(config, encoder), config.tasks, config.data_workers,
                     cache_dir=out.parent / "data", progress=progress)  # fmt: skip
    progress(f"data: {len(examples)} examples")
    tokenizer_path = out / "tokenizer.json"
    if resume and tokenizer_path.exists():
        tokenizer = tok.load(tokenizer_path)
    elif init is not None:  # the init model's token ids, and <point> after them
        tokenizer = tok.with_point(tok.load(init / "tokenizer.json"))
        tokenizer.save(str(tokenizer_path))
    else:
        corpus = _tokenizer_corpus(examples, config.referrals, random.Random(config.seed))
        tokenizer = tok.train(corpus, config.vocab_size)
        tokenizer.save(str(tokenizer_path))
    model_config = EmbodiedLMConfig(
        vocab_size=tokenizer.get_vocab_size(), block_size=config.block_size,
        n_layer=config.n_layer, n_head=config.n_head, n_embd=config.n_embd,
        state_dim=STATE_DIM, encoder=encoder, image_size=IMAGE_SIZE,
        freeze_backbone=freeze_backbone, text_dim=TEXT_DIM if config.text_path else 0,
        object_names=config.object_names,
    )  # fmt: skip
    fmt = PromptFormat.of(model_config, config.referrals)
    if fmt.text:
        progress("text path: encoding the distinct instructions")
        text_path.warm([c.instruction for e in examples if (c := text_path.split_body(e.body))])
    encoded: list[Encoded] = [_encode(tokenizer, e, fmt, None) for e in examples]
    longest = max(len(e.ids) for e in encoded)
    if longest > config.block_size:
        raise ValueError(f"an example has {longest} tokens; raise block_size ({config.block_size})")
    model = EmbodiedLM(model_config)
    if init is not None and not resume:
        weights = load_file(str(init / CHECKPOINT))
        mine = model.state_dict()
        fitted = {k: _grown(v, mine[k]) for k, v in weights.items() if k in mine}
        shared = {k: v for k, v in fitted.items() if v is not None}
        model.load_state_dict(shared, strict=False)
        progress(f"init: {len(shared)}/{len(mine)} tensors from {init}")
    recording = _rerun_recording(rerun_path, out.name) if rerun_path else None
    optimizer = torch.optim.AdamW(
        model.trainable_parameters(), lr=config.lr, weight_decay=config.weight_decay
    )
    step, history, separated = 0, [], []
    if resume and (out / TRAIN_STATE).exists():
        model.load_state_dict(load_file(str(out / CHECKPOINT)))
        state = torch.load(out / TRAIN_STATE, weights_only=False)
        optimizer.load_state_dict(state["optimizer"])
        step, history = state["step"], state["history"]
        separated = [tuple(pair) for pair in state.get("separated", [])]
        progress(f"resumed at step {step}")
    todo = [tuple(pair) for pair in config.separate if tuple(pair) not in separated]
    if todo:  # once per pair: a resumed run does not push them apart again
        _separate(model, tokenizer, todo, config.seed + step)
        separated += todo
        progress(f"separated {', '.join('/'.join(pair) for pair in todo)} at step {step}")
    rng = random.Random(config.seed * 7919 + step)
    by_task: dict[str, list[int]] = {}
    for i, e in enumerate(examples):
        by_task.setdefault(e.task, []).append(i)
    model.train()
    tokens, tick = 0, time.monotonic()
    started, first_step = tick, step  # this run's pace, for the ETA
    while step < config.steps:
        picks = _pick(config, by_task, len(examples), rng)
        batch = collate(tokenizer, [_row(tokenizer, config, examples[i], encoded[i], fmt, rng)
                                    for i in picks])  # fmt: skip
        for group in optimizer.param_groups:
            group["lr"] = _lr(config, step)
        _, loss = model(
            batch.idx, batch.slots, batch.states, batch.state_mask, batch.images,
            targets=batch.targets, loss_mask=batch.loss_mask,
            pos_offset=_position_offsets(config, batch.idx.shape, rng),
            text_rows=batch.text_rows, text_states=batch.text_states,
        )  # fmt: skip
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        optimizer.step()
        step += 1
        tokens += int(batch.idx.numel())
        history.append((step, loss.item()))
        if recording is not None:
            import rerun as rr

            rr.set_time("step", sequence=step, recording=recording)
            rr.log("train/loss", rr.Scalars(loss.item()), recording=recording)
        if step % config.log_every == 0 or step == config.steps:
            now = time.monotonic()
            rate = tokens / max(now - tick, 1e-9)
            eta = (now - started) / (step - first_step) * (config.steps - step)
            progress(f"step {step}/{config.steps}  loss {loss.item():.4f}  {rate:,.0f} tok/s  "
                     f"eta {eta / 60:.0f} min")  # fmt: skip
            tokens, tick = 0, now
        if step % config.checkpoint_every == 0 or step == config.steps:
            _save(out, model, optimizer, step, history, separated, config, model_config)
    return {"steps": step, "final_loss": history[-1][1], "examples": len(encoded),
            "params": model.num_params(), "out": str(out)}  # fmt: skip


def _grown(saved: torch.Tensor, fresh: torch.Tensor) -> torch.Tensor | None:
    """``saved`` where it fits ``fresh``'s shape; a token table the tokenizer has grown since
    (new specials appended, e.g. <point>) keeps its rows and the fresh init for the new ones;
    a layer reading state features appended since (model_host.features: ``covered``) keeps
    its columns and reads the new ones with zero weights, so it starts as it was trained;
    None where nothing fits."""
    if saved.shape == fresh.shape:
        return saved
    if saved.dim() != fresh.dim():
        return None
    if saved.shape[1:] == fresh.shape[1:] and len(saved) < len(fresh):
        return torch.cat([saved, fresh[len(saved) :]])
    if saved.dim() == 2 and len(saved) == len(fresh) and saved.shape[1] < fresh.shape[1]:
        return torch.cat([saved, torch.zeros(len(saved), fresh.shape[1] - saved.shape[1])], 1)
    return None


def _rerun_recording(path: Path, name: str):
    import rerun as rr

    recording = rr.RecordingStream(f"tabletalk-train-{name}")
    recording.save(str(path))
    return recording


def _save(out: Path, model, optimizer, step, history, separated, config, model_config) -> None:
    save_file(model.state_dict(), str(out / CHECKPOINT))
    torch.save({"optimizer": optimizer.state_dict(), "step": step, "history": history,
                "separated": separated}, out / TRAIN_STATE)  # fmt: skip
    (out / "config.json").write_text(
        json.dumps({"train": asdict(config), "model": model.config_dict()}, indent=2)
    )
    (out / LOG).write_text("step,loss\n" + "".join(f"{s},{v:.6f}\n" for s, v in history))
    steps, losses = zip(*history, strict=True)
    loss_png(list(steps), list(losses), out / "loss.png", f"{config.name}: training loss")


def config_named(name: str, **overrides) -> TrainConfig:
    if name not in CONFIGS:
        raise ValueError(f"unknown config {name!r} (known: {', '.join(CONFIGS)})")
    return replace(CONFIGS[name], **overrides)
