"""A Zenoh router in a Python process: no zenohd binary needed.

The router is a service like any other: it holds a liveliness token and answers pings, so
``tabletalk doctor`` sees it.
"""

from __future__ import annotations

import logging

from bus.node import ServiceNode
from bus.session import BusConfig, open_session

log = logging.getLogger(__name__)


def main(config: BusConfig, listen: str | None = None) -> None:
    """Run a router listening on ``listen`` (default: the configured router endpoint)."""
    router_config = config.for_router(listen)
    with open_session(router_config) as session:
        log.info("router listening on %s", ", ".join(router_config.listen))
        with ServiceNode("router", router_config, session=session) as node:
            node.wait()
