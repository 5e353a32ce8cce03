"""`tabletalk sim reset|state|do`: one request to a running sim, printed for a person or --json."""

from __future__ import annotations

import sys
from pathlib import Path

import msgspec

from bus.rpc import RequestFailed
from bus.schema import DecodeFailure, decode
from bus.session import BusConfig, open_session
from bus.sim_client import SceneRefused, SimClient, SkillRefused
from bus.sim_messages import Observation, ResetRequest, Scene


def _print_observation(obs: Observation) -> None:
    held = next((o.entity for o in obs.objects if o.in_gripper), "nothing")
    print(f"robot {obs.robot}  step {obs.step}  holding {held}")
    print(f"{'entity':<9} {'name':<24} {'x':>7} {'y':>7} {'z':>6}  on")
    for o in obs.objects:
        x, y, z = o.position
        on = "gripper" if o.in_gripper else (f"<obj_{o.resting_on}>" if o.resting_on else "table")
        print(f"{o.entity:<9} {o.name:<24} {x:>7.3f} {y:>7.3f} {z:>6.3f}  {on}")


def _emit(message: msgspec.Struct, as_json: bool) -> None:
    if as_json:
        print(msgspec.json.encode(message).decode())
    elif isinstance(message, Observation):
        _print_observation(message)


def load_scene(path: str) -> Scene:
    try:
        raw = Path(path).read_bytes()
    except OSError as error:
        raise SystemExit(
            f"tabletalk sim: cannot read scene file {path!r}: {error.strerror}"
        ) from None
    try:
        return decode(raw, Scene)
    except DecodeFailure as error:
        raise SystemExit(f"tabletalk sim: {path}: {error}") from None


def main(config: BusConfig, robot: str, action: str, args) -> int:
    with open_session(config) as session:
        sim = SimClient(session, robot)
        try:
            if action == "reset":
                scene = load_scene(args.scene) if args.scene else None
                _emit(
                    sim.reset(ResetRequest(seed=args.seed, objects=args.objects, scene=scene)),
                    args.json,
                )
            elif action == "state":
                _emit(sim.state(), args.json)
            else:
                result = sim.skill(args.skill)
                if args.json:
                    print(msgspec.json.encode(result).decode())
                else:
                    print(f"{result.skill}: {'ok' if result.ok else 'failed: ' + result.reason}")
                return 0 if result.ok else 1
        except (RequestFailed, SceneRefused, SkillRefused) as error:
            print(f"tabletalk sim: {error}", file=sys.stderr)
            return 1
    return 0
