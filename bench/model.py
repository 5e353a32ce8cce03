"""`tabletalk bench model`: how fast the model host answers, each figure beside a baseline
measured in the same run.

* next-step latency p50/p99 at 3, 8 and 16 objects, in-process (``LoadedModel.complete``, the
  call ``eval --planner model`` makes per step), beside issue 4's aim;
* decode tokens/s with the KV cache, beside decoding without it (a full forward per token),
  and batched (``generate_batch`` over BATCH_ROWS prompts) beside one prompt at a time;
* throughput over the bus with 1/4/16 concurrent clients against a real model service in a
  private graph, micro-batching on (``--max-batch 16``) beside off (``--max-batch 1``); every
  reply is checked against the in-process answer;
* parameters, checkpoint size, peak RSS of this process and of the service.
"""

from __future__ import annotations

import resource
import statistics
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import msgspec
import torch

from bench.harness import Figure, Progress, Row, percentiles, ratio
from bus import keys
from bus.liveliness import LiveService
from bus.model_messages import StepReply, StepRequest
from bus.rpc import request
from bus.sim_messages import Observation
from model_host.batching import Encoded, text_tensors
from model_host.model import NO_TEXT
from model_host.planner import DEFAULT_CHECKPOINT, LoadedModel
from model_host.service import checkpoint_hash
from model_host.serving import complete_batch, encode, step_body
from model_host.train import CHECKPOINT
from sim_host.env import TabletopEnv
from tabletalk.local_graph import LocalGraph
from tasks.runner import LocalSimClient, start_episode
from tasks.suites import all_tasks

SCENE_SIZES = (3, 8, 16)
SCENES_PER_SIZE = 5  # different seeds, cycled through by the timed requests
TASK = "p2"  # stacking: the instruction family of the latency prompts
TASK_MAX_OBJECTS = 8  # the task samplers stop here; 16-object scenes borrow an 8's instruction
THROUGHPUT_OBJECTS = 8
WARMUP = 3  # untimed calls before each timing
LATENCY_TARGET_MS = 20.0  # issue 4's aim for the next-step p50 on 2 CPU cores
DECODE_TOKENS = 32  # tokens per decode-rate measurement
DECODE_REPEATS = 5  # each decode timing is the fastest of this many (robust to a busy box)
BATCH_ROWS = 16  # rows of the batched decode-rate measurement
REQUEST_TIMEOUT_S = 60.0
KIB = 1024


@dataclass(frozen=True)
class ModelBenchConfig:
    checkpoint: str | None = None  # None: the shipped one
    requests: int = 200  # timed steps per scene size, and requests per client count
    clients: tuple[int, ...] = (1, 4, 16)  # concurrent client counts over the bus
    max_batch: int = 16  # the batched service's --max-batch
    threads: int = 0  # torch threads here and in the services (0: torch's default)

    def __post_init__(self) -> None:
        if self.threads < 0:
            raise ValueError(f"bad thread count {self.threads}: must be >= 0 (0: torch's default)")
        if self.requests < 1 or self.max_batch < 1:
            raise ValueError(
                f"bad requests {self.requests} or max_batch {self.max_batch}: each at least 1"
            )
        if not self.clients or min(self.clients) < 1:
            raise ValueError(f"bad client counts {self.clients}: each at least 1")


class Latency(msgspec.Struct):
    p50: float
    p99: float
    n: int
    prompt_tokens: float  # mean over the requests
    new_tokens: float  # mean answer length, in tokens
    objects_from_sim: int  # the rest, if any, are copies with new ids


class Throughput(msgspec.Struct):
    batched: float  # requests/s, service --max-batch N
    unbatched: float  # requests/s, service --max-batch 1
    ratio: float
    requests: int
    wrong: int  # replies (from either service) that differ from the in-process answer


class ModelBench(msgspec.Struct):
    step_latency_ms: dict[str, Latency]  # objects -> figures
    latency_target_ms: float
    decode_tokens_per_s: Figure  # baseline: no KV cache
    batched_decode_tokens_per_s: Figure  # BATCH_ROWS rows at once; baseline: one row
    throughput_rps: dict[str, Throughput]  # concurrent clients -> figures
    batching_speedup_16: float  # throughput ratio at 16 clients (or the most measured)
    batching_clients: int  # the client count that ratio is for
    max_batch: int
    params: int
    checkpoint: str
    checkpoint_bytes: int
    checkpoint_sha256: str
    peak_rss_bytes: int  # this process: the model in-process plus the simulator
    service_peak_rss_bytes: int  # the batched model service process
    torch_threads: int
    notes: list[str]


