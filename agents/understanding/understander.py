"""One message -> a bus.request_messages.Request, by the shipped understanding model.

The words' states come from the process's one encoder (language.encoder.shared_model, the
same all-MiniLM-L6-v2 the rest of the process uses), read from the message's words with
their typos corrected towards the checkpoint's vocabulary (agents.understanding.vocabulary),
the heads from checkpoint/, and the
Request from agents.understanding.decode, the one place tagged spans become a Request.
A reading whose intent probability is below FALLBACK_BELOW is one the caller should check
with the rules (and count that it did).
"""

from __future__ import annotations

import threading
from pathlib import Path

import msgspec

from agents.understanding import vocabulary
from agents.understanding.decode import decode
from agents.understanding.model import Ensemble, ModelConfig, Prediction
from agents.understanding.tags import words
from bus.request_messages import Request
from language.encoder import TextModel, shared_model
from language.spelling import Speller

CHECKPOINT = Path(__file__).resolve().parent / "checkpoint"
FALLBACK_BELOW = 0.5  # an intent probability under this is not trusted alone


class Understander:
    """Load once per process; ``understand`` is thread-safe (the heads run under a lock,
    the encoder under its own)."""

    def __init__(self, checkpoint: Path = CHECKPOINT, encoder: TextModel | None = None) -> None:
        """The shipped heads, every set of them the checkpoint holds, on the process's
        encoder."""
        self.checkpoint = checkpoint
        self.encoder = encoder if encoder is not None else shared_model()
        self.model = Ensemble.load(checkpoint)
        self.speller = vocabulary.speller(checkpoint, self.encoder.knows)
        self._lock = threading.Lock()

    def read(self, messages: list[list[str]]) -> list[Prediction]:
        """The heads' reading of each message, given as its words (a batch encodes once)."""
        inputs = encoder_inputs(self.encoder, self.model.config, messages, self.speller)
        with self._lock:
            return self.model.predict_inputs(inputs)

    def understand(self, text: str, previous_verb: str | None = None) -> Request:
        """The Request ``text`` asks; ``confidence`` is the intent's probability.
        ``previous_verb`` is the verb of the turn before, for a follow-up that leaves it
        out ("now the green one too")."""
        said = words(text)
        prediction = self.read([said])[0]
        return to_request(text, said, prediction, previous_verb)

    def trusted(self, request: Request) -> bool:
        """Whether the model's reading stands alone (else the rules are asked too)."""
        return request.confidence >= FALLBACK_BELOW


def encoder_inputs(
    encoder: TextModel, config: ModelConfig, messages: list[list[str]], speller: Speller
) -> list:
    """What a model of ``config`` reads from the encoder, each message given as its words
    with their typos corrected by ``speller``: the word states of its layers, or under a
    tuned top the frozen layer's wordpieces (the encoder runs only the layers these need)."""
    messages = [speller(ws) for ws in messages]
    if config.tune_top:
        return encoder.wordpiece_states(messages, config.frozen_layer)
    return encoder.token_states(messages, config.layers)


def to_request(
    text: str, said: list[str], prediction: Prediction, previous_verb: str | None = None
) -> Request:
    """A Prediction decoded into the Request, with the model's confidence and name on it."""
    request = decode(
        said, prediction.tags, prediction.intent, prediction.question_kind, text, previous_verb
    )
    return msgspec.structs.replace(request, confidence=prediction.intent_probability, by="model")
