"""The model host over a real router, as a real process with the shipped checkpoint, on
observations from the real simulator: step, plan, answer, bad requests, concurrency."""

from __future__ import annotations

import hashlib
import json
import math
import re
import threading

import msgspec
import pytest

from bus import keys
from bus.liveliness import LiveService, list_alive
from bus.messages import Ping, ServiceInfo
from bus.model_messages import (
    AnswerReply,
    AnswerRequest,
    PlanReply,
    PlanRequest,
    StepReply,
    StepRequest,
)
from bus.rpc import RequestRejected, ServiceError, request
from bus.schema import Message
from bus.sim_messages import Observation, SkillRequest
from model_host.planner import DEFAULT_CHECKPOINT, LoadedModel
from model_host.service import check_observation
from model_host.serving import answer_body, step_body
from sim_host.env import TabletopEnv
from tasks.prompts import DONE
from tasks.runner import LocalSimClient, start_episode
from tasks.suites import all_tasks
from tests.conftest import wait_until

MODEL_ID = "t1"
READY_S = 60
STEP_RE = re.compile(r"^(done|(pick|place|push) <obj_\d+>.*)$")
PLAN_STEPS = 4
CONCURRENT_CLIENTS = 16


@pytest.fixture(scope="module")
def loaded() -> LoadedModel:
    return LoadedModel(DEFAULT_CHECKPOINT)


@pytest.fixture(scope="module")
def scenes() -> list[tuple[str, Observation]]:
    """Stacking episodes at 3, 4 and 5 objects, as the sim built them."""
    env = TabletopEnv("model-test")
    try:
        sim, task = LocalSimClient(env), all_tasks()["p2"]
        out = []
        for n in (3, 4, 5):
            episode, obs = start_episode(task, sim, n, "test", seed=n)
            out.append((episode.question, obs))
        return out
    finally:
        env.close()


@pytest.fixture
def model(procs, session):
    procs.tabletalk("model", "--id", MODEL_ID)
    wait_until(lambda: LiveService("model", MODEL_ID) in list_alive(session), READY_S)
    return session


def ask(session, leaf: str, message: Message, reply_type):
    return request(session, keys.model(leaf), message, reply_type, timeout_s=30)


def open_loop(loaded: LoadedModel, instruction: str, obs: Observation, budget: int) -> list[str]:
    """The plan as the planner would write it, one greedy step at a time in-process."""
    steps: list[str] = []
    while len(steps) < budget:
        step = loaded.complete(step_body(instruction, steps), obs)
        if step == DONE:
            break
        steps.append(step)
    return steps


def test_step_plan_and_answer_are_the_planners(model, loaded, scenes):
    instruction, obs = scenes[0]
    reply = ask(model, "step", StepRequest(instruction=instruction, observation=obs), StepReply)
    assert STEP_RE.match(reply.step), reply.step
    assert reply.step == loaded.complete(step_body(instruction, []), obs)
    assert reply.done == (reply.step == DONE) and reply.new_tokens > 0
    later = ask(
        model, "step",
        StepRequest(instruction=instruction, observation=obs, steps=[reply.step]), StepReply,
    )  # fmt: skip
    assert later.step == loaded.complete(step_body(instruction, [reply.step]), obs)

    plan = ask(
        model, "plan",
        PlanRequest(instruction=instruction, observation=obs, max_steps=PLAN_STEPS), PlanReply,
    )  # fmt: skip
    assert plan.steps == open_loop(loaded, instruction, obs, PLAN_STEPS)
    assert plan.steps and plan.steps[0] == reply.step
    assert plan.end == ("budget" if len(plan.steps) == PLAN_STEPS else "done")

    question = "What colour is <obj_1>?"
    answer = ask(model, "answer", AnswerRequest(question=question, observation=obs), AnswerReply)
    assert answer.answer == loaded.complete(answer_body(question), obs)
    assert answer.answer  # (whether it is right is the eval's business, not the service's)
    sha = hashlib.sha256((DEFAULT_CHECKPOINT / "model.safetensors").read_bytes()).hexdigest()
    assert reply.model == plan.model == answer.model == sha[:12]


def _scene_of(obs: Observation, n: int) -> Observation:
    """``obs`` with ``n`` objects: its own, then copies under new ids."""
    objects = [
        msgspec.structs.replace(
            obs.objects[i % len(obs.objects)], id=i + 1, entity=f"<obj_{i + 1}>"
        )
        for i in range(n)
    ]
    return msgspec.structs.replace(obs, objects=objects)


def _nan_at(obs: Observation) -> Observation:
    first = msgspec.structs.replace(obs.objects[0], position=[math.nan, 0.0, 0.02])
    return msgspec.structs.replace(obs, objects=[first, *obs.objects[1:]])