Scene = tuple[str, Observation]  # (instruction, observation)


def with_copies(obs: Observation, n: int) -> Observation:
    """``obs`` grown to ``n`` objects by copying its objects under new ids; all ids are
    renumbered 1..n (nothing rests on anything, so no stale references remain)."""
    objects = []
    for i in range(n):
        source = obs.objects[i % len(obs.objects)]
        objects.append(
            msgspec.structs.replace(
                source, id=i + 1, entity=f"<obj_{i + 1}>", resting_on=None, in_gripper=False
            )
        )
    gripper = msgspec.structs.replace(obs.gripper, holding=None)
    return msgspec.structs.replace(obs, objects=objects, gripper=gripper)


def _scenes(env: TabletopEnv, n: int, notes: list[str]) -> tuple[list[Scene], int]:
    """SCENES_PER_SIZE stacking prompts at ``n`` objects, and how many objects the sim placed."""
    sim = LocalSimClient(env)
    task = all_tasks()[TASK]
    scenes: list[Scene] = []
    placed = n
    for seed in range(SCENES_PER_SIZE):
        episode, obs = start_episode(task, sim, min(n, TASK_MAX_OBJECTS), "test", seed)
        if n > TASK_MAX_OBJECTS:
            try:
                obs = env.reset(seed=seed, n_objects=n)
            except ValueError:  # the sim could not place them all: real objects plus copies
                real = _largest_scene(env, n, seed)
                placed = min(placed, len(real.objects))
                obs = with_copies(real, n)
        scenes.append((episode.question, obs))
    if n > TASK_MAX_OBJECTS:
        notes.append(
            f"{n} objects: random sim scenes with the instruction of a {TASK_MAX_OBJECTS}-object "
            f"{TASK} episode (the task samplers stop at {TASK_MAX_OBJECTS})"
        )
    return scenes, placed


def _largest_scene(env: TabletopEnv, n: int, seed: int) -> Observation:
    for k in range(n - 1, 0, -1):
        try:
            return env.reset(seed=seed, n_objects=k)
        except ValueError:
            continue
    raise ValueError(f"the sim could not place even one object (seed {seed})")


def _step_latency(loaded: LoadedModel, scenes: list[Scene], requests: int, placed: int) -> Latency:
    bodies = [(step_body(q, []), obs) for q, obs in scenes]
    for body, obs in bodies[:WARMUP]:
        loaded.complete(body, obs)
    samples, prompt, new = [], [], []
    for i in range(requests):
        body, obs = bodies[i % len(bodies)]
        start = time.perf_counter()
        loaded.complete(body, obs)
        samples.append(1000 * (time.perf_counter() - start))
    for body, obs in bodies:
        c = complete_batch(loaded, [(body, obs)])[0]
        prompt.append(c.prompt_tokens)
        new.append(c.new_tokens)
    p50, p99 = percentiles(samples, 0.5, 0.99)
    return Latency(
        p50=p50, p99=p99, n=requests,
        prompt_tokens=statistics.mean(prompt), new_tokens=statistics.mean(new),
        objects_from_sim=placed,
    )  # fmt: skip


def _prompt(loaded: LoadedModel, scene: Scene) -> Encoded:
    return encode(loaded, step_body(scene[0], []), scene[1])


def _inputs(e: Encoded) -> dict[str, torch.Tensor]:
    states = torch.from_numpy(e.states)[None]
    text_rows, text_states = text_tensors([e], len(e.ids))  # None, None without the text path
    return dict(
        idx=torch.tensor([e.ids]), obs_slots=torch.tensor([e.slots]), states=states,
        state_mask=torch.ones(states.shape[:2], dtype=torch.bool), text_rows=text_rows,
        text_states=text_states,
    )  # fmt: skip


