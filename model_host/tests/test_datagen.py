from model_host.datagen import generate
from sim_host.env import TabletopEnv


def test_generated_examples_follow_the_palm_e_formats():
    env = TabletopEnv("datagen-test")
    examples = list(generate(env, ("q1", "p2", "af"), (3, 4), episodes=2, seed=0))
    by_task = {e.task for e in examples}
    assert by_task == {"q1", "p2", "af"}
    for e in examples:
        assert e.prompt.startswith("Obj 1 is <obj_1>.")
    plans = [e for e in examples if e.task == "p2"]
    assert any(e.answer == "done" for e in plans)
    assert all("Human:" in e.prompt and "I see <observation>." in e.prompt for e in plans)
    assert all(e.prompt.endswith("A:") for e in examples if e.task in ("q1", "af"))
    again = list(generate(TabletopEnv("again"), ("q1", "p2", "af"), (3, 4), episodes=2, seed=0))
    assert [(e.prompt, e.answer) for e in again] == [(e.prompt, e.answer) for e in examples]
