"""The bus contract over a real router and real service processes."""

from __future__ import annotations

import signal
import sys
import time

import pytest
import zenoh

from bench.bus import BenchCount, BenchStart
from bus import keys
from bus.liveliness import LiveService, list_alive, watch_alive
from bus.messages import ErrorReply, Ping, ServiceInfo
from bus.rpc import STALL_ENV, STALL_EXIT_CODE, ServiceError, ServiceUnavailable, request
from bus.schema import decode
from bus.session import BusConfig, open_session
from tests.conftest import REPO, wait_listening, wait_until

LIVELINESS_GONE_S = 2.0


def _wait_role(session: zenoh.Session, role: str, timeout_s: float) -> LiveService:
    found: list[LiveService] = []

    def alive() -> bool:
        found[:] = [s for s in list_alive(session) if s.role == role]
        return bool(found)

    wait_until(alive, timeout_s)
    return found[0]


def _router_id(session: zenoh.Session) -> str:
    return _wait_role(session, "router", 10).id


def _start_peer(procs, session) -> LiveService:
    procs.tabletalk("bench", "bus", "--peer")
    return _wait_role(session, "benchpeer", 20)


def test_put_subscribe_round_trip_across_processes(procs, session):
    _start_peer(procs, session)
    request(session, keys.bench("start"), BenchStart(expected=50), BenchCount, service="peer")
    for i in range(50):
        session.put(keys.bench("data"), f"message {i}".encode())

    def count() -> int:
        return request(session, keys.bench("count"), Ping(seq=0), BenchCount).received

    wait_until(lambda: count() == 50, 10)


def test_request_reply_across_processes(procs, session):
    _start_peer(procs, session)
    assert request(session, keys.bench("echo"), Ping(seq=41), Ping, service="peer").seq == 41


def test_request_with_no_queryable_names_the_service(session):
    with pytest.raises(ServiceUnavailable) as caught:
        request(session, keys.model("step"), Ping(seq=1), Ping, service="model", timeout_s=1.0)
    assert "model is not running: nothing answers on tt/model/step" in str(caught.value)
    assert caught.value.service == "model"


def test_request_to_a_slow_queryable_times_out(procs, session):
    procs.start([sys.executable, str(REPO / "tests" / "slow_service.py"), "3"])
    wait_until(lambda: LiveService("slow", "t") in list_alive(session), 20)
    with pytest.raises(ServiceUnavailable) as caught:
        request(session, keys.bench("slow"), Ping(seq=1), Ping, service="slow", timeout_s=0.5)
    assert "slow did not answer" in str(caught.value) and "within 0.5 s" in str(caught.value)


def test_a_stalled_handler_ends_its_process_so_liveliness_tells_the_truth(procs, session):
    """Issue 15's probe froze the sim's worker while its liveliness token stayed up, so the
    supervisor never restarted it: a handler busy past TABLETALK_STALL_S exits instead."""
    slow = procs.start([sys.executable, str(REPO / "tests" / "slow_service.py"), "30"],
                       env={STALL_ENV: "2"})  # fmt: skip
    wait_until(lambda: LiveService("slow", "t") in list_alive(session), 20)
    with pytest.raises(ServiceUnavailable):
        request(session, keys.bench("slow"), Ping(seq=1), Ping, service="slow", timeout_s=1.0)
    assert slow.wait(timeout=20) == STALL_EXIT_CODE
    assert "stalled; exiting to be restarted" in slow.stdout.read().decode()
    wait_until(lambda: LiveService("slow", "t") not in list_alive(session), 10)


def test_malformed_payload_gets_an_error_reply_and_the_service_keeps_serving(router, session):
    key = keys.info("router", _router_id(session))
    replies = list(session.get(key, payload=b'{"seq": "x"}', timeout=5.0))
    assert len(replies) == 1 and replies[0].err is not None
    error = decode(replies[0].err.payload.to_bytes(), ErrorReply)
    assert error.field == "$.seq"
    assert error.value == "'x'"
    assert error.service.startswith("router/")

    garbage = list(session.get(key, payload=b"\xff\xfe not json", timeout=5.0))
    assert "not valid JSON" in decode(garbage[0].err.payload.to_bytes(), ErrorReply).error

    info = request(session, key, Ping(seq=9), ServiceInfo, service="router")
    assert info.seq == 9 and info.role == "router"


def test_wrong_schema_raises_service_error_naming_it(router, session):
    key = keys.info("router", _router_id(session))
    with pytest.raises(ServiceError) as caught:
        request(session, key, BenchStart(expected=1), ServiceInfo, service="router")
    assert "router refused the request" in str(caught.value)
    assert "expected schema tt.Ping/1, got tt.BenchStart/1" in str(caught.value)


def test_liveliness_token_disappears_after_kill_9(procs, session):
    peer = _start_peer(procs, session)
    process = procs.started[-1]
    process.send_signal(signal.SIGKILL)
    killed_at = time.monotonic()
    wait_until(lambda: peer not in list_alive(session, timeout_s=0.5), LIVELINESS_GONE_S)
    print(f"token gone {time.monotonic() - killed_at:.3f} s after kill -9")


def test_watch_reports_services_coming_and_going(procs, session):
    events: list[tuple[LiveService, bool]] = []
    with watch_alive(session, lambda service, alive: events.append((service, alive))):
        wait_until(lambda: any(s.role == "router" and up for s, up in events), 10)
        peer = _start_peer(procs, session)
        wait_until(lambda: (peer, True) in events, 10)
        procs.started[-1].terminate()
        wait_until(lambda: (peer, False) in events, 10)


def test_a_service_survives_a_router_restart(procs, endpoint):
    port = int(endpoint.rsplit(":", 1)[1])
    first = procs.tabletalk("router")
    wait_listening(port)
    procs.tabletalk("bench", "bus", "--peer")
    with open_session(BusConfig(router=endpoint)) as s:
        wait_until(lambda: any(x.role == "benchpeer" for x in list_alive(s)), 20)
    first.send_signal(signal.SIGKILL)
    first.wait(timeout=5)
    procs.tabletalk("router")
    wait_listening(port)
    with open_session(BusConfig(router=endpoint)) as s:
        wait_until(lambda: any(x.role == "benchpeer" for x in list_alive(s)), 20)
        assert request(s, keys.bench("echo"), Ping(seq=5), Ping, timeout_s=2.0).seq == 5
