"""Retrieval ranks what applies, with scores and provenance, from one user's profile only."""

from __future__ import annotations

from bus.preference_values import Handedness, Placement, Subject, Target
from bus.profile_messages import Operation, SceneItem
from profiles.index import ProfileIndex
from profiles.retrieval import preference_terms, retrieve
from profiles.store import ProfileStore


def _op(kind, key, value, words):
    return Operation(op="add", kind=kind, key=key, value=value, words=words)


def test_ranked_with_reasons_and_provenance(tmp_path, model):
    with ProfileStore(tmp_path / "r.db", terms=preference_terms) as store:
        store.apply("sam", [
            _op("placement", "placement:color=red",
                Placement(subject=Subject(color="red"), target=Target(region="top_left")),
                "red stuff goes top left"),
            _op("placement", "placement:category=fruit",
                Placement(subject=Subject(category="fruit"), target=Target(receptacle="bowl")),
                "fruit goes in the bowl"),
            _op("handedness", "handedness", Handedness(hand="left"), "I'm a lefty"),
        ], text="…", message_id="m-1")  # fmt: skip
        reds = Placement(subject=Subject(color="red"), target=Target(region="left"))
        store.apply("kim", [_op("placement", "placement:color=red", reds, "kim's reds")])
        index = ProfileIndex(store).of("sam")
        items = retrieve(store, index, "sam", "tidy up",
                         [SceneItem(name="apple", category="fruit")], model=model)  # fmt: skip
        assert items[0].preference.key == "placement:category=fruit"
        assert items[0].preference.message_id == "m-1" and items[0].score > items[-1].score
        assert any("fruit" in r for r in items[0].reasons)
        keys = [i.preference.key for i in items]
        assert "handedness" in keys and "placement:color=red" not in keys
        red = retrieve(store, index, "sam", "put the red block away", [], model=model)
        assert red[0].preference.words == "red stuff goes top left"
        assert all(i.preference.words != "kim's reds" for i in red)
