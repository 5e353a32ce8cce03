"""The `tabletalk` command line: argument parsing only; each subcommand calls a pure main()."""

from __future__ import annotations

import argparse
import logging
import os
import sys

from bus.session import MODES, BusConfig, RouterUnreachable, router_endpoint
from tabletalk import assistant_commands, profile_commands

LOG_FORMAT = "%(asctime)s %(levelname).1s %(name)s: %(message)s"


def _bus_config(args: argparse.Namespace, person: str | None = None) -> BusConfig:
    """The bus as the flags and environment say, with this deployment's credentials (as
    ``person`` where they have their own: bus.credentials)."""
    try:
        return BusConfig.from_env(router=args.router, mode=args.mode, person=person)
    except ValueError as error:
        raise SystemExit(f"tabletalk: {error}") from None


def cmd_router(args: argparse.Namespace) -> int:
    from bus import credentials, router

    folder = credentials.folder_from_env()
    if folder is not None:  # compose: the router makes the deployment's credentials
        credentials.ensure(folder, router_endpoint(args.router))
    try:
        config = _bus_config(args).for_router(args.listen, tuple(args.connect), tuple(args.peer))
    except ValueError as error:  # CredentialsError too
        raise SystemExit(f"tabletalk router: {error}") from None
    router.main(config)
    return 0


def cmd_up(args: argparse.Namespace) -> int:
    from bus import certs
    from tabletalk import services, supervisor

    router = router_endpoint(args.router)
    secured = certs.secured(router)
    if not args.plain_tcp and secured != router:
        print(f"tabletalk up: other hosts may reach {router}, so the bus speaks mutual TLS: "
              f"{secured} (--plain-tcp keeps tcp/)", file=sys.stderr)  # fmt: skip
        router = args.router = secured
    try:
        auth = supervisor.deployment_credentials(router, None if args.headless else args.user)
        if router.startswith("tls/") and not os.environ.get(certs.CERTS_ENV):
            local = certs.ensure_local(router=router)  # a CA and this machine's cert, once
            os.environ[certs.CERTS_ENV] = str(local.cert.parent)
    except ValueError as error:  # a bad person name, an unreadable credentials file
        print(f"tabletalk up: {error}", file=sys.stderr)
        return 2
    try:
        specs = services.graph(*_extra(args), robots=args.robots)
    except ValueError as error:
        print(f"tabletalk up: {error}", file=sys.stderr)
        return 2
    robots = services.robot_names(args.robots)
    robot = args.robot or robots[0]
    if robot not in robots:
        print(f"tabletalk up: bad robot {robot!r}: this graph has {', '.join(robots)}",
              file=sys.stderr)  # fmt: skip
        return 2
    config = _bus_config(args)  # now with the deployment's credentials
    if args.headless:
        return supervisor.main(config, specs, auth)
    from tabletalk import up_with_tui

    return up_with_tui.main(config, specs, args.user, robot, auth)


def cmd_certs(args: argparse.Namespace) -> int:
    """`tabletalk certs init` (the CA) and `certs issue NAME --host H … --out FOLDER`."""
    from pathlib import Path

    from bus import certs

    ca = Path(args.ca) if args.ca else certs.default_folder()
    try:
        if args.action == "init":
            made = certs.init(ca)
            print(f"{'made' if made else 'kept'} the deployment CA in {ca}")
            return 0
        if not args.name or not args.out:
            raise certs.CertsError("issue needs NAME and --out FOLDER")
        host = certs.issue(ca, args.name, args.host or [], Path(args.out))
    except ValueError as error:
        print(f"tabletalk certs: {error}", file=sys.stderr)
        return 1
    print(f"{args.name}: {host.cert} (key {host.key}, CA {host.ca}); on that host set "
          f"{certs.CERTS_ENV}={Path(args.out)} and use tls/ endpoints")  # fmt: skip
    return 0


