"""`tabletalk model`: the EmbodiedLM on the bus.

Queryables ``tt/model/step`` (next step of PaLM-E's planning loop), ``tt/model/plan`` (the
model's own steps fed back until it says ``done``) and ``tt/model/answer`` (embodied
questions). Every request carries its observation; prompts are the planner's own
(model_host.serving), so the service answers what ``tabletalk eval --planner model`` would.

Concurrent requests are micro-batched: the Zenoh callback only puts each query on a queue;
one worker takes up to ``max_batch`` waiting requests (waiting at most ``batch_wait_s`` for
more after the first, while requests are coming together) and decodes them as one batch.
Plans take one step per round, and requests that arrive meanwhile join the next round
instead of waiting for the plan to end.
A request that does not decode or that the model cannot read (an unknown entity, no or too
many objects, empty text, a non-finite state value) gets an error reply naming the field
and value; the service keeps serving.
"""

from __future__ import annotations

import json
import logging
import queue
import re
import threading
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import torch
import zenoh

from bus import keys
from bus.model_messages import (
    MAX_PLAN_STEPS,
    AnswerReply,
    AnswerRequest,
    PlanEnd,
    PlanReply,
    PlanRequest,
    StepReply,
    StepRequest,
)
from bus.node import ServiceNode
from bus.rpc import RequestRejected, queue_queries, read_request, reply_failure, send_reply
from bus.schema import Message
from bus.session import BusConfig
from bus.sim_messages import Observation
from model_host.features import MAX_OBJECTS, state_matrix
from model_host.planner import LoadedModel, weights_sha256
from model_host.serving import Completion, answer_body, complete_batch, step_body
from model_host.train import CHECKPOINT
from tasks.prompts import DONE

log = logging.getLogger(__name__)
DEFAULT_MAX_BATCH = 16  # requests decoded together; 1 turns micro-batching off
BATCH_WAIT_S = 0.002  # after the first waiting request, how long to wait for more
IDLE_POLL_S = 0.2  # how often an idle worker looks at the stop flag
HASH_CHARS = 12  # hex digits of the checkpoint's sha256 shown in doctor and in replies
ENTITY_RE = re.compile(r"<obj_(\d+)>")
VECTOR_FIELDS = ("position", "half_extents")  # per-object [x, y, z] fields


@dataclass(frozen=True)
class ModelServiceConfig:
    checkpoint: Path
    max_batch: int = DEFAULT_MAX_BATCH
    batch_wait_s: float = BATCH_WAIT_S
    service_id: str | None = None
    threads: int = 0  # torch intra-op threads; 0 keeps torch's default (one per core)

    def __post_init__(self) -> None:
        if self.max_batch < 1:
            raise ValueError(f"bad max batch {self.max_batch}: must be >= 1 (1: no batching)")
        if not 0 <= self.batch_wait_s <= 1:
            raise ValueError(f"bad batch wait {self.batch_wait_s!r} s: use 0 to 1 seconds")
        if self.threads < 0:
            raise ValueError(f"bad thread count {self.threads}: must be >= 0 (0: torch's default)")
        if self.service_id is not None:
            keys.alive("model", self.service_id)  # refuses an id that would break the key space


def checkpoint_hash(folder: Path) -> str:
    """The first HASH_CHARS hex digits of the weights' sha256: which model answered."""
    return weights_sha256(folder)[:HASH_CHARS]


def checkpoint_facts(folder: Path, loaded: LoadedModel) -> dict[str, str]:
    """What `tabletalk doctor` shows about the model: version, size, encoder, hash."""
    config = loaded.model.config
    train = json.loads((folder / "config.json").read_text()).get("train", {})
    return {
        "model": (
            f"EmbodiedLM {train.get('name', '?')}: {config.n_layer} layers x {config.n_embd}, "
            f"{config.n_head} heads, context {config.block_size}, vocab {config.vocab_size}"
        ),
        "params": str(loaded.model.num_params()),
        "encoder": config.encoder,
        "referrals": str(loaded.format.referrals).lower(),
        "checkpoint": str(folder),
        "checkpoint_sha256": checkpoint_hash(folder),
        "checkpoint_bytes": str((folder / CHECKPOINT).stat().st_size),
    }


# ----------------------------------------------------------------------------- validation


def _check_text(text: str, field: str, what: str) -> None:
    if not text.strip():
        raise RequestRejected(f"empty {what}: the model needs text to read", field, text)


def _check_mentions(text: str, field: str, obs: Observation) -> None:
    ids = {o.id for o in obs.objects}
    for match in ENTITY_RE.finditer(text):
        if int(match.group(1)) not in ids:
            scene = ", ".join(o.entity for o in sorted(obs.objects, key=lambda o: o.id))
            raise RequestRejected(
                f"unknown entity {match.group(0)}: the scene has {scene}", field, text
            )


