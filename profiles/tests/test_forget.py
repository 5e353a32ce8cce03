"""Erasure you can verify: after forget, no byte of the person's words, nor their
embedding, is in the database file or its write-ahead log, and nothing of them is in the
service's memory (its vector index, the encoder's cache); other people are untouched."""

from __future__ import annotations

from bus.profile_messages import ApplyRequest, RetrieveRequest
from profiles.engine import ProfileEngine

MARKER = "Zanzibarquokka"


def test_forget_leaves_nothing_of_the_person_on_disk_or_in_the_process(tmp_path, model):
    engine = ProfileEngine(tmp_path / "p.db", model)
    try:
        engine.apply("ann", ApplyRequest(text=f"I like my desk to look like {MARKER}"))
        engine.apply("bob", ApplyRequest(text="call me Bob"))
        found = engine.retrieve("ann", RetrieveRequest(instruction="tidy my desk"))
        (pref,) = [p for p in engine.get("ann").preferences if MARKER in p.words]
        assert pref.id in [item.preference.id for item in found.items]
        vector = model.encode([pref.words], cache=False)[0].tobytes()
        ids, _ = engine.store.vectors("ann")
        assert list(ids) == [pref.id] and "ann" in engine.index.users()  # it was embedded
        assert not any(MARKER in text for text in model.cached_texts())  # ... and not cached
        engine.forget("ann")
        assert "ann" not in engine.index.users()
        for path in sorted(tmp_path.iterdir()):  # the file, its -wal and -shm
            data = path.read_bytes()
            assert MARKER.encode() not in data and vector not in data, path.name
        assert not engine.get("ann").preferences
        assert [p.words for p in engine.get("bob").preferences] == ["call me Bob"]
    finally:
        engine.close()
