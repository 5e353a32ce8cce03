"""Scores tidying accuracy on synthetic scenarios beside the nearest-seen-example baseline
(the extraction's scores are profiles.extraction_sets')."""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass

from bench.tidy_scenarios import LabelledScenario
from profiles.inference import TidyInference, nearest_example


@dataclass
class InferenceScore:
    scenarios: int
    objects: int
    accuracy: float
    baseline_accuracy: float  # nearest seen example by name
    by_rule: dict[str, dict[str, float]]
    ms_per_scenario: float


def score_inference(inference: TidyInference, data: list[LabelledScenario]) -> InferenceScore:
    hits = Counter()
    base = Counter()
    totals = Counter()
    start = time.perf_counter()
    for item in data:
        ours = inference.answer(item.scenario).placements
        gold = dict((o, r) for o, r in item.answer)
        for o, r in ours:
            hits[item.rule] += r == gold[o]
            totals[item.rule] += 1
    elapsed = time.perf_counter() - start
    for item in data:
        gold = dict((o, r) for o, r in item.answer)
        for o, r in nearest_example(inference.model, item.scenario).placements:
            base[item.rule] += r == gold[o]
    n = sum(totals.values())
    return InferenceScore(
        scenarios=len(data),
        objects=n,
        accuracy=sum(hits.values()) / n,
        baseline_accuracy=sum(base.values()) / n,
        by_rule={
            rule: {
                "accuracy": hits[rule] / totals[rule],
                "baseline": base[rule] / totals[rule],
                "objects": totals[rule],
            }
            for rule in sorted(totals)
        },
        ms_per_scenario=1000 * elapsed / max(1, len(data)),
    )
