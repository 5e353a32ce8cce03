"""`tabletalk profiles` (the service), `tabletalk profile …` and `tabletalk bench profiles`.

``profile show|export|forget|import|apply|retrieve`` talk to the running service over the
bus, or, with ``--db PATH``, open that database directly (no service needed). ``profile
infer`` is always offline: it loads the text model once and answers every scenario on stdin.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import msgspec

from bus import keys
from bus.profile_messages import (
    ApplyReply,
    ApplyRequest,
    Counts,
    ExportRequest,
    ForgetRequest,
    GetRequest,
    ImportRequest,
    ProfileExport,
    ProfileView,
    RetrieveReply,
    RetrieveRequest,
    Scenario,
    SceneItem,
    decode_export,
)
from bus.profiles_client import ProfilesClient
from bus.rpc import RequestFailed
from bus.schema import DecodeFailure
from bus.session import BusConfig, open_session

ConfigFn = Callable[..., BusConfig]  # (args, person=None) -> the bus with credentials


def add_parsers(sub, bench_sub, bus_config: ConfigFn) -> None:
    """Register the subcommands on the top-level and the `bench` subparsers."""
    p = sub.add_parser("profiles", help="run the profiles service (SQLite store + engine)")
    p.add_argument("--db", help="database file (default: the platform's user data folder)")
    p.set_defaults(func=lambda args: cmd_service(args, bus_config))

    p = sub.add_parser("profile", help="show, export, forget or import a user's profile; infer")
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    for name, help_text in (
        ("show", "the active preferences (--history: all of them)"),
        ("export", "the whole profile as JSON"),
        ("forget", "erase the user: preferences, examples, history and messages"),
        ("import", "load a profile exported as JSON (from FILE or stdin)"),
        ("apply", "tell the profile something, e.g. 'red stuff goes top left'"),
        ("retrieve", "the preferences that apply to an instruction"),
    ):
        q = actions.add_parser(name, help=help_text)
        q.add_argument("--user", required=True, help="whose profile")
        q.add_argument("--db", help="open this database directly instead of asking the service")
        q.add_argument("--json", action="store_true", help="machine-readable output")
        if name == "show":
            q.add_argument("--history", action="store_true", help="superseded and removed too")
        if name == "import":
            q.add_argument("file", nargs="?", help="export JSON (default: stdin)")
            q.add_argument("--replace", action="store_true", help="erase the profile first")
        if name in ("apply", "retrieve"):
            q.add_argument("text", help="the message or the instruction")
        if name == "retrieve":
            q.add_argument("--scene", default="", help="comma-separated object names")
        q.set_defaults(func=lambda args: cmd_profile(args, bus_config))
    q = actions.add_parser(
        "infer", help="tidy from examples: scenario JSON (or a list of them) on stdin, offline"
    )
    q.add_argument("--json", action="store_true", help="JSON answers (the default output)")
    q.add_argument("--explain", action="store_true", help="also print the rule used, on stderr")
    q.set_defaults(func=cmd_infer)

    p = bench_sub.add_parser("profiles", help="retrieval, extraction and inference figures")
    p.add_argument("--json", action="store_true", help="machine-readable output (see README)")
    p.add_argument("--scenarios", type=int, default=200, help="synthetic test scenarios")
    p.add_argument("--queries", type=int, default=200, help="retrievals per size to time")
    p.add_argument(
        "--sizes", default="10,1000,100000", help="preference counts to time retrieval at"
    )
    p.set_defaults(func=cmd_bench)


def cmd_service(args: argparse.Namespace, bus_config: ConfigFn) -> int:
    from profiles import service

    try:
        config = service.ProfilesConfig.default(args.db)
    except ValueError as error:
        raise SystemExit(f"tabletalk profiles: {error}") from None
    service.main(bus_config(args), config)
    return 0


def _fail(message: str) -> int:
    print(f"tabletalk profile: {message}", file=sys.stderr)
    return 1


def _print(message: msgspec.Struct) -> None:
    print(msgspec.json.encode(message).decode())


def _read_export(path: str | None) -> ProfileExport:
    raw = Path(path).read_bytes() if path else sys.stdin.buffer.read()
    return decode_export(raw)  # an older format's values are typed on the way in


def cmd_profile(args: argparse.Namespace, bus_config: ConfigFn) -> int:
    try:
        keys.profiles(args.user, "get")
    except ValueError as error:
        return _fail(str(error))
    try:
        reply = _local(args) if args.db else _remote(args, bus_config(args))
    except (RequestFailed, DecodeFailure, ValueError, OSError) as error:
        return _fail(str(error))
    if args.json or args.action in ("export",):
        _print(reply)
    else:
        _print_human(args.action, reply)
    return 0


def _request_for(args: argparse.Namespace):
    if args.action == "show":
        return "get", GetRequest(history=args.history), ProfileView
    if args.action == "export":
        return "export", ExportRequest(), ProfileExport
    if args.action == "forget":
        return "forget", ForgetRequest(), Counts
    if args.action == "import":
        return (
            "import",
            ImportRequest(profile=_read_export(args.file), replace=args.replace),
            Counts,
        )
    if args.action == "apply":
        return "apply", ApplyRequest(text=args.text), ApplyReply
    scene = [SceneItem(name=n.strip()) for n in args.scene.split(",") if n.strip()]
    return "retrieve", RetrieveRequest(instruction=args.text, scene=scene), RetrieveReply


def _remote(args: argparse.Namespace, config: BusConfig):
    _operation, message, reply_type = _request_for(args)
    with open_session(config) as session:
        return ProfilesClient(session, args.user).send(message, reply_type)


READS = ("get", "export", "forget", "retrieve")  # need the database to exist already


def _check_local_db(path: Path, operation: str) -> None:
    """A database named on the command line is never made up: what reads needs the file,
    what writes needs its folder (a typo must not create folders and an empty profile)."""
    if operation in READS and not path.is_file():
        raise ValueError(f"no profile database at {path}")
    if not path.parent.is_dir():
        raise ValueError(f"no folder {path.parent} for the profile database {path.name}")


def _local(args: argparse.Namespace):
    operation, message, _ = _request_for(args)
    _check_local_db(Path(args.db), operation)
    if operation in ("apply", "retrieve"):
        from language.encoder import TextModel
        from profiles.engine import ProfileEngine

        engine = ProfileEngine(args.db, TextModel())
        try:
            return getattr(engine, operation)(args.user, message)
        finally:
            engine.close()
    from profiles.retrieval import preference_terms
    from profiles.store import ProfileStore

    with ProfileStore(args.db, terms=preference_terms) as store:
        if operation == "get":
            return ProfileView(
                user=args.user,
                preferences=store.preferences(args.user, history=message.history),
                examples=store.examples(args.user),
            )
        if operation == "export":
            return store.export(args.user)
        if operation == "forget":
            return Counts(user=args.user, rows=store.forget(args.user))
        written = store.import_profile(args.user, message.profile, replace=message.replace)
        return Counts(user=args.user, rows={"preferences": written})


def _print_human(action: str, reply) -> None:
    if isinstance(reply, ProfileView):
        print(f"{reply.user}: {len(reply.preferences)} preferences, {len(reply.examples)} examples")
        for p in reply.preferences:
            state = "active" if p.valid_to is None else "closed"
            print(f"  #{p.id:<5} {p.kind:<12} {state:<6} {p.key:<40} {p.words!r} ({p.source})")
    elif isinstance(reply, Counts):
        rows = ", ".join(f"{k} {v}" for k, v in reply.rows.items())
        print(f"{action} {reply.user}: {rows}")
    elif isinstance(reply, ApplyReply):
        if not reply.operations:
            print("no preference in that message")
        for op in reply.operations:
            print(f"{op.op} {op.kind} {op.key} {msgspec.json.encode(op.value).decode()}")
    elif isinstance(reply, RetrieveReply):
        for item in reply.items:
            p = item.preference
            print(
                f"{item.score:6.2f}  #{p.id} {p.kind:<12} {p.words!r}  ({'; '.join(item.reasons)})"
            )
    else:
        _print(reply)


def cmd_infer(args: argparse.Namespace) -> int:
    raw = sys.stdin.buffer.read()
    try:
        document = msgspec.json.decode(raw)
    except msgspec.DecodeError as error:
        return _fail(f"stdin is not JSON: {error}")
    many = isinstance(document, list)
    try:
        scenarios = msgspec.convert(document if many else [document], list[Scenario], str_keys=True)
    except msgspec.ValidationError as error:
        return _fail(f"bad scenario: {error}")
    from language.encoder import TextModel
    from profiles.inference import TidyInference

    inference = TidyInference(TextModel())
    answers = []
    for i, scenario in enumerate(scenarios):
        try:
            placements, rule = inference.place(scenario)
        except ValueError as error:
            return _fail(f"scenario {i}: {error}")
        if args.explain:
            print(f"scenario {i}: rule {rule}", file=sys.stderr)
        answers.append({"placements": placements})
    print(msgspec.json.encode(answers if many else answers[0]).decode())
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from bench import harness, profiles

    try:
        sizes = tuple(int(s) for s in args.sizes.split(",") if s.strip())
    except ValueError:
        return _fail(f"bad --sizes {args.sizes!r}: comma-separated integers")
    try:
        config = profiles.ProfilesBenchConfig(sizes, args.queries, args.scenarios)
    except ValueError as error:
        return _fail(f"bench profiles: {error}")
    return harness.main(profiles.run, profiles.rows, config, args.json)
