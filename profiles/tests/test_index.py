"""The in-memory index retrieval searches: free text is embedded once when written, found by
what it means with no word in common, only ever in its own person's profile; the index
follows every write and scores exactly what a full scan of the store would."""

from __future__ import annotations

import random
import shutil

import numpy as np
import pytest

from bench.profiles import USER, _queries, _synthetic_ops
from bus.preference_values import FreeText
from bus.profile_messages import ApplyRequest, Operation, ProfileExport, RetrieveRequest
from profiles.engine import ProfileEngine
from profiles.index import UserIndex
from profiles.retrieval import full_scan, retrieve
from profiles.tests.test_migration import OLD_DB

MUG = "I like my mug kept near the laptop"
QUERY = "put the coffee cup beside my computer"  # no content word in common with MUG


def _free(key: str, text: str, op: str = "add") -> Operation:
    return Operation(op=op, kind="free_text", key=key, value=FreeText(text=text), words=text)


def _found(engine: ProfileEngine, user: str, instruction: str) -> dict[str, list[str]]:
    reply = engine.retrieve(user, RetrieveRequest(instruction=instruction))
    return {item.preference.words: item.reasons for item in reply.items}


def test_free_text_is_found_by_meaning_only_in_its_own_profile(tmp_path, model):
    engine = ProfileEngine(tmp_path / "p.db", model)
    try:
        engine.apply("sam", ApplyRequest(operations=[_free("free_text:mug", MUG)]))
        engine.apply("kim", ApplyRequest(operations=[_free("free_text:cup", QUERY)]))
        ids, matrix = engine.store.vectors("sam")
        assert len(ids) == 1 and np.isclose(np.linalg.norm(matrix[0]), 1.0, atol=1e-5)
        sam = _found(engine, "sam", QUERY)
        assert any(r.startswith("close in meaning") for r in sam[MUG]), sam
        assert QUERY not in sam  # kim's words, the query's own, are not sam's
        assert MUG not in _found(engine, "kim", QUERY)
    finally:
        engine.close()


def test_the_index_follows_supersede_remove_and_import(tmp_path, model):
    engine = ProfileEngine(tmp_path / "p.db", model)
    try:
        engine.apply("sam", ApplyRequest(operations=[_free("free_text:mug", MUG)]))
        assert MUG in _found(engine, "sam", QUERY)  # the index is loaded now
        newer = "my mug lives on the shelf, far from the laptop"
        engine.apply("sam", ApplyRequest(operations=[_free("free_text:mug", newer)]))
        found = _found(engine, "sam", QUERY)
        assert MUG not in found and newer in found
        (active,) = engine.store.preferences("sam")
        assert list(engine.index.of("sam").vector_ids()) == [active.id]
        engine.apply("sam", ApplyRequest(operations=[_free("free_text:mug", newer, "remove")]))
        assert len(engine.index.of("sam").vector_ids()) == 0
        assert newer not in _found(engine, "sam", QUERY)
        exported = engine.export("sam")
        engine.forget("sam")
        back = ProfileExport(**{**{f: getattr(exported, f) for f in exported.__struct_fields__}})
        engine.apply("sam", ApplyRequest(operations=[_free("free_text:mug", MUG)]))
        engine.import_profile("ann", back, replace=False)  # history only: nothing active
        assert len(engine.index.of("ann").vector_ids()) == 0
        engine.import_profile("ann", engine.export("sam"), replace=True)
        assert engine.store.unembedded("ann") != []  # an import writes no vectors ...
        assert MUG in _found(engine, "ann", QUERY)  # ... the first search embeds them
        assert engine.store.unembedded("ann") == []
    finally:
        engine.close()


def test_a_database_from_before_vectors_is_searched_by_meaning(tmp_path, model):
    copy = tmp_path / "old.sqlite"
    shutil.copy(OLD_DB, copy)
    engine = ProfileEngine(copy, model)
    try:
        care = "I care a lot about keeping the table tidy"
        assert [words for _, words in engine.store.unembedded("sam")] == [care]
        found = _found(engine, "sam", "make everything neat")
        assert any(r.startswith("close in meaning") for r in found[care]), found
        assert engine.store.integrity_problems() == []
    finally:
        engine.close()


def test_similarities_are_exact_and_skip_what_was_closed():
    rng = np.random.default_rng(0)
    matrix = rng.normal(size=(500, 384)).astype(np.float32)
    matrix /= np.linalg.norm(matrix, axis=1, keepdims=True)
    index = UserIndex()
    ids = np.arange(10, 1010, 2, dtype=np.int64)
    index.add([(int(i), "free_text", 1.0, 0.0) for i in ids], [("word:mug", 14)], (ids, matrix))
    query = matrix[7] + 0.1 * matrix[3]
    query /= np.linalg.norm(query)
    sims = index.similarities(query)
    assert np.allclose(sims, matrix @ query) and int(np.argmax(sims)) == 7
    assert set(index.closest_rows(sims, 3, -1.0)) == set(np.argsort(-(matrix @ query))[:3])
    assert index.meaning(np.array([7]), sims)[0] == pytest.approx(float(matrix[7] @ query))
    assert index.term_scores({"word:mug": 0.3, "word:cup": 1.0})[2] == pytest.approx(0.3)
    index.close([ids[7], 9999])
    assert index.similarities(query)[7] == -np.inf and len(index) == 499
    assert 7 not in index.closest_rows(index.similarities(query), 3, -1.0)
    assert ids[7] not in index.vector_ids() and len(index.vector_ids()) == 499
    with pytest.raises(ValueError, match="not ascending"):
        index.add([(12, "name", 1.0, 0.0)], [], (np.zeros(0, np.int64), np.zeros((0, 384))))


def test_the_index_ranks_as_a_full_scan_of_the_store_does(tmp_path, model):
    """Many preferences, and writes that add and remove after the index was loaded: the
    index's top ten score what the store's own full scan scores them, and are its best."""
    engine = ProfileEngine(tmp_path / "p.db", model)
    try:
        ops = _synthetic_ops(600, random.Random(3))
        engine.apply(USER, ApplyRequest(operations=ops[:400]))
        engine.index.of(USER)  # loaded before the writes below, so it must follow them
        engine.apply(USER, ApplyRequest(operations=ops[400:]))
        removals = [Operation(op="remove", kind=op.kind, key=op.key) for op in ops[:60]]
        engine.apply(USER, ApplyRequest(operations=removals))
        assert len(engine.index.of(USER)) == 540
        for instruction, scene in _queries(random.Random(4), 20):
            got = retrieve(engine.store, engine.index.of(USER), USER, instruction, scene, 10)
            scan = full_scan(engine.store, USER, instruction, scene)
            by_id = {pid: score for score, pid in scan}
            assert [round(i.score, 6) for i in got] == [round(s, 6) for s, _ in scan[:10]]
            assert all(round(by_id[i.preference.id], 6) == round(i.score, 6) for i in got)
    finally:
        engine.close()
