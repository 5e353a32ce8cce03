"""Language-Table long-horizon tasks: t1 block to block, t2 sort into corners, t3 one side
together. Small blocks on the open table, moved by pushing (t2 may also lift)."""

from __future__ import annotations

import itertools
import random

from bus.sim_messages import Observation, Scene
from tasks import thresholds as T
from tasks import world_view as W
from tasks.base import (
    BLOCK_COLORS,
    Episode,
    Rejected,
    Split,
    Task,
    random_blocks,
)
from tasks.goals import CORNERS, ClusterGoal, PushPairGoal, SortGoal
from tasks.prompts import pick_template

LANGTABLE_SHAPES = ("cube", "cylinder")  # small, compact: touching centres sit < 5 cm apart
LANGTABLE_SIZES = ("small",)


def _blocks(rng: random.Random, n: int, colors: list[str]):
    return random_blocks(rng, n, colors, shapes=LANGTABLE_SHAPES, sizes=LANGTABLE_SIZES)


class BlockToBlock(Task):
    id, kind, title = "t1", "plan", "block to block"

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        palette = rng.sample(BLOCK_COLORS, (n_objects + 1) // 2)
        colors = [c for c in palette for _ in range(2)][:n_objects]
        rng.shuffle(colors)
        corner = rng.choice(CORNERS)
        question = pick_template(self.id, split, rng).format(corner=corner.replace("_", " "))
        scene = Scene(objects=_blocks(rng, n_objects, colors))
        goal = PushPairGoal(corner)
        return Episode(self.id, seed, split, scene, question, goal, T.PUSH_STEP_BUDGET)

    def bind(self, episode: Episode, obs: Observation) -> None:
        g = episode.goal
        corner = obs.regions[g.corner]
        ranked = sorted(W.blocks(obs), key=lambda o: W.distance_xy(o.position, corner))
        mover = ranked[0]
        if W.distance_xy(ranked[1].position, corner) - W.distance_xy(mover.position, corner) < 0.02:
            raise Rejected("two blocks are about equally close to the corner")
        partners = [o for o in W.blocks(obs) if o.color == mover.color and o.id != mover.id]
        if len(partners) != 1:
            raise Rejected("the closest block has no unique partner")
        g.mover, g.partner = mover.id, partners[0].id
        if W.distance_xy(mover.position, partners[0].position) < T.BLOCK_TO_BLOCK:
            raise Rejected("already together")


def best_assignment(
    obs: Observation, colors: list[str], among: tuple[str, ...] = CORNERS
) -> dict[str, str]:
    """Colour → corner (of ``among``) keeping the most blocks already sorted, then the least
    total distance.

    Preferring what is already done keeps the assignment stable while the oracle works."""
    best, best_cost = {}, (0, float("inf"))
    for corners in itertools.permutations(among, len(colors)):
        distances = [
            W.distance_xy(o.position, obs.regions[corner])
            for color, corner in zip(colors, corners, strict=True)
            for o in W.with_color(obs, color)
        ]
        cost = (-sum(d <= T.SORT_TOLERANCE for d in distances), sum(distances))
        if cost < best_cost:
            best, best_cost = dict(zip(colors, corners, strict=True)), cost
    return best


class SortIntoCorners(Task):
    id, kind, title = "t2", "plan", "sort into corners"

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        n_colors = min(len(CORNERS), (n_objects + 1) // 2)
        palette = rng.sample(BLOCK_COLORS, n_colors)
        colors = [palette[i % n_colors] for i in range(n_objects)]  # at most two per colour
        rng.shuffle(colors)
        question = pick_template(self.id, split, rng)
        budget = T.SORT_STEP_BUDGET_PER_BLOCK * n_objects
        scene = Scene(objects=_blocks(rng, n_objects, colors))
        goal = SortGoal(palette)
        return Episode(self.id, seed, split, scene, question, goal, budget)

    def bind(self, episode: Episode, obs: Observation) -> None:
        if episode.goal.holds(obs):
            raise Rejected("already sorted")
        episode.goal.corners = best_assignment(obs, episode.goal.colors)


def side_sign(side: str) -> int:
    return -1 if side == "left" else 1


class OneSideTogether(Task):
    id, kind, title = "t3", "plan", "one side together"

    def sample(self, rng: random.Random, n_objects: int, split: Split, seed: int) -> Episode:
        side = rng.choice(("left", "right"))
        other = "right" if side == "left" else "left"
        colors = [rng.choice(BLOCK_COLORS) for _ in range(n_objects)]
        question = pick_template(self.id, split, rng).format(side=side, other=other)
        budget = T.CLUSTER_STEP_BUDGET_PER_BLOCK * n_objects
        scene = Scene(objects=_blocks(rng, n_objects, colors))
        goal = ClusterGoal(side, [], [])
        return Episode(self.id, seed, split, scene, question, goal, budget)

    def bind(self, episode: Episode, obs: Observation) -> None:
        g = episode.goal
        sign = side_sign(g.side)
        if any(abs(o.position[0]) < T.SIDE_DIVIDE_MARGIN for o in W.blocks(obs)):
            raise Rejected("a block sits on the divide")
        g.members = [o.id for o in W.blocks(obs) if o.position[0] * sign > 0]
        g.others = [o.id for o in W.blocks(obs) if o.position[0] * sign < 0]
        if len(g.members) < 2 or not g.others:
            raise Rejected("need two blocks on the asked side and one on the other")
        if g.together(obs):
            raise Rejected("already together")
        g.others_at = {o: W.by_id(obs, o).position for o in g.others}
