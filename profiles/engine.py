"""The personalization engine: store + understanding + retrieval + inference, per user.

One engine per process; calls are serialised by a lock, since one SQLite connection serves
every thread of the service.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from bus.profile_messages import (
    ApplyReply,
    ApplyRequest,
    Counts,
    Example,
    InferReply,
    InferRequest,
    ProfileExport,
    ProfileView,
    RetrieveReply,
    RetrieveRequest,
    Scenario,
)
from language.encoder import TextModel
from profiles.index import ProfileIndex
from profiles.inference import TidyInference
from profiles.retrieval import preference_terms, retrieve
from profiles.store import ProfileStore, check_user
from profiles.understanding import Understanding

MAX_RETRIEVE = 100


class ProfileEngine:
    def __init__(self, db: str | Path, model: TextModel) -> None:
        self.model = model
        self.store = ProfileStore(db, terms=preference_terms, embed=self._embed)
        self.index = ProfileIndex(self.store)
        self.understanding = Understanding(model)
        self.inference = TidyInference(model)
        self._lock = threading.Lock()

    def close(self) -> None:
        self.store.close()

    def _embed(self, texts: list[str]) -> np.ndarray:
        """A person's words as vectors, not kept in the encoder's cache."""
        return self.model.encode(texts, cache=False)

    def get(self, user: str, history: bool = False) -> ProfileView:
        check_user(user)
        with self._lock:
            return ProfileView(
                user=user,
                preferences=self.store.preferences(user, history=history),
                examples=self.store.examples(user),
            )

    def apply(self, user: str, request: ApplyRequest) -> ApplyReply:
        check_user(user)
        ops = (
            request.operations
            if request.operations is not None
            else self.understanding.extract(request.text)
        )
        if request.dry_run:
            return ApplyReply(user=user, operations=ops, changed=[], examples=0)
        with self._lock:
            applied = self.store.apply(
                user, ops, text=request.text, message_id=request.message_id,
                said_at=request.said_at or time.time(), examples=request.examples,
            )  # fmt: skip
            self.index.changed(user, applied.changed)
        return ApplyReply(
            user=user, operations=applied.operations, changed=applied.changed,
            examples=applied.examples,
        )  # fmt: skip

    def retrieve(self, user: str, request: RetrieveRequest) -> RetrieveReply:
        check_user(user)
        if not 1 <= request.limit <= MAX_RETRIEVE:
            raise ValueError(f"bad limit {request.limit}: use 1..{MAX_RETRIEVE}")
        with self._lock:
            items = retrieve(
                self.store, self.index.of(user), user, request.instruction, request.scene,
                request.limit, self.model,
            )  # fmt: skip
        return RetrieveReply(user=user, items=items)

    def infer(self, user: str, request: InferRequest) -> InferReply:
        check_user(user)
        extra: list[Example] = []
        if request.use_profile:
            with self._lock:
                extra = self.store.examples(user)
        answers = []
        for scenario in request.scenarios:
            if extra:
                known = set(scenario.receptacles)
                seen = scenario.seen_placements + [
                    [e.object, e.place] for e in extra if e.place in known
                ]
                scenario = Scenario(
                    receptacles=scenario.receptacles, seen_placements=seen,
                    unseen_objects=scenario.unseen_objects,
                )  # fmt: skip
            answers.append(self.inference.answer(scenario))
        return InferReply(answers=answers)

    def export(self, user: str) -> ProfileExport:
        check_user(user)
        with self._lock:
            return self.store.export(user)

    def import_profile(self, user: str, profile: ProfileExport, replace: bool) -> Counts:
        check_user(user)
        with self._lock:
            written = self.store.import_profile(user, profile, replace=replace)
            self.index.drop(user)  # loaded again, the imported texts embedded, when searched
            if replace:
                self.model.clear_cache()  # the replaced profile's words: see forget
        return Counts(user=user, rows={"preferences": written})

    def forget(self, user: str) -> Counts:
        """Erase the person from the store and their words from this process: their index
        here, and the encoder's cache, emptied whole (a person's messages and preferences
        are embedded uncached, but the object names of their tidying examples are cached
        by text, with no owner); other texts are embedded again when next asked for."""
        check_user(user)
        with self._lock:
            rows = self.store.forget(user)
            self.index.drop(user)
            self.model.clear_cache()
        return Counts(user=user, rows=rows)
