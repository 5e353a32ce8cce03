"""`tabletalk assistant` (the service), `tabletalk ask` (one turn) and `tabletalk bench e2e`."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

import msgspec

from bus.assistant_messages import DEFAULT_ROBOT, AssistantEvent
from bus.chat import DEFAULT_TURN_TIMEOUT_S, AssistantUnavailable, ChatClient
from bus.session import BusConfig, open_session

ConfigFn = Callable[..., BusConfig]  # (args, person=None) -> the bus with credentials


def add_parsers(sub, bench_sub, bus_config: ConfigFn) -> None:
    p = sub.add_parser("assistant", help="run the assistant: dialogue, personalisation, execution")
    p.set_defaults(func=lambda args: cmd_service(args, bus_config))

    p = sub.add_parser("ask", help="one turn with the running assistant; waits until it is done")
    p.add_argument("message", help='what you say, e.g. "put the red block on the blue one"')
    p.add_argument("--user", required=True, help="who is talking (their profile is used)")
    p.add_argument("--robot", default=DEFAULT_ROBOT, help=f"which robot (default: {DEFAULT_ROBOT})")
    p.add_argument(
        "--json",
        action="store_true",
        help="print the turn summary as JSON (see README); progress goes to stderr",
    )
    p.add_argument(
        "--timeout",
        type=_seconds,
        default=DEFAULT_TURN_TIMEOUT_S,
        metavar="S",
        help=f"give up after S seconds (default {DEFAULT_TURN_TIMEOUT_S:g})",
    )
    p.set_defaults(func=lambda args: cmd_ask(args, bus_config))

    p = bench_sub.add_parser("e2e", help="message → first skill latency, episode times, success")
    p.add_argument("--json", action="store_true", help="machine-readable output (see README)")
    p.add_argument("--conversations", type=int, default=50, help="scripted conversations (≥ 1)")
    p.add_argument("--threads", type=int, default=1, help="torch threads in the model host")
    p.set_defaults(func=cmd_bench)


def _seconds(text: str) -> float:
    """A timeout: a number of seconds above 0 (0 used to give up at once, the turn running on)."""
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be more than 0 seconds, got {text}")
    return value


def cmd_service(args: argparse.Namespace, bus_config: ConfigFn) -> int:
    from agents import service

    service.main(bus_config(args), service.AssistantConfig())
    return 0


def _progress_line(event: AssistantEvent) -> str | None:
    if event.kind == "reply":
        return event.text
    if event.kind == "step_started":
        return f"  → {event.step}"
    if event.kind == "step_finished":
        return f"  {'✓' if event.ok else '✗'} {event.step}{'' if event.ok else ': ' + event.reason}"
    if event.kind in ("instruction", "status", "error"):
        return f"  [{event.kind}] {event.text}"
    return None


def cmd_ask(args: argparse.Namespace, bus_config: ConfigFn) -> int:
    out = sys.stderr if args.json else sys.stdout

    def show(event: AssistantEvent) -> None:
        line = _progress_line(event)
        if line is not None and (args.json or event.kind != "reply"):
            print(line, file=out, flush=True)

    try:
        with (
            open_session(bus_config(args, person=args.user)) as session,
            ChatClient(session, args.user, args.robot) as chat,
        ):
            if not chat.assistant_alive():
                print(
                    "tabletalk ask: no assistant is running (start the stack with "
                    "`tabletalk up`, or `tabletalk assistant`)",
                    file=sys.stderr,
                )
                return 1
            summary = chat.ask(args.message, args.timeout, show)
    except (AssistantUnavailable, ValueError) as error:
        print(f"tabletalk ask: {error}", file=sys.stderr)
        return 1
    if args.json:
        print(msgspec.json.encode(summary).decode())
    else:
        print(summary.reply)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from bench import e2e, harness

    try:
        config = e2e.E2EBenchConfig(max(1, args.conversations), args.threads)
    except ValueError as error:
        raise SystemExit(f"tabletalk bench e2e: {error}") from None
    return harness.main(e2e.run, e2e.rows, config, args.json)
