"""Tidying from examples with the real text model: the answer's shape, attribute rules,
and accuracy above the nearest-seen-example baseline on held-out synthetic scenarios."""

from __future__ import annotations

import pytest

from bench.profile_scoring import score_inference
from bench.tidy_scenarios import SPLITS, scenarios, split_items, vocabulary
from bus.profile_messages import Scenario
from profiles.inference import TidyInference, attributes


@pytest.fixture(scope="module")
def inference(model) -> TidyInference:
    return TidyInference(model)


def test_attributes_read_off_the_name():
    a = attributes("light blue cotton shirt")
    assert (a.color, a.tone, a.material, a.head) == ("blue", "light", "fabric", "shirt")
    assert attributes("orange").color == ""  # the fruit, not a colour


def test_every_unseen_object_gets_one_listed_receptacle(inference):
    for item in scenarios("test", 3):
        placements = inference.answer(item.scenario).placements
        assert [o for o, _ in placements] == item.scenario.unseen_objects
        assert all(r in item.scenario.receptacles for _, r in placements)


def test_an_attribute_rule_beats_name_similarity(inference):
    scenario = Scenario(
        receptacles=["drawer", "closet"],
        seen_placements=[["white shirt", "drawer"], ["black shirt", "closet"],
                         ["white socks", "drawer"], ["black pants", "closet"]],
        unseen_objects=["black socks", "white pants"],
    )  # fmt: skip
    placements, rule = inference.place(scenario)
    assert rule == "color"
    assert placements == [["black socks", "closet"], ["white pants", "drawer"]]


def test_bad_scenarios_are_refused_by_name(inference):
    with pytest.raises(ValueError, match="receptacle 'shelf' is not in receptacles"):
        inference.answer(Scenario(receptacles=["bin"], seen_placements=[["a", "shelf"]],
                                  unseen_objects=["b"]))  # fmt: skip


def test_splits_share_no_object():
    for subcategories in vocabulary().taxonomy.values():
        for items in subcategories.values():
            dev, test = (set(split_items(items, s)) for s in SPLITS)
            assert not dev & test


def test_beats_the_nearest_example_baseline_on_held_out_scenarios(inference):
    score = score_inference(inference, scenarios("test", 12))
    assert score.accuracy > score.baseline_accuracy
