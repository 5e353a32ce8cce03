"""The assistant's one reading of a message (issue 13): the learned understanding model, and
today's rules only where the model is unsure (its intent probability under
understander.FALLBACK_BELOW). Every reading is counted, and every fallback, so the rules'
share of what the assistant understood is a number the assistant reports, not a guess."""

from __future__ import annotations

import logging
import threading

import msgspec

from agents.understanding.rules import rules_request
from agents.understanding.understander import Understander
from bus.request_messages import Request

log = logging.getLogger(__name__)


class Reader:
    """Load once per process (the model and the encoder); ``read`` is thread-safe."""

    def __init__(self, understander: Understander | None = None) -> None:
        self.understander = understander if understander is not None else Understander()
        self._lock = threading.Lock()
        self.reads = 0
        self.fallbacks = 0

    def read(self, text: str, previous_verb: str | None = None) -> Request:
        """The Request ``text`` asks. ``by`` says who read it: "rules" when the model was
        unsure (``confidence`` stays the model's, so a low one shows why)."""
        request = self.understander.understand(text, previous_verb)
        trusted = self.understander.trusted(request)
        with self._lock:
            self.reads += 1
            self.fallbacks += 0 if trusted else 1
        if trusted:
            return request
        log.info(
            "read by the rules (the model's intent %s at p=%.2f); rules' share so far %.3f",
            request.intent, request.confidence, self.fallback_rate,
        )  # fmt: skip
        return msgspec.structs.replace(rules_request(text), confidence=request.confidence)

    @property
    def fallback_rate(self) -> float:
        with self._lock:
            return self.fallbacks / self.reads if self.reads else 0.0