def check_observation(obs: Observation, field: str = "$.observation") -> None:
    """Refuse what the model cannot read, saying where: too few or many objects, an entity
    token that does not match the id, a malformed or non-finite state."""
    n = len(obs.objects)
    if not 1 <= n <= MAX_OBJECTS:
        raise RequestRejected(
            f"a scene needs 1 to {MAX_OBJECTS} objects, got {n}", f"{field}.objects", n
        )
    for i, o in enumerate(obs.objects):
        where = f"{field}.objects[{i}]"
        if o.entity != f"<obj_{o.id}>":
            raise RequestRejected(
                f"object {o.id} has entity {o.entity!r}; expected '<obj_{o.id}>'",
                f"{where}.entity", o.entity,
            )  # fmt: skip
        for name in VECTOR_FIELDS:
            if len(getattr(o, name)) != 3:
                raise RequestRejected(
                    f"{name} must be [x, y, z]", f"{where}.{name}", getattr(o, name)
                )
    try:
        state_matrix(obs)
    except ValueError as error:
        raise RequestRejected(f"bad observation: {error}", f"{field}.objects") from None


def _check_steps(steps: list[str], obs: Observation) -> None:
    for i, step in enumerate(steps):
        _check_text(step, f"$.steps[{i}]", "step")
        _check_mentions(step, f"$.steps[{i}]", obs)


# ----------------------------------------------------------------------------------- jobs


class Job:
    """One request in flight: the prompt it needs next, and what to make of the answer."""

    kind: ClassVar[str]

    def __init__(self, query: zenoh.Query, model: str) -> None:
        self.query = query
        self.model = model

    def prompt(self) -> tuple[str, Observation]:
        raise NotImplementedError

    def feed(self, completion: Completion) -> Message | None:
        """The reply, or None when the job needs another round (a plan's next step)."""
        raise NotImplementedError


def _unreadable(completion: Completion) -> RequestRejected:
    """The model could not read the prompt (the error says why, e.g. it is too long)."""
    return RequestRejected(completion.error)


def _check_planning(request: StepRequest | PlanRequest) -> None:
    """What a step and a plan request both need: an instruction, a readable observation,
    and only objects that scene has, in the instruction and in the steps so far."""
    _check_text(request.instruction, "$.instruction", "instruction")
    check_observation(request.observation)
    _check_mentions(request.instruction, "$.instruction", request.observation)
    _check_steps(request.steps, request.observation)


class StepJob(Job):
    kind = "step"

    def __init__(self, query: zenoh.Query, model: str, request: StepRequest) -> None:
        super().__init__(query, model)
        _check_planning(request)
        self.request = request

    def prompt(self) -> tuple[str, Observation]:
        r = self.request
        return step_body(r.instruction, r.steps), r.observation

    def feed(self, completion: Completion) -> Message:
        if completion.error:
            raise _unreadable(completion)
        return StepReply(
            step=completion.text, done=completion.text == DONE, model=self.model,
            prompt_tokens=completion.prompt_tokens, new_tokens=completion.new_tokens,
        )  # fmt: skip


class PlanJob(Job):
    kind = "plan"

    def __init__(self, query: zenoh.Query, model: str, request: PlanRequest) -> None:
        super().__init__(query, model)
        _check_planning(request)
        if not 1 <= request.max_steps <= MAX_PLAN_STEPS:
            raise RequestRejected(
                f"max_steps must be 1 to {MAX_PLAN_STEPS}, got {request.max_steps}",
                "$.max_steps", request.max_steps,
            )  # fmt: skip
        self.request = request
        self.new: list[str] = []

    def prompt(self) -> tuple[str, Observation]:
        r = self.request
        return step_body(r.instruction, [*r.steps, *self.new]), r.observation

    def _end(self, end: PlanEnd) -> PlanReply:
        return PlanReply(steps=self.new, end=end, model=self.model)

    def feed(self, completion: Completion) -> Message | None:
        if completion.error:
            if self.new:  # its own steps made the prompt too long to go on
                return self._end("context")
            raise _unreadable(completion)
        if completion.text == DONE:
            return self._end("done")
        self.new.append(completion.text)
        return self._end("budget") if len(self.new) >= self.request.max_steps else None


class AnswerJob(Job):
    kind = "answer"

    def __init__(self, query: zenoh.Query, model: str, request: AnswerRequest) -> None:
        super().__init__(query, model)
        _check_text(request.question, "$.question", "question")
        check_observation(request.observation)
        _check_mentions(request.question, "$.question", request.observation)
        self.request = request

    def prompt(self) -> tuple[str, Observation]:
        return answer_body(self.request.question), self.request.observation

    def feed(self, completion: Completion) -> Message:
        if completion.error:
            raise _unreadable(completion)
        return AnswerReply(answer=completion.text, model=self.model)


JOBS: dict[str, tuple[type[Message], type[Job]]] = {
    "step": (StepRequest, StepJob),
    "plan": (PlanRequest, PlanJob),
    "answer": (AnswerRequest, AnswerJob),
}


