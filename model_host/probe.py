"""`tabletalk probe`: why the spatial questions (q2, q3) fail, measured with linear probes.

Three places the answer could be lost, each probed on held-out episodes (fitted on 70% of
the episodes, scored on the rest, by closed-form ridge regression: no training loop):

1. φ_state: does the object encoder's output still carry the object's position? A probe
   from φ_state(object) to its x and y (R²), beside the same probe on the raw state vector
   (where x and y are inputs, so R² is 1: the ceiling).
2. The decoder: at the last prompt position (where the answer starts) does the hidden state
   carry the *named* object's x (q2) or the two objects' difference along the asked axis
   (q3)? A probe to that number (R²) and one to the right answer (accuracy).
3. The answer: the model's own accuracy on the same episodes, and the share of its most
   frequent answer (a model that always says "left" is not reading anything).

If (1) is high and (2) is low, the position is there but the decoder does not fetch the
object the question names by colour (binding by attribute); if (2) is high and (3) low, it
fetches but cannot read it out. Episodes are the eval's (test seeds), with the oracle
answering on the physics.
"""

from __future__ import annotations

import random
import re
from collections import Counter
from dataclasses import dataclass

import msgspec
import numpy as np
import torch

from model_host.batching import Encoded, encode_prompt, text_tensors
from model_host.datagen import Example, examples_from_run
from model_host.planner import LoadedModel
from tasks.oracle import OraclePlanner
from tasks.runner import EpisodeRun, LocalSimClient, episode_seed, run_episode
from tasks.suites import all_tasks

FIT_SHARE = 0.7  # episodes the probes are fitted on; the rest score them
RIDGE = 0.1  # the probes' L2 penalty per fitted row, on standardised features
SIDE_RE = re.compile(r"\b(left|right|center)\b")
COLOUR_OBJECT_RE = re.compile(r"the (\w+) object")
AXIS = {"left of": 0, "right of": 0, "above": 1, "below": 1}
FAMILIES = ("q2", "q3")


class Probe(msgspec.Struct):
    episodes: int
    model_accuracy: float
    most_frequent_answer_share: float
    hidden_to_answer_accuracy: float  # a linear probe of the last prompt state to the answer
    hidden_to_position_r2: float  # ... to the named object's x (q2) / the objects' gap (q3)
    majority_baseline: float  # always giving the most frequent right answer


class PhiState(msgspec.Struct):
    objects: int
    x_r2: float
    y_r2: float
    raw_x_r2: float  # the same probe on the raw state vector: the ceiling
    raw_y_r2: float


class Report(msgspec.Struct):
    checkpoint: str
    objects: int
    phi_state: PhiState
    families: dict[str, Probe]


@dataclass
class _Row:
    example: Example
    answer_class: str
    target: float  # the named object's x (q2) or the asked axis' gap a - b (q3)


def _episodes(family: str, n: int, objects: int, seed: int) -> list[Example]:
    """The oracle's question examples of ``n`` test episodes of ``family``."""
    from sim_host.env import TabletopEnv

    sim, task = LocalSimClient(TabletopEnv(f"probe-{family}")), all_tasks()[family]
    out: list[Example] = []
    for index in range(n):
        runs: list[EpisodeRun] = []
        episode = episode_seed(family, objects, index, seed, "test")
        run_episode(task, OraclePlanner(), sim, objects, "test", episode, on_run=runs.append)
        for run in runs:
            out += examples_from_run(run, "test")
    return out


def _rows(family: str, examples: list[Example]) -> list[_Row]:
    rows = []
    for e in examples:
        colours = COLOUR_OBJECT_RE.findall(e.body)
        by_colour = {o.color: o for o in e.observation.objects}
        if family == "q2":
            side = SIDE_RE.search(e.answer)
            if not colours or side is None or colours[0] not in by_colour:
                continue
            rows.append(_Row(e, side.group(1), by_colour[colours[0]].position[0]))
        else:
            relation = next((r for r in AXIS if f" {r} " in e.body), None)
            if len(colours) < 2 or relation is None or not set(colours[:2]) <= set(by_colour):
                continue
            a, b = by_colour[colours[0]].position, by_colour[colours[1]].position
            axis = AXIS[relation]
            rows.append(_Row(e, e.answer.split(",")[0], a[axis] - b[axis]))
    return rows


def _fitted(n: int, seed: int) -> np.ndarray:
    """Which of ``n`` rows the probes are fitted on (the rest score them)."""
    return np.array([random.Random(seed + i).random() < FIT_SHARE for i in range(n)])