@torch.no_grad()
def _decode_rates(loaded: LoadedModel, scenes: list[Scene]) -> tuple[Figure, Figure]:
    """Tokens/s of the incremental steps alone: (time for 1 + N tokens) - (time for 1)."""
    model = loaded.model
    one = _inputs(_prompt(loaded, scenes[0]))

    def fastest(job: Callable[[int], None], n: int) -> float:
        times = []
        for _ in range(DECODE_REPEATS):
            start = time.perf_counter()
            job(n)
            times.append(time.perf_counter() - start)
        return min(times)

    def rate(job: Callable[[int], None], rows: int = 1) -> float:
        job(2)  # warm up
        return rows * DECODE_TOKENS / (fastest(job, 1 + DECODE_TOKENS) - fastest(job, 1))

    def cached(n: int) -> None:
        model.generate(**one, max_new_tokens=n)  # no stop token: exactly n tokens

    def uncached(n: int) -> None:  # greedy, the whole sequence through forward() per token
        idx, slots, text_rows = one["idx"], one["obs_slots"], one["text_rows"]
        for _ in range(n):
            logits, _ = model(idx, slots, one["states"], one["state_mask"],
                              text_rows=text_rows, text_states=one["text_states"])  # fmt: skip
            token = logits[:, -1].argmax(-1, keepdim=True)
            idx = torch.cat([idx, token], dim=1)
            slots = torch.cat([slots, torch.full_like(token, -1)], dim=1)
            if text_rows is not None:
                text_rows = torch.cat([text_rows, torch.full_like(token, NO_TEXT)], dim=1)

    kv, no_kv = rate(cached), rate(uncached)

    prompts = [_prompt(loaded, scenes[i % len(scenes)]) for i in range(BATCH_ROWS)]
    rows = [_inputs(e) for e in prompts]
    length = max(r["idx"].size(1) for r in rows)
    idx = torch.zeros(BATCH_ROWS, length, dtype=torch.long)
    slots = torch.full((BATCH_ROWS, length), -1, dtype=torch.long)
    mask = torch.zeros(BATCH_ROWS, length, dtype=torch.bool)
    n_obj = max(r["states"].size(1) for r in rows)
    states = torch.zeros(BATCH_ROWS, n_obj, rows[0]["states"].size(2))
    state_mask = torch.zeros(BATCH_ROWS, n_obj, dtype=torch.bool)
    for b, r in enumerate(rows):
        t, k = r["idx"].size(1), r["states"].size(1)
        idx[b, length - t :], slots[b, length - t :] = r["idx"][0], r["obs_slots"][0]
        mask[b, length - t :] = True
        states[b, :k], state_mask[b, :k] = r["states"][0], True
    text_rows, text_states = text_tensors(prompts, length, left=True)

    def batched(n: int) -> None:
        model.generate_batch(idx, slots, mask, states, state_mask, max_new_tokens=n,
                             text_rows=text_rows, text_states=text_states)  # fmt: skip

    batch_rate = rate(batched, BATCH_ROWS)
    return Figure.beside(kv, no_kv), Figure.beside(batch_rate, kv)


