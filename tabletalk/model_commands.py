"""`tabletalk model step|plan|ask`: one request to the running model host about the running
sim's current scene, printed for a person or --json (the reply message, as on the wire)."""

from __future__ import annotations

import sys

import msgspec

from bus.model_client import ModelClient
from bus.rpc import RequestFailed
from bus.session import BusConfig, open_session
from bus.sim_client import SimClient


def main(config: BusConfig, robot: str, action: str, args) -> int:
    with open_session(config) as session:
        model = ModelClient(session)
        try:
            obs = SimClient(session, robot).state()
            if action == "step":
                reply = model.step(args.text, obs, list(args.steps or []))
                text = reply.step
            elif action == "plan":
                reply = model.plan(args.text, obs, list(args.steps or []), args.max_steps)
                text = "\n".join(reply.steps) + f"\n({reply.end})"
            else:
                reply = model.answer_reply(args.text, obs)
                text = reply.answer
        except RequestFailed as error:
            print(f"tabletalk model: {error}", file=sys.stderr)
            return 1
    print(msgspec.json.encode(reply).decode() if args.json else text)
    return 0
