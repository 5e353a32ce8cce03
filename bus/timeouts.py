"""How long a client waits for each service: the one table every client in bus/ reads.

A request that runs past its timeout raises :class:`bus.rpc.ServiceUnavailable`, so each
figure is the longest a healthy service takes on a loaded laptop, with room to spare.
"""

from __future__ import annotations

# simulator
SIM_RESET_TIMEOUT_S = 30.0  # building a scene: sampling, placing and letting it settle
SIM_SKILL_TIMEOUT_S = 60.0  # one skill runs the physics closed loop (a push re-approaches)
SIM_STATE_TIMEOUT_S = 5.0  # the current observation or one camera frame: no physics
SIM_DISTURB_WAIT_S = 5.0  # a published disturbance shows in the state by then, or was refused

# model host
MODEL_TIMEOUT_S = 10.0  # a next step or an answer: a few decodes, queued behind a batch
MODEL_PLAN_TIMEOUT_S = 30.0  # an open-loop plan is up to MAX_PLAN_STEPS steps of decodes
MODEL_BENCH_TIMEOUT_S = 60.0  # a step queued behind a bench's 16 clients on an unbatched host

# profiles service
PROFILES_TIMEOUT_S = 10.0  # reads and small writes on SQLite
PROFILES_MODEL_TIMEOUT_S = 30.0  # apply and infer: the first may load the text model (MiniLM)
PROFILES_IMPORT_TIMEOUT_S = 30.0  # a whole exported profile written in one transaction

# any service
INFO_TIMEOUT_S = 2.0  # a service's ServiceInfo (version, uptime): answered from memory
