"""`tabletalk bench sim`: physics, skills, rendering and oracle episodes, each beside a
baseline measured in the same run (an empty table, a bare MuJoCo render, the same episodes
in-process instead of over the bus)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import msgspec
import mujoco

from bench.harness import Figure, Progress, Row
from bus.liveliness import LiveService
from bus.sim_client import SimClient
from sim_host.env import TabletopEnv
from tabletalk.local_graph import LocalGraph
from tasks.oracle import OraclePlanner
from tasks.runner import LocalSimClient, episode_seed, run_episode
from tasks.suites import all_tasks

PHYSICS_STEPS = 4000
SKILL_SCENES = 10
RENDER_FRAMES = 30
EPISODE_TASKS = ("p1", "p2", "l1", "t2")
OBJECTS = 6
RENDER_SIZES = (64, 128)


@dataclass(frozen=True)
class SimBenchConfig:
    episodes: int = 40  # oracle episodes to time, in-process and over the bus

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise ValueError(f"bad episodes {self.episodes}: must be at least 1")


class SkillTiming(msgspec.Struct):
    wall_ms: float
    sim_ms: float
    n: int


class SimBench(msgspec.Struct):
    physics_steps_per_s: Figure  # baseline: the empty table
    real_time_factor: float  # simulated seconds per wall second during skills
    skills: dict[str, SkillTiming]
    render_ms: dict[str, Figure]  # baseline: one bare RGB render of the same model
    oracle_episodes_per_min: Figure  # baseline: the same episodes in-process


def _steps_per_s(env: TabletopEnv) -> float:
    model, data = env.sim.model, env.sim.data
    start = time.perf_counter()
    for _ in range(PHYSICS_STEPS):
        mujoco.mj_step(model, data)
    return PHYSICS_STEPS / (time.perf_counter() - start)


def _skills(env: TabletopEnv) -> tuple[dict[str, SkillTiming], float]:
    plan = {
        "pick": "pick <obj_1>",
        "place": "place <obj_1> on <obj_2>",
        "push": "push <obj_3> to center",
    }
    wall = {k: 0.0 for k in plan}
    sim = {k: 0.0 for k in plan}
    for seed in range(SKILL_SCENES):
        env.reset(seed=seed, n_objects=4)
        for name, text in plan.items():
            t0, s0 = time.perf_counter(), env.sim.data.time
            env.do(text)
            wall[name] += time.perf_counter() - t0
            sim[name] += env.sim.data.time - s0
    timings = {
        k: SkillTiming(1000 * wall[k] / SKILL_SCENES, 1000 * sim[k] / SKILL_SCENES, SKILL_SCENES)
        for k in plan
    }
    return timings, sum(sim.values()) / sum(wall.values())


def _render(env: TabletopEnv, size: int) -> Figure:
    env.render(size, size)  # warm the renderer cache
    start = time.perf_counter()
    for _ in range(RENDER_FRAMES):
        env.render(size, size)
    ours = 1000 * (time.perf_counter() - start) / RENDER_FRAMES
    renderer = mujoco.Renderer(env.sim.model, height=size, width=size)
    try:
        renderer.update_scene(env.sim.data, camera="top")
        renderer.render()
        start = time.perf_counter()
        for _ in range(RENDER_FRAMES):
            renderer.update_scene(env.sim.data, camera="top")
            renderer.render()
        bare = 1000 * (time.perf_counter() - start) / RENDER_FRAMES
    finally:
        renderer.close()
    return Figure.beside(ours, bare)


def _episodes_per_min(sim, episodes: int) -> float:
    tasks, planner = all_tasks(), OraclePlanner()
    start = time.perf_counter()
    for i in range(episodes):
        task_id = EPISODE_TASKS[i % len(EPISODE_TASKS)]
        run_episode(
            tasks[task_id],
            planner,
            sim,
            OBJECTS,
            "test",
            episode_seed(task_id, OBJECTS, i, 0, "test"),
        )
    return 60 * episodes / (time.perf_counter() - start)


def run(config: SimBenchConfig, progress: Progress) -> SimBench:
    episodes = config.episodes
    env = TabletopEnv("bench")
    progress("physics ...")
    env.reset(seed=0, n_objects=1)
    empty = _steps_per_s(env)
    env.reset(seed=0, n_objects=8)
    full = _steps_per_s(env)
    progress("skills ...")
    skills, rtf = _skills(env)
    progress("render ...")
    env.reset(seed=0, n_objects=8)
    render = {str(size): _render(env, size) for size in RENDER_SIZES}
    progress(f"oracle episodes x {episodes} in-process and over the bus ...")
    local = _episodes_per_min(LocalSimClient(env), episodes)
    env.close()
    with LocalGraph(
        [["sim", "--robot", "bench", "--camera-hz", "0"]], [LiveService("sim", "bench")]
    ) as g:
        bus = _episodes_per_min(SimClient(g.session, "bench"), episodes)
    return SimBench(
        physics_steps_per_s=Figure.beside(full, empty),
        real_time_factor=rtf,
        skills=skills,
        render_ms=render,
        oracle_episodes_per_min=Figure.beside(bus, local),
    )


def rows(b: SimBench) -> list[Row]:
    p, e = b.physics_steps_per_s, b.oracle_episodes_per_min
    out = [
        Row("physics steps/s (8 objects)", p.value, p.baseline, p.ratio, "(empty table)"),
        Row("real-time factor during skills", b.real_time_factor),
    ]
    for name, t in b.skills.items():
        out.append(Row(f"{name} wall ms", t.wall_ms, note=f"({t.sim_ms:.0f} ms simulated)"))
    for size, r in b.render_ms.items():
        out.append(
            Row(f"render rgb+seg ms @ {size} px", r.value, r.baseline, r.ratio, "(bare rgb)")
        )
    out.append(
        Row("oracle episodes/min over the bus", e.value, e.baseline, e.ratio, "(in-process)")
    )
    return out
