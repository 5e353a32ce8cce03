import random

from model_host.augment import relabel
from model_host.datagen import DataMix, build, generate, jobs_for
from sim_host.env import TabletopEnv


def test_generated_examples_follow_the_palm_e_formats():
    env = TabletopEnv("datagen-test")
    examples = list(generate(env, ("q1", "p2", "af"), (3, 4), episodes=2, seed=0))
    by_task = {e.task for e in examples}
    assert by_task == {"q1", "p2", "af"}
    plans = [e for e in examples if e.task == "p2"]
    assert any(e.answer == "done" for e in plans)
    assert all(e.body.startswith("Human:") and e.body.endswith("I see <observation>.")
               for e in plans)  # fmt: skip
    assert all(e.body.endswith("A:") for e in examples if e.task in ("q1", "af"))
    again = list(generate(TabletopEnv("again"), ("q1", "p2", "af"), (3, 4), episodes=2, seed=0))
    assert [(e.body, e.answer) for e in again] == [(e.body, e.answer) for e in examples]


def test_colour_style_names_blocks_by_colour_and_disturb_moves_one(tmp_path):
    env = TabletopEnv("datagen-style")
    coloured = list(generate(env, ("p1",), (3,), episodes=1, seed=0, style="color"))
    assert "<obj_" not in coloured[0].body.split("Robot:")[0]
    disturbed = list(generate(env, ("p2",), (3,), episodes=2, seed=0, style="disturb"))
    assert any(e.observation.disturbances for e in disturbed)
    mix = DataMix(episodes=1, qa_episodes=1, color_episodes=1, disturb_episodes=1, counts=(3,))
    assert [(j.task, j.style, j.episodes) for j in jobs_for(mix, ("q1", "p1"))] == [
        ("q1", "train", 2), ("p1", "train", 1), ("p1", "color", 1), ("p1", "disturb", 1),
    ]  # fmt: skip
    first = build(mix, ("q1",), workers=1, cache_dir=tmp_path, progress=lambda _: None)
    assert len(list(tmp_path.glob("*/*.msgpack"))) == 1
    assert build(mix, ("q1",), workers=1, cache_dir=tmp_path, progress=lambda _: None) == first


def test_relabelling_renames_objects_consistently_and_keeps_their_order():
    env = TabletopEnv("datagen-relabel")
    example = next(e for e in generate(env, ("p2",), (4,), 1, 0) if "<obj_" in e.answer)
    body, answer, obs = relabel(example.body, example.answer, example.observation,
                                random.Random(3))  # fmt: skip
    old = sorted(o.id for o in example.observation.objects)
    new = sorted(o.id for o in obs.objects)
    assert len(new) == len(old) and all(o.entity == f"<obj_{o.id}>" for o in obs.objects)
    mapping = dict(zip(old, new, strict=True))
    for o in example.observation.objects:
        moved = next(m for m in obs.objects if m.id == mapping[o.id])
        assert moved.position == o.position and moved.color == o.color
    for k in old:
        assert example.answer.count(f"<obj_{k}>") == answer.count(f"<obj_{mapping[k]}>")
        assert example.body.count(f"<obj_{k}>") == body.count(f"<obj_{mapping[k]}>")