def _peak_rss_of(pid: int) -> int:
    """VmHWM of a live process, in bytes (0 where /proc is not there)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * KIB
    except OSError:
        pass
    return 0


def _throughput(
    pool: list[tuple[StepRequest, str]], clients: tuple[int, ...], requests: int,
    max_batch: int, checkpoint: Path, threads: int, progress: Callable[[str], None],
) -> tuple[dict[int, float], dict[int, int], int]:  # fmt: skip
    """Against one model service: requests/s and wrong replies per client count, and the
    service's peak RSS."""
    service_id = f"bench-b{max_batch}"
    args = ["model", "--id", service_id, "--max-batch", str(max_batch)]
    args += ["--checkpoint", str(checkpoint), "--threads", str(threads)]
    rates: dict[int, float] = {}
    wrong: dict[int, int] = {}
    lock = threading.Lock()
    with LocalGraph([args], [LiveService("model", service_id)]) as graph:
        key = keys.model("step")

        def ask(i: int, n: int = 0) -> None:
            message, expected = pool[i % len(pool)]
            reply = request(graph.session, key, message, StepReply, timeout_s=REQUEST_TIMEOUT_S)
            if reply.step != expected:
                with lock:
                    wrong[n] = wrong.get(n, 0) + 1

        for i in range(WARMUP):
            ask(i)
        for n in clients:
            wrong[n] = 0
            progress(f"  {n} client(s), --max-batch {max_batch} ...")
            per_client = max(1, requests // n)

            def client(c: int, n: int = n, per_client: int = per_client) -> None:
                for j in range(per_client):
                    ask(c * per_client + j, n)

            threads = [threading.Thread(target=client, args=(c,)) for c in range(n)]
            start = time.perf_counter()
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            rates[n] = n * per_client / (time.perf_counter() - start)
        rss = _peak_rss_of(graph.processes[-1].pid)
    return rates, wrong, rss


def run(config: ModelBenchConfig, progress: Progress) -> ModelBench:
    """``config.threads`` sets torch's thread count here and in the services."""
    checkpoint, requests, clients = config.checkpoint, config.requests, config.clients
    max_batch, threads = config.max_batch, config.threads
    if threads:
        torch.set_num_threads(threads)
    folder = Path(checkpoint or DEFAULT_CHECKPOINT)
    progress(f"loading {folder} ...")
    loaded = LoadedModel(folder)
    notes: list[str] = []
    env = TabletopEnv("bench-model")
    try:
        scenes = {}
        latency = {}
        for n in SCENE_SIZES:
            progress(f"next-step latency, {n} objects x {requests} ...")
            scenes[n], placed = _scenes(env, n, notes)
            latency[str(n)] = _step_latency(loaded, scenes[n], requests, placed)
            if placed < n:
                notes.append(
                    f"{n} objects: the sim placed {placed}; the rest are copies with new ids"
                )
    finally:
        env.close()
    progress("decode tokens/s ...")
    decode, batched_decode = _decode_rates(loaded, scenes[THROUGHPUT_OBJECTS])

    pool: list[tuple[StepRequest, str]] = []
    for q, obs in scenes[THROUGHPUT_OBJECTS]:
        first = loaded.complete(step_body(q, []), obs)
        second = loaded.complete(step_body(q, [first]), obs)
        pool.append((StepRequest(instruction=q, observation=obs), first))
        pool.append((StepRequest(instruction=q, observation=obs, steps=[first]), second))
    progress(f"throughput over the bus, {THROUGHPUT_OBJECTS} objects, {requests} requests ...")
    on, wrong_on, service_rss = _throughput(
        pool, clients, requests, max_batch, folder, threads, progress
    )
    off, wrong_off, _ = _throughput(pool, clients, requests, 1, folder, threads, progress)
    throughput = {
        str(n): Throughput(
            on[n],
            off[n],
            ratio(on[n], off[n]),
            max(1, requests // n) * n,
            wrong_on[n] + wrong_off[n],
        )
        for n in clients
    }
    top = 16 if 16 in clients else max(clients)
    return ModelBench(
        step_latency_ms=latency,
        latency_target_ms=LATENCY_TARGET_MS,
        decode_tokens_per_s=decode,
        batched_decode_tokens_per_s=batched_decode,
        throughput_rps=throughput,
        batching_speedup_16=ratio(on[top], off[top]),
        batching_clients=top,
        max_batch=max_batch,
        params=loaded.model.num_params(),
        checkpoint=str(folder),
        checkpoint_bytes=(folder / CHECKPOINT).stat().st_size,
        checkpoint_sha256=checkpoint_hash(folder),
        peak_rss_bytes=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * KIB,
        service_peak_rss_bytes=service_rss,
        torch_threads=torch.get_num_threads(),
        notes=notes,
    )


def rows(b: ModelBench) -> list[Row | str]:
    aim = b.latency_target_ms
    out: list[Row | str] = []
    for n, lat in b.step_latency_ms.items():
        out.append(
            Row(f"next step p50 ms @ {n} objects", lat.p50, aim, ratio(lat.p50, aim), "(aim)")
        )
        out.append(
            Row(f"next step p99 ms @ {n} objects", lat.p99,
                note=f"({lat.prompt_tokens:.0f} prompt, {lat.new_tokens:.1f} answer tokens)")
        )  # fmt: skip
    d, bd = b.decode_tokens_per_s, b.batched_decode_tokens_per_s
    out.append(Row("decode tokens/s", d.value, d.baseline, d.ratio, "(no KV cache)", digits=0))
    out.append(
        Row(f"decode tokens/s, batch of {BATCH_ROWS}", bd.value, bd.baseline, bd.ratio,
            "(one at a time)", digits=0)
    )  # fmt: skip
    for n, t in b.throughput_rps.items():
        out.append(
            Row(f"steps/s over the bus, {n} client(s)", t.batched, t.unbatched, t.ratio,
                "(--max-batch 1)", digits=1)
        )  # fmt: skip
    wrong = max((t.wrong for t in b.throughput_rps.values()), default=0)
    out += [
        Row(f"batching speedup @ {b.batching_clients} clients", b.batching_speedup_16),
        Row("replies differing from in-process", wrong),
        Row("parameters", b.params),
        Row("checkpoint bytes", b.checkpoint_bytes, note=f"sha256 {b.checkpoint_sha256}"),
        Row("peak RSS MiB (bench / service)", b.peak_rss_bytes / KIB**2,
            b.service_peak_rss_bytes / KIB**2, digits=1),
        Row("torch threads", b.torch_threads),
    ]  # fmt: skip
    out += [f"note: {note}" for note in b.notes]
    return out