def cmd_user(args: argparse.Namespace) -> int:
    """`tabletalk user add NAME`: the router admits the person after its next start."""
    from pathlib import Path

    from bus import credentials

    folder = credentials.folder_from_env() or credentials.default_folder()
    try:
        if args.action == "list":
            deployment = credentials.load(folder)
            if deployment is None:
                raise credentials.CredentialsError(f"no deployment in {folder}: run `tabletalk up`")
            print("\n".join(sorted(deployment.people)) or "(nobody yet)")
            return 0
        if not args.name:
            raise credentials.CredentialsError("user add needs a NAME")
        deployment, added = credentials.add_person(folder, args.name)
        if args.export:
            mine = credentials.Deployment(
                router=deployment.router, roles={},
                people={args.name: deployment.people[args.name]},
            )  # fmt: skip
            credentials.write(Path(args.export), mine)
    except ValueError as error:
        print(f"tabletalk user: {error}", file=sys.stderr)
        return 1
    said = "added" if added else "already had credentials"
    print(f"{args.name} {said} in {folder}; the router admits them from its next start "
          "(restart `tabletalk up`)")  # fmt: skip
    return 0


def cmd_tui(args: argparse.Namespace) -> int:
    from bus import keys
    from tui import app

    try:  # a bad name or robot is said here, not by a chat that can never send
        keys.assistant(args.user, "in")
        keys.sim(args.robot, "state")
    except ValueError as error:
        print(f"tabletalk tui: {error}", file=sys.stderr)
        return 2
    return app.main(_bus_config(args, person=args.user), args.user, args.robot)


def _extra(args: argparse.Namespace) -> tuple:
    """`up --rerun PATH.rrd` / `--rerun-spawn`: the recorder joins the graph."""
    from pathlib import Path

    from tabletalk import recorder, services

    if not args.rerun and not args.rerun_spawn:
        return ()
    try:  # checked here too, so a bad path is said once instead of restarted forever
        recorder.RecordConfig(Path(args.rerun) if args.rerun else None, args.rerun_spawn)
    except ValueError as error:
        raise SystemExit(f"tabletalk up: {error}") from None
    return services.recorder(args.rerun, args.rerun_spawn)