# --------------------------------------------------------------------------------- server


class ModelServer:
    """The loaded model and the one worker thread that decodes for every queryable."""

    def __init__(self, config: ModelServiceConfig) -> None:
        self.config = config
        if config.threads:
            torch.set_num_threads(config.threads)
        self.loaded = LoadedModel(config.checkpoint)
        self.details = checkpoint_facts(Path(config.checkpoint), self.loaded)
        self.details["max_batch"] = str(config.max_batch)
        self.details["threads"] = str(torch.get_num_threads())
        self.model_id = self.details["checkpoint_sha256"]
        if self.loaded.needs_frames:
            log.warning("this checkpoint reads camera frames, which requests do not carry yet")
        self.inbox: queue.SimpleQueue[tuple[str, zenoh.Query]] = queue.SimpleQueue()
        self.largest_batch = 0
        self.last_batch = 0
        self.served = 0
        self.rounds = 0  # decode rounds, and the requests they held: the mean batch
        self.batched = 0

    def receiver(self, kind: str):
        """The Zenoh callback for one queryable: enqueue and return, never block."""
        inbox = self.inbox
        return lambda query: inbox.put((kind, query))

    def _admit(self, kind: str, query: zenoh.Query, service: str) -> Job | None:
        request_type, job_type = JOBS[kind]
        try:
            return job_type(query, self.model_id, read_request(query, request_type))
        except Exception as failure:
            self._finish(query, service, failure)
            return None

    def _finish(self, query: zenoh.Query, service: str, outcome: Message | Exception) -> None:
        try:
            if isinstance(outcome, Exception):
                reply_failure(query, service, outcome)
            else:
                send_reply(query, outcome)
                self.served += 1
        except Exception as error:  # e.g. the querier gave up; the service goes on
            log.warning("%s: could not reply on %s: %s", service, query.key_expr, error)
        finally:
            query.drop()

    def _gather(self, active: list[Job], service: str, stop: threading.Event) -> None:
        """Fill ``active`` up to max_batch: block for a first request when idle, then wait
        at most batch_wait_s for more, but only while requests have been coming together
        (the last batch held several), so a lone client never pays the wait; while plans
        are rolling, only take what is already waiting."""
        limit = self.config.max_batch
        deadline = None
        if not active:
            try:
                kind, query = self.inbox.get(timeout=IDLE_POLL_S)
            except queue.Empty:
                return
            if (job := self._admit(kind, query, service)) is not None:
                active.append(job)
            if self.last_batch > 1:
                deadline = time.monotonic() + self.config.batch_wait_s
        while len(active) < limit and not stop.is_set():
            remaining = 0.0 if deadline is None else deadline - time.monotonic()
            try:
                if remaining > 0:
                    kind, query = self.inbox.get(timeout=remaining)
                else:
                    kind, query = self.inbox.get_nowait()
            except queue.Empty:
                return
            if (job := self._admit(kind, query, service)) is not None:
                active.append(job)

    def work(self, stop: threading.Event, service: str) -> None:
        """The decode loop: one batch per round until ``stop``."""
        active: list[Job] = []
        while not stop.is_set():
            self._gather(active, service, stop)
            if not active:
                continue
            self.last_batch = len(active)
            self.largest_batch = max(self.largest_batch, len(active))
            self.rounds += 1
            self.batched += len(active)
            try:
                completions = complete_batch(self.loaded, [job.prompt() for job in active])
            except Exception as failure:
                for job in active:
                    self._finish(job.query, service, failure)
                active = []
                continue
            still: list[Job] = []
            for job, completion in zip(active, completions, strict=True):
                try:
                    reply = job.feed(completion)
                except Exception as failure:
                    self._finish(job.query, service, failure)
                    continue
                if reply is None:
                    still.append(job)
                else:
                    self._finish(job.query, service, reply)
            active = still
            self.details["largest_batch"] = str(self.largest_batch)
            self.details["served"] = str(self.served)
            self.details["rounds"] = str(self.rounds)
            self.details["batched"] = str(self.batched)
        for job in active:
            self._finish(job.query, service, RuntimeError("the model service is stopping"))


def main(bus: BusConfig, config: ModelServiceConfig) -> None:
    server = ModelServer(config)
    with ServiceNode("model", bus, service_id=config.service_id, details=server.details) as node:
        server.details = node.details  # live counters show in doctor
        worker = threading.Thread(
            target=server.work, args=(node.stop, node.name), name="model-batches", daemon=True
        )
        worker.start()
        with ExitStack() as stack:
            for kind in JOBS:
                queryable = queue_queries(node.session, keys.model(kind), server.receiver(kind))
                stack.callback(queryable.undeclare)
            log.info(
                "model %s ready: %s params, checkpoint %s, max batch %d",
                node.name, server.details["params"], server.model_id, config.max_batch,
            )  # fmt: skip
            node.wait()
        worker.join(timeout=IDLE_POLL_S * 5)