def _ridge(x_fit: np.ndarray, y_fit: np.ndarray, x_test: np.ndarray) -> np.ndarray:
    """Closed-form ridge regression with a bias: predictions for ``x_test``."""
    mean, scale = x_fit.mean(0), x_fit.std(0) + 1e-6
    a = np.hstack([(x_fit - mean) / scale, np.ones((len(x_fit), 1))])
    b = np.hstack([(x_test - mean) / scale, np.ones((len(x_test), 1))])
    weights = np.linalg.solve(a.T @ a + RIDGE * len(a) * np.eye(a.shape[1]), a.T @ y_fit)
    return b @ weights


def _r2(x: np.ndarray, y: np.ndarray, fit: np.ndarray) -> float:
    predicted = _ridge(x[fit], y[fit], x[~fit])
    truth = y[~fit]
    spread = max(float(((truth - truth.mean()) ** 2).sum()), 1e-12)
    return 1.0 - float(((truth - predicted) ** 2).sum()) / spread


def _accuracy(x: np.ndarray, labels: list[str], fit: np.ndarray) -> float:
    classes = sorted(set(labels))
    onehot = np.array([[float(label == c) for c in classes] for label in labels])
    predicted = _ridge(x[fit], onehot[fit], x[~fit]).argmax(1)
    truth = onehot[~fit].argmax(1)
    return float((predicted == truth).mean())


@torch.no_grad()
def _last_prompt_state(loaded: LoadedModel, encoded: Encoded) -> np.ndarray:
    rows, states = text_tensors([encoded], len(encoded.ids))
    model = loaded.model
    x = model.embed(torch.tensor([encoded.ids]), torch.tensor([encoded.slots]),
                    torch.from_numpy(encoded.states)[None], None, None, rows, states)  # fmt: skip
    hidden, _ = model._stack(x, torch.arange(x.shape[1]), None)
    return model.transformer.ln_f(hidden)[0, -1].numpy()


def probe(checkpoint: str, episodes: int = 400, objects: int = 4, seed: int = 0,
          progress=print) -> Report:  # fmt: skip
    """The three probes on ``episodes`` test episodes per family."""
    loaded = LoadedModel(checkpoint)
    model = loaded.model
    families: dict[str, Probe] = {}
    phi_in: list[np.ndarray] = []
    for family in FAMILIES:
        progress(f"probe: {episodes} oracle episodes of {family} on the physics")
        rows = _rows(family, _episodes(family, episodes, objects, seed))
        fit = _fitted(len(rows), seed)
        progress(f"probe: {len(rows)} {family} questions through the model")
        prompts = [encode_prompt(loaded.tokenizer, r.example.body, r.example.observation,
                                 loaded.format) for r in rows]  # fmt: skip
        hidden = np.stack([_last_prompt_state(loaded, e) for e in prompts])
        said = [loaded.complete(r.example.body, r.example.observation) for r in rows]
        right = [_same_answer(family, s, r) for s, r in zip(said, rows, strict=True)]
        labels = [r.answer_class for r in rows]
        families[family] = Probe(
            episodes=len(rows),
            model_accuracy=float(np.mean(right)),
            most_frequent_answer_share=Counter(_answer_class(family, s) for s in said).most_common(
                1
            )[0][1]
            / len(said),
            hidden_to_answer_accuracy=_accuracy(hidden, labels, fit),
            hidden_to_position_r2=_r2(hidden, np.array([r.target for r in rows]), fit),
            majority_baseline=Counter(labels).most_common(1)[0][1] / len(labels),
        )
        phi_in += [e.states for e in prompts]
    raw = np.concatenate(phi_in)
    with torch.no_grad():
        encoded = model.phi_state(torch.from_numpy(raw)).numpy()
    fit = _fitted(len(raw), seed)
    phi = PhiState(len(raw), _r2(encoded, raw[:, 0], fit), _r2(encoded, raw[:, 1], fit),
                   _r2(raw, raw[:, 0], fit), _r2(raw, raw[:, 1], fit))  # fmt: skip
    return Report(checkpoint, objects, phi, families)


def _answer_class(family: str, said: str) -> str:
    if family == "q2":
        side = SIDE_RE.search(said)
        return side.group(1) if side else said
    return said.split(",")[0]


def _same_answer(family: str, said: str, row: _Row) -> bool:
    return _answer_class(family, said) == row.answer_class
