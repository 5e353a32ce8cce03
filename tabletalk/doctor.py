"""`tabletalk doctor`: which services are alive, what they run, how fast they answer.

Exit code 0 when every expected service is alive and answers, 1 when one is missing (named),
2 when the router itself cannot be reached.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import msgspec
import zenoh

from bus import keys
from bus.liveliness import LiveService, list_alive
from bus.messages import Ping, ServiceInfo
from bus.rpc import RequestFailed, request
from bus.session import BusConfig, RouterUnreachable, open_session
from bus.timeouts import INFO_TIMEOUT_S

RETRY_S = 0.5


class ServiceReport(msgspec.Struct):
    role: str
    id: str
    version: str
    pid: int
    rtt_ms: float | None
    details: dict[str, str]
    error: str


class DoctorReport(msgspec.Struct):
    router: str
    ok: bool
    services: list[ServiceReport]
    missing: list[str]
    error: str = ""  # set when the router itself cannot be reached


def _probe(session: zenoh.Session, service: LiveService, seq: int) -> ServiceReport:
    start = time.perf_counter()
    try:
        info = request(
            session,
            keys.info(service.role, service.id),
            Ping(seq=seq, sent_ns=time.time_ns()),
            ServiceInfo,
            service=f"{service.role}/{service.id}",
            timeout_s=INFO_TIMEOUT_S,
        )
    except RequestFailed as error:
        return ServiceReport(service.role, service.id, "?", 0, None, {}, str(error))
    rtt_ms = (time.perf_counter() - start) * 1000.0
    return ServiceReport(
        info.role, info.id, info.version, info.pid, round(rtt_ms, 3), info.details, ""
    )


def check(session: zenoh.Session, config: BusConfig, expected: list[str]) -> DoctorReport:
    services = [_probe(session, s, i) for i, s in enumerate(list_alive(session))]
    answering = {s.role for s in services if not s.error}
    missing = [role for role in expected if role not in answering]
    return DoctorReport(config.router, not missing, services, missing)


def _open_until(
    make_config: Callable[[], BusConfig], deadline: float
) -> tuple[zenoh.Session, BusConfig]:
    """Open a session, retrying until ``deadline`` (so `--wait` also covers a starting
    router). The configuration is made again for each try: `tabletalk up` writes the
    deployment's credentials as it starts, so a doctor started beside it finds them."""
    while True:
        config = make_config()
        try:
            return open_session(config), config
        except RouterUnreachable:
            if time.monotonic() >= deadline:
                raise
            time.sleep(RETRY_S)


def main(
    make_config: Callable[[], BusConfig], expected: list[str], wait_s: float = 0.0,
    as_json: bool = False,
) -> int:  # fmt: skip
    deadline = time.monotonic() + wait_s
    try:
        session, config = _open_until(make_config, deadline)
    except RouterUnreachable as error:
        message = str(error)
        if as_json:
            print(
                msgspec.json.encode(
                    DoctorReport(error.router, False, [], expected, message)
                ).decode()
            )
        else:
            print(f"doctor: {message}", file=sys.stderr)
        return 2
    with session:
        report = check(session, config, expected)
        while not report.ok and time.monotonic() < deadline:
            time.sleep(RETRY_S)
            report = check(session, config, expected)
    if as_json:
        print(msgspec.json.encode(report).decode())
    else:
        _print_table(report)
    return 0 if report.ok else 1


def _print_table(report: DoctorReport) -> None:
    print(f"router {report.router}")
    print(f"{'role':<10} {'id':<16} {'version':<10} {'pid':>7} {'rtt ms':>8}  notes")
    for s in report.services:
        rtt = f"{s.rtt_ms:.2f}" if s.rtt_ms is not None else "-"
        notes = s.error or " ".join(f"{k}={v}" for k, v in s.details.items())
        print(f"{s.role:<10} {s.id:<16} {s.version:<10} {s.pid:>7} {rtt:>8}  {notes}")
    for role in report.missing:
        print(f"MISSING: {role} is expected but not alive", file=sys.stderr)
    print("ok" if report.ok else f"not ok: missing {', '.join(report.missing)}")
