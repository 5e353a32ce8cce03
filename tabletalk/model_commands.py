"""`tabletalk model step|plan|ask`: one request to the running model host about the running
sim's current scene, printed for a person or --json (the reply message, as on the wire)."""

from __future__ import annotations

import sys

import msgspec

from bus import keys
from bus.model_messages import (
    AnswerReply,
    AnswerRequest,
    PlanReply,
    PlanRequest,
    StepReply,
    StepRequest,
)
from bus.rpc import RequestFailed, request
from bus.session import BusConfig, open_session
from tasks.sim_client import BusSimClient

MODEL_TIMEOUT_S = 30.0  # a plan is up to 64 decodes


def main(config: BusConfig, robot: str, action: str, args) -> int:
    with open_session(config) as session:
        try:
            obs = BusSimClient(session, robot).state()
            if action == "step":
                reply = request(
                    session, keys.model("step"),
                    StepRequest(args.text, obs, list(args.steps or [])), StepReply,
                    service="model", timeout_s=MODEL_TIMEOUT_S,
                )  # fmt: skip
                text = reply.step
            elif action == "plan":
                reply = request(
                    session, keys.model("plan"),
                    PlanRequest(args.text, obs, list(args.steps or []), args.max_steps),
                    PlanReply, service="model", timeout_s=MODEL_TIMEOUT_S,
                )  # fmt: skip
                text = "\n".join(reply.steps) + f"\n({reply.end})"
            else:
                reply = request(
                    session, keys.model("answer"), AnswerRequest(args.text, obs), AnswerReply,
                    service="model", timeout_s=MODEL_TIMEOUT_S,
                )  # fmt: skip
                text = reply.answer
        except RequestFailed as error:
            print(f"tabletalk model: {error}", file=sys.stderr)
            return 1
    print(msgspec.json.encode(reply).decode() if args.json else text)
    return 0
