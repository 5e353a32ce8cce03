"""Erasure you can verify: after forget, no byte of the person's words is in the database
file, its write-ahead log or the service's embedding cache; other people are untouched."""

from __future__ import annotations

from bus.profile_messages import ApplyRequest, RetrieveRequest
from profiles.engine import ProfileEngine

MARKER = "Zanzibarquokka"


def test_forget_leaves_nothing_of_the_person_on_disk_or_in_the_process(tmp_path, model):
    engine = ProfileEngine(tmp_path / "p.db", model)
    try:
        engine.apply("ann", ApplyRequest(text=f"I like my desk to look like {MARKER}"))
        engine.apply("bob", ApplyRequest(text="call me Bob"))
        engine.retrieve("ann", RetrieveRequest(instruction="tidy my desk"))  # embeds her words
        assert engine.get("ann").preferences
        assert any(MARKER in text for text in model.cached_texts())  # it was embedded
        engine.forget("ann")
        assert not any(MARKER in text for text in model.cached_texts())
        for path in sorted(tmp_path.iterdir()):  # the file, its -wal and -shm
            assert MARKER.encode() not in path.read_bytes(), path.name
        assert not engine.get("ann").preferences
        assert [p.words for p in engine.get("bob").preferences] == ["call me Bob"]
    finally:
        engine.close()
