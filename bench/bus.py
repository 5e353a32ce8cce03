"""`tabletalk bench bus`: pub/sub throughput and request/reply latency between two processes
through a router, each next to an in-process baseline (the same payloads through a
``queue.Queue`` between two threads) measured in the same run.

`tabletalk bench bus` runs it in a private graph (its own router on a free loopback port and
a peer process), so it needs no running stack and disturbs none.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from dataclasses import dataclass

import msgspec
import zenoh

from bench.harness import Progress, Row, percentiles, ratio
from bus import keys
from bus.liveliness import LiveService
from bus.messages import Ping
from bus.node import ServiceNode
from bus.rpc import RequestFailed, request, serve
from bus.schema import Message
from bus.session import BusConfig
from tabletalk.local_graph import LocalGraph

PAYLOAD_SIZES = (64, 64 * 1024)
LARGE_PAYLOAD = 1024  # payloads above this many bytes are sent a tenth as often
MIN_LARGE_MESSAGES = 100
PEER_COMMAND = ["bench", "bus", "--peer"]  # the `tabletalk` arguments that start the peer
PEER_READY_TIMEOUT_S = 20.0
RESULT_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class BusBenchConfig:
    messages: int = 20000  # per payload size
    requests: int = 2000  # round trips to time

    def __post_init__(self) -> None:
        for name in ("messages", "requests"):
            if getattr(self, name) < 1:
                raise ValueError(f"bad {name} {getattr(self, name)}: must be at least 1")


class BenchStart(Message):
    SCHEMA = "tt.BenchStart"
    expected: int


class BenchCount(Message):
    SCHEMA = "tt.BenchCount"
    received: int
    first_ns: int
    last_ns: int


class Throughput(msgspec.Struct):
    messages_per_s: float
    baseline_messages_per_s: float
    ratio: float
    messages: int
    received: int


class Latency(msgspec.Struct):
    p50_ms: float
    p99_ms: float
    baseline_p50_ms: float
    baseline_p99_ms: float
    ratio_p50: float
    requests: int


class BusBench(msgspec.Struct):
    pubsub: dict[str, Throughput]  # payload bytes -> figures
    request_reply: Latency


@dataclass
class _Counter:
    expected: int = 0
    received: int = 0
    first_ns: int = 0
    last_ns: int = 0


def peer_main(config: BusConfig) -> None:
    """The far side: count data samples, answer control and echo requests."""
    counter = _Counter()
    lock = threading.Lock()

    def on_data(_sample: zenoh.Sample) -> None:  # cheap: no blocking, no Zenoh calls
        now = time.monotonic_ns()
        with lock:
            if counter.received == 0:
                counter.first_ns = now
            counter.received += 1
            counter.last_ns = now

    def start(message: BenchStart) -> BenchCount:
        with lock:
            counter.expected, counter.received = message.expected, 0
        return BenchCount(received=0, first_ns=0, last_ns=0)

    def count(_: Ping) -> BenchCount:
        with lock:
            return BenchCount(
                received=counter.received, first_ns=counter.first_ns, last_ns=counter.last_ns
            )

    with ServiceNode("benchpeer", config, service_id="bench") as node:
        session = node.session
        with (
            session.declare_subscriber(keys.bench("data"), on_data),
            serve(session, keys.bench("start"), BenchStart, start, service="benchpeer"),
            serve(session, keys.bench("count"), Ping, count, service="benchpeer"),
            serve(session, keys.bench("echo"), Ping, lambda p: p, service="benchpeer"),
        ):
            node.wait()


def _queue_throughput(payload: bytes, n: int) -> float:
    channel: queue.Queue[bytes] = queue.Queue(maxsize=1024)

    def consume() -> None:
        for _ in range(n):
            channel.get()

    consumer = threading.Thread(target=consume)
    start = time.perf_counter()
    consumer.start()
    for _ in range(n):
        channel.put(payload)
    consumer.join()
    return n / (time.perf_counter() - start)


def _queue_round_trips(n: int) -> list[float]:
    requests: queue.Queue[bytes] = queue.Queue()
    replies: queue.Queue[bytes] = queue.Queue()

    def echo() -> None:
        for _ in range(n):
            replies.put(requests.get())

    threading.Thread(target=echo, daemon=True).start()
    payload = msgspec.json.encode(Ping(seq=0))
    samples = []
    for _ in range(n):
        start = time.perf_counter()
        requests.put(payload)
        replies.get()
        samples.append((time.perf_counter() - start) * 1000.0)
    return samples


def _bus_throughput(session: zenoh.Session, payload: bytes, n: int) -> tuple[float, int]:
    request(session, keys.bench("start"), BenchStart(expected=n), BenchCount, service="benchpeer")
    publisher = session.declare_publisher(
        keys.bench("data"),
        congestion_control=zenoh.CongestionControl.BLOCK,
        reliability=zenoh.Reliability.RELIABLE,
    )
    start_ns = time.monotonic_ns()
    for _ in range(n):
        publisher.put(payload)
    deadline = time.monotonic() + RESULT_TIMEOUT_S
    result = BenchCount(received=0, first_ns=0, last_ns=0)
    while time.monotonic() < deadline:
        result = request(session, keys.bench("count"), Ping(seq=0), BenchCount, service="benchpeer")
        if result.received >= n:
            break
        time.sleep(0.02)
    publisher.undeclare()
    elapsed_s = max(result.last_ns - start_ns, 1) / 1e9
    return result.received / elapsed_s, result.received


def run(config: BusBenchConfig, progress: Progress) -> BusBench:
    """In a private graph: its own router on a free loopback port and the peer process."""
    with LocalGraph([PEER_COMMAND], [LiveService("benchpeer", "bench")]) as graph:
        return measure(graph.session, config, progress)


def measure(session: zenoh.Session, config: BusBenchConfig, progress: Progress) -> BusBench:
    """Measure against the bench peer (`tabletalk bench bus --peer`) reachable on ``session``."""
    _wait_peer(session)
    pubsub = {}
    for size in PAYLOAD_SIZES:
        payload = os.urandom(size)
        n = config.messages
        if size > LARGE_PAYLOAD:
            n = max(n // 10, MIN_LARGE_MESSAGES)
        progress(f"pub/sub {size} B x {n} ...")
        rate, received = _bus_throughput(session, payload, n)
        baseline = _queue_throughput(payload, n)
        pubsub[str(size)] = Throughput(rate, baseline, ratio(rate, baseline), n, received)
    progress(f"request/reply x {config.requests} ...")
    samples = []
    for seq in range(config.requests):
        start = time.perf_counter()
        request(session, keys.bench("echo"), Ping(seq=seq), Ping, service="benchpeer")
        samples.append((time.perf_counter() - start) * 1000.0)
    p50, p99 = percentiles(samples, 0.5, 0.99)
    b50, b99 = percentiles(_queue_round_trips(config.requests), 0.5, 0.99)
    return BusBench(pubsub, Latency(p50, p99, b50, b99, ratio(p50, b50), config.requests))


def _wait_peer(session: zenoh.Session) -> None:
    deadline = time.monotonic() + PEER_READY_TIMEOUT_S
    while True:
        try:
            request(session, keys.bench("echo"), Ping(seq=-1), Ping, timeout_s=1.0)
            return
        except RequestFailed:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


HEADERS = ("bus", "queue.Queue")


def rows(result: BusBench) -> list[Row]:
    out = [
        Row(f"pub/sub msgs/s @ {size} B", t.messages_per_s, t.baseline_messages_per_s, t.ratio,
            digits=0)
        for size, t in result.pubsub.items()
    ]  # fmt: skip
    r = result.request_reply
    out.append(Row("req/reply p50 ms", r.p50_ms, r.baseline_p50_ms, r.ratio_p50, digits=4))
    out.append(Row("req/reply p99 ms", r.p99_ms, r.baseline_p99_ms, digits=4))
    return out
