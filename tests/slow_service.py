"""A real service process for the timeout test: answers pings on a key after a delay."""

import sys
import time

from bus import keys
from bus.messages import Ping
from bus.node import ServiceNode
from bus.rpc import serve
from bus.session import BusConfig


def main(delay_s: float) -> None:
    def slow_echo(ping: Ping) -> Ping:
        time.sleep(delay_s)
        return ping

    with (
        ServiceNode("slow", BusConfig.from_env(), service_id="t") as node,
        serve(node.session, keys.bench("slow"), Ping, slow_echo, service="slow"),
    ):
        node.wait()


if __name__ == "__main__":
    main(float(sys.argv[1]))
