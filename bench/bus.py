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

from bus import keys
from bus.messages import Ping
from bus.node import ServiceNode
from bus.rpc import RequestFailed, request, serve
from bus.schema import Message
from bus.session import BusConfig

PAYLOAD_SIZES = (64, 64 * 1024)
PEER_READY_TIMEOUT_S = 20.0
RESULT_TIMEOUT_S = 60.0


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


def _percentile(samples: list[float], q: float) -> float:
    ordered = sorted(samples)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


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


def run(session: zenoh.Session, messages: int, requests_n: int, progress=print) -> BusBench:
    """Measure against the bench peer (`tabletalk bench bus --peer`) reachable on ``session``."""
    _wait_peer(session)
    pubsub = {}
    for size in PAYLOAD_SIZES:
        payload = os.urandom(size)
        n = messages if size <= 1024 else max(messages // 10, 100)
        progress(f"pub/sub {size} B x {n} ...")
        rate, received = _bus_throughput(session, payload, n)
        baseline = _queue_throughput(payload, n)
        pubsub[str(size)] = Throughput(rate, baseline, rate / baseline, n, received)
    progress(f"request/reply x {requests_n} ...")
    samples = []
    for seq in range(requests_n):
        start = time.perf_counter()
        request(session, keys.bench("echo"), Ping(seq=seq), Ping, service="benchpeer")
        samples.append((time.perf_counter() - start) * 1000.0)
    baseline = _queue_round_trips(requests_n)
    p50, b50 = _percentile(samples, 0.5), _percentile(baseline, 0.5)
    latency = Latency(
        p50, _percentile(samples, 0.99), b50, _percentile(baseline, 0.99), p50 / b50, requests_n
    )
    return BusBench(pubsub, latency)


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


def format_table(result: BusBench) -> str:
    lines = [f"{'figure':<28} {'bus':>14} {'queue.Queue':>14} {'bus/queue':>10}"]
    for size, t in result.pubsub.items():
        lines.append(
            f"{'pub/sub msgs/s @ ' + size + ' B':<28} {t.messages_per_s:>14,.0f} "
            f"{t.baseline_messages_per_s:>14,.0f} {t.ratio:>10.4f}"
        )
    r = result.request_reply
    p50 = f"{r.p50_ms:>14.3f} {r.baseline_p50_ms:>14.4f} {r.ratio_p50:>10.1f}"
    lines.append(f"{'req/reply p50 ms':<28} {p50}")
    lines.append(f"{'req/reply p99 ms':<28} {r.p99_ms:>14.3f} {r.baseline_p99_ms:>14.4f}")
    return "\n".join(lines)