def cmd_record(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tabletalk import recorder

    try:
        config = recorder.RecordConfig(Path(args.rerun) if args.rerun else None, args.spawn)
    except ValueError as error:
        raise SystemExit(f"tabletalk record: {error}") from None
    recorder.main(_bus_config(args), config)
    return 0


def cmd_doctor(args: argparse.Namespace) -> int:
    from tabletalk import doctor, services

    expected = args.expect.split(",") if args.expect else services.expected_roles()
    return doctor.main(lambda: _bus_config(args), expected, wait_s=args.wait, as_json=args.json)


def cmd_bench_bus(args: argparse.Namespace) -> int:
    from bench import bus, harness

    if args.peer:
        bus.peer_main(_bus_config(args))
        return 0
    config = _bench_config(bus.BusBenchConfig, messages=args.messages, requests=args.requests)
    return harness.main(bus.run, bus.rows, config, args.json, bus.HEADERS)


def _bench_config(make, **fields):
    """A bench's config from its arguments; a bad value exits naming it."""
    try:
        return make(**fields)
    except ValueError as error:
        raise SystemExit(f"tabletalk bench: {error}") from None


def cmd_sim(args: argparse.Namespace) -> int:
    if args.action is None:
        from sim_host import service

        try:
            config = service.SimConfig(
                robot=args.robot, publish_hz=args.publish_hz, camera_hz=args.camera_hz,
                camera_size=args.camera_size, seed=args.seed, objects=args.objects,
            )  # fmt: skip
        except ValueError as error:
            raise SystemExit(f"tabletalk sim: {error}") from None
        service.main(_bus_config(args), config)
        return 0
    from tabletalk import sim_commands

    return sim_commands.main(_bus_config(args), args.robot, args.action, args)


def cmd_eval(args: argparse.Namespace) -> int:
    from tabletalk import eval_command
    from tasks.evaluate import EvalConfig

    try:
        templates, templates_sha256 = (
            eval_command.read_templates(args.templates) if args.templates else ({}, "")
        )
        config = EvalConfig(
            planner=args.planner, suite=args.suite, objects=args.objects,
            episodes=args.episodes, seed=args.seed, split=args.split, policy=args.policy,
            templates=templates,
        )  # fmt: skip
    except ValueError as error:
        raise SystemExit(f"tabletalk eval: {error}") from None
    return eval_command.main(
        _bus_config(args), config, args.workers, args.robot, args.json, args.failures,
        args.checkpoint, templates_sha256,
    )  # fmt: skip


def cmd_bench_sim(args: argparse.Namespace) -> int:
    from bench import harness, sim

    config = _bench_config(sim.SimBenchConfig, episodes=args.episodes)
    return harness.main(sim.run, sim.rows, config, args.json)


def cmd_train_understanding(args: argparse.Namespace) -> int:
    from agents.understanding import train

    train.main(train.config_from(args))
    return 0


def cmd_train_extraction(args: argparse.Namespace) -> int:
    from pathlib import Path

    from profiles import extraction_train

    flags = ("train", "epochs", "batch", "threads", "seed", "lr", "people_repeat")
    given = {k: getattr(args, k) for k in flags}
    given = {k: v for k, v in given.items() if v is not None}
    given |= {k: Path(getattr(args, k)) for k in ("out", "checkpoint") if getattr(args, k)}
    try:
        config = extraction_train.TrainConfig(**given)
    except ValueError as error:
        raise SystemExit(f"train-extraction: {error}") from None
    extraction_train.main(config)
    return 0


def cmd_bench_understanding(args: argparse.Namespace) -> int:
    from bench import harness, understanding

    config = _bench_config(
        understanding.UnderstandingBenchConfig, messages=args.messages, timed=args.timed
    )
    return harness.main(
        understanding.run, understanding.rows, config, args.json, understanding.HEADERS
    )


def cmd_bench_chaos(args: argparse.Namespace) -> int:
    from bench import chaos, harness

    config = _bench_config(
        chaos.ChaosConfig, minutes=args.minutes, users=args.users,
        kill_every_s=args.kill_every, calm_s=args.calm, seed=args.seed,
    )  # fmt: skip
    return harness.main(chaos.run, chaos.rows, config, args.json, ("chaos", "calm"))


def cmd_bench_fleet(args: argparse.Namespace) -> int:
    from bench import fleet, harness

    config = _bench_config(
        fleet.FleetBenchConfig, robots=args.robots, seconds=args.seconds, threads=args.threads,
        replicas=not args.no_replicas,
    )  # fmt: skip
    return harness.main(fleet.run, fleet.rows, config, args.json)


def cmd_bench_reliability(args: argparse.Namespace) -> int:
    from bench import harness, reliability

    config = _bench_config(
        reliability.ReliabilityConfig, episodes=args.episodes, seed=args.seed,
        household=args.household, verbose=args.verbose,
    )  # fmt: skip
    return harness.main(reliability.run, reliability.rows, config, args.json)


def cmd_model(args: argparse.Namespace) -> int:
    from pathlib import Path

    if args.action is not None:
        from tabletalk import model_commands

        return model_commands.main(_bus_config(args), args.robot, args.action, args)

    from model_host import service
    from model_host.planner import DEFAULT_CHECKPOINT

    try:
        config = service.ModelServiceConfig(
            checkpoint=Path(args.checkpoint or DEFAULT_CHECKPOINT),
            max_batch=args.max_batch or service.DEFAULT_MAX_BATCH, service_id=args.id,
            threads=args.threads,
        )  # fmt: skip
    except ValueError as error:
        raise SystemExit(f"tabletalk model: {error}") from None
    try:
        service.main(_bus_config(args), config)
    except FileNotFoundError as error:
        raise SystemExit(f"tabletalk model: {error} (train one with `tabletalk train`)") from None
    return 0


def cmd_bench_model(args: argparse.Namespace) -> int:
    from bench import harness, model

    config = _bench_config(
        model.ModelBenchConfig, checkpoint=args.checkpoint, requests=args.requests,
        clients=args.clients, max_batch=args.max_batch, threads=args.threads,
    )  # fmt: skip
    try:
        return harness.main(model.run, model.rows, config, args.json)
    except FileNotFoundError as error:
        raise SystemExit(f"tabletalk bench model: {error}") from None


def cmd_probe(args: argparse.Namespace) -> int:
    import msgspec

    from model_host.planner import DEFAULT_CHECKPOINT
    from model_host.probe import probe

    say = (lambda _: None) if args.json else (lambda line: print(line, file=sys.stderr))
    try:
        report = probe(str(args.checkpoint or DEFAULT_CHECKPOINT), args.episodes, args.objects,
                       args.seed, say)  # fmt: skip
    except (FileNotFoundError, ValueError) as error:
        print(f"tabletalk probe: {error}", file=sys.stderr)
        return 1
    if args.json:
        print(msgspec.json.encode(report).decode())
        return 0
    phi = report.phi_state
    print(f"phi_state ({phi.objects} objects): x R2 {phi.x_r2:.3f} (raw state {phi.raw_x_r2:.3f}), "
          f"y R2 {phi.y_r2:.3f} (raw {phi.raw_y_r2:.3f})")  # fmt: skip
    for family, p in report.families.items():
        print(f"{family} ({p.episodes} questions): model {p.model_accuracy:.3f}, most frequent "
              f"answer {p.most_frequent_answer_share:.3f}, majority {p.majority_baseline:.3f}; "
              f"last prompt state -> answer {p.hidden_to_answer_accuracy:.3f}, -> position R2 "
              f"{p.hidden_to_position_r2:.3f}")  # fmt: skip
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from model_host import train

    try:
        overrides = {"referrals": not args.no_referrals}
        if args.balance_tasks:
            overrides["sampling"] = "tasks"
        if args.position_shift is not None:
            overrides["position_shift"] = args.position_shift
        if args.steps is not None:
            overrides["steps"] = args.steps
        config = train.config_named(args.config, **overrides)
    except ValueError as error:
        raise SystemExit(f"tabletalk train: {error}") from None
    variant = "" if config.referrals else "-noref"
    out = Path(args.out or f"runs/{args.config}-{args.encoder}{variant}")
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    try:
        result = train.main(
            config, out, encoder=args.encoder, resume=args.resume,
            init=Path(args.init) if args.init else None, freeze_backbone=args.freeze_backbone,
            rerun_path=Path(args.rerun) if args.rerun else None,
        )  # fmt: skip
    except ValueError as error:
        raise SystemExit(f"tabletalk train: {error}") from None
    print(json.dumps(result))
    return 0


def _positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def _client_counts(text: str) -> tuple[int, ...]:
    try:
        counts = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected counts like 1,4,16, got {text!r}") from None
    if not counts or min(counts) <= 0:
        raise argparse.ArgumentTypeError(f"client counts must be positive, got {text!r}")
    return counts


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tabletalk", description="Chat with a tabletop robot that knows you."
    )
    parser.add_argument(
        "--router", help="Zenoh router endpoint (default: $TABLETALK_ROUTER or tcp/127.0.0.1:7447)"
    )
    parser.add_argument("--mode", choices=MODES[:2], help="Zenoh session mode (default: client)")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("router", help="run a Zenoh router in this process")
    p.add_argument("--listen", help="endpoint to listen on (default: the router endpoint)")
    p.add_argument(
        "--connect", action="append", default=[], metavar="ENDPOINT",
        help="another site's router to link to (repeatable; tls/HOST:PORT): see --peer",
    )  # fmt: skip
    p.add_argument(
        "--peer", action="append", default=[], metavar="NAME",
        help="another site's router, by the name its certificate was issued for (`tabletalk "
        "certs issue NAME`); only sims and model hosts cross between sites (repeatable)",
    )  # fmt: skip
    p.set_defaults(func=cmd_router)

    p = sub.add_parser("up", help="start and supervise the whole graph")
    p.add_argument("--headless", action="store_true", help="no TUI: services only")
    p.add_argument(
        "--rerun", metavar="PATH.rrd",
        help="also run the recorder: sim, model and assistant into one rerun recording",
    )  # fmt: skip
    p.add_argument(
        "--rerun-spawn", action="store_true",
        help="also run the recorder, streaming to a rerun viewer it starts (with --rerun: both)",
    )  # fmt: skip
    p.add_argument("--user", default="guest", help="who the app talks as (default: guest)")
    p.add_argument("--robot", help="which robot the app shows (default: sim, or r1 of a fleet)")
    p.add_argument(
        "--robots", type=int, default=1, metavar="N",
        help="a fleet: N sims r1 .. rN, one model host serving them all (default: 1, \"sim\")",
    )  # fmt: skip
    p.add_argument(
        "--plain-tcp", action="store_true",
        help="keep a tcp/ router endpoint that other hosts may reach as plain TCP (default: "
        "such an endpoint becomes tls/, mutual TLS with this deployment's certificates)",
    )  # fmt: skip
    p.set_defaults(func=cmd_up)

    p = sub.add_parser("certs", help="TLS certificates for a deployment across hosts")
    p.add_argument("action", choices=["init", "issue"], help="make the CA, or a host's cert")
    p.add_argument("name", nargs="?", help="the host's name (issue)")
    p.add_argument("--host", action="append", help="a name or IP the host is reached at (repeat)")
    p.add_argument("--out", help="the folder for that host: ca.pem, host.pem, host.key (issue)")
    p.add_argument("--ca", help="the CA's folder (default: the user data folder's certs/)")
    p.set_defaults(func=cmd_certs)

    p = sub.add_parser("user", help="a person's credentials for this deployment")
    p.add_argument("action", choices=["add", "list"], help="add a person, or list who can join")
    p.add_argument("name", nargs="?", help="the person (add)")
    p.add_argument(
        "--export", metavar="FOLDER",
        help="also write a credentials folder with only this person's (for their machine: "
        "TABLETALK_AUTH=FOLDER tabletalk ask --user NAME ...)",
    )  # fmt: skip
    p.set_defaults(func=cmd_user)

    p = sub.add_parser("tui", help="the chat app, attached to a running stack")
    p.add_argument("--user", default="guest", help="who you are (default: guest)")
    p.add_argument("--robot", default="sim", help="which robot (default: sim)")
    p.set_defaults(func=cmd_tui)

    p = sub.add_parser("record", help="record the running stack with rerun: a file and/or a viewer")
    p.add_argument("--rerun", metavar="PATH.rrd", help="write the recording to this .rrd file")
    p.add_argument("--spawn", action="store_true", help="start a rerun viewer and stream to it")
    p.set_defaults(func=cmd_record)

    p = sub.add_parser("doctor", help="list live services; non-zero exit if one is missing")
    p.add_argument("--json", action="store_true", help="machine-readable output (see README)")
    p.add_argument(
        "--wait", type=float, default=0.0, metavar="S", help="wait up to S seconds for all"
    )
    p.add_argument(
        "--expect", metavar="ROLES", help="comma-separated roles to expect (default: the graph)"
    )
    p.set_defaults(func=cmd_doctor)

    p = sub.add_parser("sim", help="run the MuJoCo simulator host, or talk to a running one")
    p.add_argument("--robot", default="sim", help="robot id (default: sim)")
    p.add_argument("--publish-hz", type=float, default=2.0, help="observation heartbeat rate")
    p.add_argument("--camera-hz", type=float, default=1.0, help="camera frame rate (0: off)")
    p.add_argument("--camera-size", type=int, default=128, help="camera frame size, pixels")
    p.add_argument("--seed", type=int, default=0, help="seed of the first scene")
    p.add_argument("--objects", type=_positive_int, default=5, help="objects in the first scene")
    p.set_defaults(func=cmd_sim, action=None)
    sim_sub = p.add_subparsers(dest="action", metavar="ACTION")
    q = sim_sub.add_parser("reset", help="new scene: seeded random, or --scene FILE.json")
    q.add_argument("--objects", type=_positive_int, default=5, help="objects in a random scene")
    q.add_argument("--seed", type=int, default=0, help="scene seed")
    q.add_argument("--scene", metavar="FILE", help="explicit scene JSON (see README)")
    q.add_argument("--json", action="store_true", help="print the observation as JSON")
    q = sim_sub.add_parser("state", help="print the current observation")
    q.add_argument("--json", action="store_true", help="JSON (shape in README)")
    q = sim_sub.add_parser("do", help='run one skill, e.g. "pick <obj_2>"')
    q.add_argument("skill", help='skill text, e.g. "place <obj_2> on <obj_4>"')
    q.add_argument("--json", action="store_true", help="print the SkillResult as JSON")

    p = sub.add_parser("eval", help="run benchmark episodes closed loop and print the table")
    p.add_argument("--planner", choices=["oracle", "random", "model"], default="oracle")
    p.add_argument("--checkpoint", help="model checkpoint folder (default: the shipped one)")
    p.add_argument(
        "--suite", default="all", help="tamp|langtable|mobile|tidy|constraints|assistant|all"
    )
    p.add_argument("--objects", default="3-5", help="3-5, 6 or 8 objects per scene")
    p.add_argument("--episodes", type=_positive_int, default=20, help="episodes per task and count")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--split", default="test", choices=["test", "train", "color", "paraphrase", "disturb"]
    )
    p.add_argument(
        "--policy", default="default", choices=["default", "strict"],
        help="the episode loop: default (the assistant's: re-plan after an unconfirmed done or "
        "3 failures in a row, up to 2 times; picks cross-checked by failure detection; live "
        "state before each step) or strict (one pass, the planner's done ends it)",
    )  # fmt: skip
    p.add_argument("--workers", type=_positive_int, default=2, help="private sim processes")
    p.add_argument("--robot", help="use this running sim instead of private ones")
    p.add_argument("--failures", action="store_true", help="also list the failed episodes")
    p.add_argument(
        "--templates", metavar="FILE.json",
        help='your own wording, {"family": ["template", ...]} with the family\'s slots '
        '(e.g. {"p1": ["Grab {e} for me."]}): only those families run, on the same episodes '
        "as the split's own wording",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="machine-readable output (see README)")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser(
        "probe", help="linear probes: where a checkpoint loses the spatial questions (q2, q3)"
    )
    p.add_argument("--checkpoint", help="model checkpoint folder (default: the shipped one)")
    p.add_argument("--episodes", type=_positive_int, default=400, help="test episodes per family")
    p.add_argument("--objects", type=_positive_int, default=4, help="objects per scene")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="the report as JSON (see README)")
    p.set_defaults(func=cmd_probe)

    p = sub.add_parser("train", help="generate oracle data and train the EmbodiedLM")
    p.add_argument(
        "--config", default="default",
        help="tiny (under a minute), small, default, default-l1x4 (l1 drawn 4x as often, the "
        "top/bottom embeddings parted once), default-assist (adds l2 placing at a point; with "
        "--init), default-text (the pretrained MiniLM text path; with --init), "
        "default-text-wide (the text path and half of every batch reworded with the wide "
        "templates), default-wide (the same rewording without the text path) or "
        "default-text-names (default-text-wide with each object's name read at its referral; "
        "with --init); "
        "model_host/train.py holds each as data",
    )  # fmt: skip
    p.add_argument("--encoder", choices=["state", "vit", "both"], default="state")
    p.add_argument("--resume", action="store_true", help="continue from the last checkpoint")
    p.add_argument(
        "--no-referrals",
        action="store_true",
        help='ablation: no "Obj j is <obj_j>" referrals; objects as a bare run',
    )
    p.add_argument("--steps", type=_positive_int, help="override the config's step count")
    p.add_argument("--init", metavar="DIR", help="start from this checkpoint's matching weights")
    p.add_argument("--balance-tasks", action="store_true",
                   help="sample every family equally often (default: every example)")  # fmt: skip
    p.add_argument("--position-shift", type=float, metavar="P",
                   help="share of rows trained at a random position offset")  # fmt: skip
    p.add_argument("--freeze-backbone", action="store_true",
                   help="train only the encoders (needs --init)")  # fmt: skip
    p.add_argument("--rerun", metavar="FILE.rrd", help="also record the loss curve for rerun")
    p.add_argument(
        "--threads", type=int, default=0, metavar="N",
        help="torch threads (default 0: one per core; 1 is much faster on a busy machine)",
    )  # fmt: skip
    p.add_argument("--out", help="run folder (default: runs/CONFIG-ENCODER)")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser(
        "train-understanding",
        help="train the understanding model's heads on generated utterances (agents/understanding)",
    )
    for name in ("train", "dev", "test", "epochs", "batch", "threads"):
        p.add_argument(f"--{name}", type=_positive_int, help="(default: TrainConfig's)")
    p.add_argument("--seed", type=int, help="torch and batch-order seed (default 0)")
    p.add_argument("--lr", type=float, help="peak learning rate")
    p.add_argument("--word-dropout", type=float, help="share of training words zeroed")
    p.add_argument("--dropout", type=float, help="the heads' dropout")
    p.add_argument(
        "--layers", help="encoder layers the heads read, e.g. 3,6 (default -1: the last)"
    )
    p.add_argument(
        "--tune-top", type=int,
        help="train a copy of the encoder's top N layers too (--layers must then be 6-N,6)",
    )  # fmt: skip
    p.add_argument("--top-lr", type=float, help="a tuned top's peak learning rate (default 1e-4)")
    p.add_argument(
        "--spell-training", type=int, choices=(0, 1),
        help="1: correct the training messages' typos too; 0 (default): train on them as typed",
    )  # fmt: skip
    p.add_argument(
        "--people-repeat", type=int,
        help="times each training writer's line (agents/understanding/data/people_train.jsonl) "
        "is trained on beside the generated ones (default 0: the templates alone)",
    )  # fmt: skip
    p.add_argument("--out", help="cache and log folder (default runs/understanding)")
    p.add_argument("--checkpoint", help="where the weights go (default: the shipped folder)")
    p.set_defaults(func=cmd_train_understanding)

    p = sub.add_parser(
        "train-extraction",
        help="train the learned preference extraction on generated statements (profiles)",
    )
    for name in ("train", "epochs", "batch", "threads"):
        p.add_argument(f"--{name}", type=_positive_int, help="(default: TrainConfig's)")
    p.add_argument("--seed", type=int, help="torch and batch-order seed (default 0)")
    p.add_argument("--lr", type=float, help="peak learning rate (default 2e-3)")
    p.add_argument(
        "--people-repeat", type=int,
        help="times each training writer's message (profiles/data/extraction_train.jsonl) is "
        "trained on beside the statements (default 0: statements alone)",
    )  # fmt: skip
    p.add_argument("--out", help="log folder (default runs/extraction)")
    p.add_argument("--checkpoint", help="where the weights go (default: the shipped folder)")
    p.set_defaults(func=cmd_train_extraction)

    p = sub.add_parser("model", help="run the model host: step, plan and answer over the bus")
    p.add_argument("--checkpoint", help="checkpoint folder (default: the shipped one)")
    p.add_argument(
        "--max-batch", type=_positive_int, metavar="N",
        help="most requests decoded together (default 16; 1 turns micro-batching off)",
    )  # fmt: skip
    p.add_argument("--id", help="service id on the bus (default: $TABLETALK_SERVICE_ID or random)")
    p.add_argument(
        "--threads", type=int, default=0, metavar="N",
        help="torch threads (default 0: one per core; 1 is steadier on a busy machine)",
    )  # fmt: skip
    p.set_defaults(func=cmd_model)
    model_sub = p.add_subparsers(dest="action", metavar="ACTION")
    for action, what in (
        ("step", 'the next step for an instruction, e.g. "Stack <obj_1> on <obj_2>."'),
        ("plan", "the whole plan for an instruction, open loop from the current scene"),
        ("ask", 'answer a question about the scene, e.g. "What colour is <obj_2>?"'),
    ):
        q = model_sub.add_parser(action, help=f"ask the running model host for {what}")
        q.add_argument("text", help="the instruction or question")
        q.add_argument("--robot", default="sim", help="whose current scene (default: sim)")
        q.add_argument("--json", action="store_true", help="print the reply message as JSON")
        if action != "ask":
            q.add_argument("--steps", nargs="*", metavar="STEP", help="steps already done")
        if action == "plan":
            q.add_argument("--max-steps", type=_positive_int, default=12)

    bench = sub.add_parser("bench", help="benchmarks, each against a baseline from the same run")
    bench_sub = bench.add_subparsers(dest="bench", required=True, metavar="BENCH")
    p = bench_sub.add_parser("bus", help="Zenoh pub/sub throughput and request/reply latency")
    p.add_argument("--json", action="store_true", help="machine-readable output (see README)")
    p.add_argument("--messages", type=_positive_int, default=20000, help="messages per size")
    p.add_argument("--requests", type=_positive_int, default=2000, help="round trips to time")
    p.add_argument("--peer", action="store_true", help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_bench_bus)
    p = bench_sub.add_parser("sim", help="physics, skills, rendering and oracle episodes")
    p.add_argument("--json", action="store_true", help="machine-readable output (see README)")
    p.add_argument("--episodes", type=_positive_int, default=40, help="oracle episodes to time")
    p.set_defaults(func=cmd_bench_sim)
    p = bench_sub.add_parser(
        "chaos", help="the stack under `up`, people chatting while services are killed -9"
    )
    p.add_argument("--json", action="store_true", help="machine-readable output (see README)")
    p.add_argument("--minutes", type=_positive_float, default=3.0, help="of chaos (default 3)")
    p.add_argument("--users", type=_positive_int, default=4, help="people chatting at once")
    p.add_argument("--kill-every", type=_positive_float, default=10.0, metavar="S",
                   help="seconds between kills (default 10)")  # fmt: skip
    p.add_argument("--calm", type=_positive_float, default=45.0, metavar="S",
                   help="the baseline: seconds of chat, nothing killed (default 45)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="which services are killed, in turn")
    p.set_defaults(func=cmd_bench_chaos)
    p = bench_sub.add_parser(
        "fleet", help="N robots on one model host, and two model hosts with one killed"
    )
    p.add_argument("--json", action="store_true", help="machine-readable output (see README)")
    p.add_argument(
        "--robots", type=_client_counts, default=(1, 4, 8), metavar="N,N,…",
        help="fleet sizes (default 1,4,8; one robot is always run, as the baseline)",
    )  # fmt: skip
    p.add_argument(
        "--seconds", type=_positive_float, default=60.0, metavar="S",
        help="each size runs episodes on every robot for S seconds (default 60)",
    )  # fmt: skip
    p.add_argument("--threads", type=int, default=0, metavar="N",
                   help="the model hosts' torch threads (default 0: torch's default)")  # fmt: skip
    p.add_argument("--no-replicas", action="store_true",
                   help="leave out the two-model-host run")  # fmt: skip
    p.set_defaults(func=cmd_bench_fleet)
    p = bench_sub.add_parser(
        "reliability", help="random feasible pick / place / stack / push, checked physically"
    )
    p.add_argument("--json", action="store_true", help="machine-readable output (see README)")
    p.add_argument("--episodes", type=_positive_int, default=200, help="random episodes")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    p.add_argument(
        "--household", action="store_true", help="mix in household objects and receptacles"
    )
    p.add_argument("--verbose", action="store_true", help="print each failure as it happens")
    p.set_defaults(func=cmd_bench_reliability)
    p = bench_sub.add_parser("model", help="step latency, decode rate, batched throughput")
    p.add_argument("--json", action="store_true", help="machine-readable output (see README)")
    p.add_argument("--checkpoint", help="checkpoint folder (default: the shipped one)")
    p.add_argument(
        "--requests", type=_positive_int, default=200,
        help="timed steps per scene size, and requests per client count over the bus",
    )  # fmt: skip
    p.add_argument(
        "--clients", type=_client_counts, default=(1, 4, 16), metavar="N,N,…",
        help="concurrent client counts (default 1,4,16)",
    )  # fmt: skip
    p.add_argument(
        "--max-batch", type=_positive_int, default=16, metavar="N",
        help="the batched service's --max-batch (default 16)",
    )  # fmt: skip
    p.add_argument(
        "--threads", type=int, default=0, metavar="N",
        help="torch threads here and in the services (default 0: torch's default)",
    )  # fmt: skip
    p.set_defaults(func=cmd_bench_model)
    p = bench_sub.add_parser(
        "understanding", help="the understanding model's accuracy and latency beside the rules"
    )
    p.add_argument("--json", action="store_true", help="machine-readable output (see README)")
    p.add_argument(
        "--messages", type=_positive_int, default=2000,
        help="generated messages of the held-out test template families to score",
    )  # fmt: skip
    p.add_argument("--timed", type=_positive_int, default=300, help="messages timed one at a time")
    p.set_defaults(func=cmd_bench_understanding)
    profile_commands.add_parsers(sub, bench_sub, _bus_config)
    assistant_commands.add_parsers(sub, bench_sub, _bus_config)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; no display needed
    os.environ.setdefault("HF_HUB_OFFLINE", "1")  # models load from site-packages only
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO, format=LOG_FORMAT, stream=sys.stderr
    )
    try:
        return args.func(args)
    except RouterUnreachable as error:
        print(f"tabletalk: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # the reader went away (`tabletalk sim state | head`): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
