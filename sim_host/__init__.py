"""The physics half of the simulator: a MuJoCo tabletop world, a friction gripper, skills.

Start at :class:`sim_host.env.TabletopEnv`. Axes and every tuning number live in
:mod:`sim_host.constants`; named table regions in :mod:`sim_host.regions`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sim_host.env import TabletopEnv

__all__ = ["TabletopEnv"]


def __getattr__(name: str) -> Any:  # lazy: importing sim_host.regions should not load MuJoCo
    if name == "TabletopEnv":
        from sim_host.env import TabletopEnv

        return TabletopEnv
    raise AttributeError(name)
