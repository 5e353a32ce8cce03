"""A Zenoh router in a Python process: no zenohd binary needed.

The router is a service like any other: it holds a liveliness token and answers pings, so
``tabletalk doctor`` sees it.
"""

from __future__ import annotations

import logging

from bus.node import ServiceNode
from bus.session import BusConfig, open_session

log = logging.getLogger(__name__)


def main(router_config: BusConfig) -> None:
    """Run a router as ``router_config`` says (BusConfig.for_router): where it listens, and
    which other sites' routers it links to."""
    with open_session(router_config) as session:
        log.info("router listening on %s", ", ".join(router_config.listen))
        if router_config.connect or router_config.peers:
            log.info("router linked to %s; other sites' routers: %s",
                     ", ".join(router_config.connect) or "(they connect here)",
                     ", ".join(router_config.peers) or "-")  # fmt: skip
        with ServiceNode("router", router_config, session=session) as node:
            node.wait()