def test_bad_requests_get_clear_errors_and_the_service_keeps_serving(model, loaded, scenes):
    instruction, obs = scenes[0]
    good = StepRequest(instruction=instruction, observation=obs)
    bad: list[tuple[str, Message, str, str]] = [  # leaf, request, error text, field
        ("step", StepRequest(instruction="Stack <obj_9> on <obj_1>.", observation=obs),
         "unknown entity <obj_9>: the scene has <obj_1>, <obj_2>, <obj_3>", "$.instruction"),
        ("step", StepRequest(instruction=instruction, observation=obs, steps=["pick <obj_7>"]),
         "unknown entity <obj_7>", "$.steps[0]"),
        ("answer", AnswerRequest(question="What colour is <obj_4>?", observation=obs),
         "unknown entity <obj_4>", "$.question"),
        ("step", StepRequest(instruction=instruction, observation=_scene_of(obs, 0)),
         "a scene needs 1 to 16 objects, got 0", "$.observation.objects"),
        ("plan", PlanRequest(instruction=instruction, observation=_scene_of(obs, 100)),
         "a scene needs 1 to 16 objects, got 100", "$.observation.objects"),
        ("step", StepRequest(instruction="   ", observation=obs),
         "empty instruction", "$.instruction"),
        ("answer", AnswerRequest(question="", observation=obs), "empty question", "$.question"),
        ("step", StepRequest(instruction=instruction, observation=obs, steps=[""]),
         "empty step", "$.steps[0]"),
        ("plan", PlanRequest(instruction=instruction, observation=obs, max_steps=0),
         "max_steps must be 1 to 64, got 0", "$.max_steps"),
        ("step", SkillRequest(text="pick <obj_1>"),
         "expected schema tt.StepRequest/1, got tt.SkillRequest/1", "$"),
        ("answer", StepRequest(instruction=instruction, observation=_nan_at(obs)),
         "expected schema tt.AnswerRequest/1", "$"),
        # JSON has no NaN: msgspec sends it as null, and the reply says so
        ("step", StepRequest(instruction=instruction, observation=_nan_at(obs)),
         "NaN or infinite number", "$.observation.objects[0].position[0]"),
    ]  # fmt: skip
    for leaf, message, error, field in bad:
        with pytest.raises(ServiceError) as refused:
            ask(model, leaf, message, StepReply)
        assert error in str(refused.value), (leaf, str(refused.value))
        assert refused.value.reply.field == field, (leaf, refused.value.reply)
        assert ask(model, "step", good, StepReply).step  # still serving
    raw = list(model.get(keys.model("plan"), payload=b"not json", timeout=10))
    error = json.loads(raw[0].err.payload.to_bytes())
    assert "not valid JSON" in error["error"] and error["field"] == "$"
    expected = loaded.complete(step_body(instruction, []), obs)
    assert ask(model, "step", good, StepReply).step == expected


def test_observation_checks_in_process(scenes):
    """What a NaN cannot bring over JSON still gets a clear refusal in-process."""
    _, obs = scenes[0]
    with pytest.raises(RequestRejected, match=r"<obj_1> has a non-finite value"):
        check_observation(_nan_at(obs))
    wrong_entity = msgspec.structs.replace(obs.objects[1], entity="<obj_7>")
    with pytest.raises(RequestRejected, match=r"object 2 has entity '<obj_7>'") as refused:
        check_observation(msgspec.structs.replace(obs, objects=[obs.objects[0], wrong_entity]))
    assert refused.value.field == "$.observation.objects[1].entity"


def test_concurrent_requests_are_batched_and_answer_as_sequential(model, scenes):
    requests: list[tuple[str, Message, type]] = []
    for instruction, obs in scenes:
        requests.append(("step", StepRequest(instruction=instruction, observation=obs), StepReply))
        requests.append(
            ("answer", AnswerRequest(question="What colour is <obj_2>?", observation=obs),
             AnswerReply)
        )  # fmt: skip
        requests.append(
            ("plan", PlanRequest(instruction=instruction, observation=obs, max_steps=3), PlanReply)
        )
    sequential = [ask(model, leaf, message, kind) for leaf, message, kind in requests]
    results: dict[int, Message] = {}
    errors: list[BaseException] = []
    start = threading.Barrier(CONCURRENT_CLIENTS)

    def client(c: int) -> None:
        try:
            start.wait()
            for i in range(c, c + len(requests)):  # every client asks everything, shifted
                leaf, message, kind = requests[i % len(requests)]
                results[c * len(requests) + i % len(requests)] = ask(model, leaf, message, kind)
        except BaseException as error:
            errors.append(error)

    threads = [threading.Thread(target=client, args=(c,)) for c in range(CONCURRENT_CLIENTS)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not errors, errors
    assert len(results) == CONCURRENT_CLIENTS * len(requests)
    for key, reply in results.items():
        assert reply == sequential[key % len(requests)], key
    info = request(model, keys.info("model", MODEL_ID), Ping(seq=1), ServiceInfo)
    assert int(info.details["largest_batch"]) > 1  # requests really were decoded together


def test_doctor_shows_model_version_and_checkpoint_hash(model, procs, loaded):
    result = procs.run("doctor", "--json", "--expect", "router,model")
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads(result.stdout)
    details = next(s for s in report["services"] if s["role"] == "model")["details"]
    sha = hashlib.sha256((DEFAULT_CHECKPOINT / "model.safetensors").read_bytes()).hexdigest()
    assert details["checkpoint_sha256"] == sha[:12]
    assert details["params"] == str(loaded.model.num_params())
    assert details["encoder"] == loaded.model.config.encoder
    assert details["model"].startswith("EmbodiedLM")
    table = procs.run("doctor", "--expect", "router,model")
    assert f"checkpoint_sha256={sha[:12]}" in table.stdout


def test_cli_asks_the_model_about_the_running_sims_scene(model, procs, loaded):
    procs.tabletalk("sim", "--robot", "cli-sim", "--publish-hz", "0", "--camera-hz", "0")
    wait_until(lambda: LiveService("sim", "cli-sim") in list_alive(model), READY_S)
    step = procs.run("model", "step", "Stack <obj_1> on <obj_2>.", "--robot", "cli-sim", "--json")
    assert step.returncode == 0, step.stdout + step.stderr
    reply = json.loads(step.stdout)
    assert reply["model"] and reply["step"] == reply["step"].strip() and reply["step"]
    bad = procs.run("model", "ask", "What colour is <obj_9>?", "--robot", "cli-sim")
    assert bad.returncode == 1 and "unknown entity <obj_9>" in bad.stderr
