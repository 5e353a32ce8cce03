"""A database and an export written before preference values were typed open with today's
code and read back typed, row by row.

The fixtures in data/ were written by the code at commit 3dc166d (store schema 2, export
format 1): a worktree of that commit ran its ProfileEngine over 27 messages (every kind and
constraint rule, supersedes, removals, two examples, a second user), exported the profile
and checkpointed the WAL into the .sqlite file.
"""

from __future__ import annotations

import json
import shutil
import sqlite3
from pathlib import Path

import pytest

from bus.preference_values import (
    VALUE_TYPES,
    Careful,
    Confirmation,
    Constraint,
    Favourite,
    FreeText,
    Handedness,
    KeepClear,
    MaxHeight,
    Name,
    NoStackOn,
    NoTouch,
    Placement,
    Style,
    Subject,
    Target,
    kind_of,
)
from bus.profile_messages import EXPORT_FORMAT, Operation, decode_export
from profiles.retrieval import preference_terms
from profiles.store import MIGRATIONS, ProfileStore, StoreError

DATA = Path(__file__).parent / "data"
OLD_DB = DATA / "profiles_v2.sqlite"
OLD_EXPORT = DATA / "profile_export_format1.json"
OLD_SCHEMA = 2
ROWS = 24  # preferences in the old database, both users, history included


@pytest.fixture
def old_db(tmp_path) -> Path:
    copy = tmp_path / "old.sqlite"
    shutil.copy(OLD_DB, copy)
    with sqlite3.connect(copy) as probe:
        assert probe.execute("PRAGMA user_version").fetchone()[0] == OLD_SCHEMA
    return copy


def _by_key(prefs) -> dict[str, list]:
    out: dict[str, list] = {}
    for p in prefs:
        out.setdefault(p.key, []).append(p)
    return out


def test_every_row_of_an_old_database_reads_back_typed(old_db):
    with ProfileStore(old_db, terms=preference_terms) as store:
        assert store.schema_version() == len(MIGRATIONS) > OLD_SCHEMA
        prefs = [p for user in store.users() for p in store.preferences(user, history=True)]
        assert len(prefs) == ROWS and store.users() == ["kim", "sam"]
        assert all(isinstance(p.value, VALUE_TYPES) and kind_of(p.value) == p.kind for p in prefs)
        assert {p.kind for p in prefs} == {
            "placement", "favourite", "constraint", "handedness", "style", "name",
            "confirmation", "free_text",
        }  # fmt: skip
        sam = _by_key(store.preferences("sam", history=True))
        old_red, new_red = sam["placement:color=red"]
        assert old_red.value == Placement(subject=Subject(color="red"),
                                          target=Target(region="top_left"))  # fmt: skip
        assert new_red.value.target == Target(region="bottom_right")
        assert old_red.superseded_by == new_red.id and new_red.valid_to is None
        assert sam["placement:category=fruit"][0].value.target.receptacle == "bowl"
        assert sam["placement:shape=cylinder"][0].value.subject == Subject(shape="cylinder")
        assert [p.value for p in sam["favourite:color"]] == [
            Favourite(attribute="color", value="blue")
        ]
        (teddy,) = sam["favourite:object"]  # "forget that I like the teddy bear"
        assert teddy.value == Favourite(object="teddy bear") and teddy.valid_to is not None
        rules = {p.key: p.value.rule for p in store.preferences("sam") if p.kind == "constraint"}
        assert rules == {
            "constraint:no_touch:red block": NoTouch(object="red block"),
            "constraint:max_height": MaxHeight(levels=3),
            "constraint:keep_clear:center": KeepClear(region="center"),
            "constraint:no_stack_on:red cube": NoStackOn(object="red cube"),
            "constraint:careful:bowl": Careful(object="bowl"),
        }
        assert [p.value for p in sam["style:tone"]] == [Style(tone="casual"), Style(tone="formal")]
        assert sam["style:verbosity"][0].value == Style(verbosity="brief")
        assert sam["handedness"][0].value == Handedness(hand="left")
        assert [p.value for p in sam["name"]] == [Name(name="Sam"), Name(name="Alex")]
        assert sam["name"][0].valid_to is not None and sam["name"][0].superseded_by is None
        assert [p.value.policy for p in sam["confirmation"]] == ["always", "never"]
        (care,) = [p for k, ps in sam.items() if k.startswith("free_text:") for p in ps]
        assert care.value == FreeText(text="I care a lot about keeping the table tidy")
        assert len(store.examples("sam")) == 2 and len(store.history("sam")) == 27
        assert {h.action for h in store.history("sam")} == {"add", "supersede", "remove",
                                                            "example"}  # fmt: skip
        # the terms of schema 2 still find the rows; the stored JSON carries the kind
        found = [pid for term, pid in store.active_terms("sam")
                 if term in ("color:red", "receptacle:bowl")]  # fmt: skip
        keys = {p.key for p in store.preferences_by_id("sam", found)}
        assert keys >= {"placement:color=red", "placement:category=fruit"}
        raw = store.db.execute("SELECT kind, value FROM preferences").fetchall()
        assert all(json.loads(value)["kind"] == kind for kind, value in raw)
        # a migrated value and a new one of the same words are the same: said again is no row
        again = Operation(op="add", kind="handedness", key="handedness",
                          value=Handedness(hand="left"), words="I'm a lefty")  # fmt: skip
        assert store.apply("sam", [again]).operations == []
        assert store.integrity_problems() == []
    with ProfileStore(old_db) as reopened:  # migrated once: nothing runs twice
        assert reopened.schema_version() == len(MIGRATIONS)
        assert len(reopened.preferences("sam", history=True)) == ROWS - 1


def test_a_row_that_cannot_be_typed_stops_the_migration_and_names_it(old_db):
    with sqlite3.connect(old_db) as db:
        db.execute("UPDATE preferences SET value = ? WHERE id = 15", ('{"hand": "both"}',))
    with pytest.raises(StoreError, match=r"preference 15: cannot type the handedness value"):
        ProfileStore(old_db)
    with sqlite3.connect(old_db) as probe:  # rolled back: still the old schema, old values
        assert probe.execute("PRAGMA user_version").fetchone()[0] == OLD_SCHEMA
        value = probe.execute("SELECT value FROM preferences WHERE id = 1").fetchone()[0]
        assert "kind" not in json.loads(value)


def test_an_old_export_file_imports_typed(tmp_path):
    old = json.loads(OLD_EXPORT.read_text())
    assert old["format"] == 1 and "kind" not in old["preferences"][0]["value"]
    export = decode_export(OLD_EXPORT.read_bytes())
    assert export.format == EXPORT_FORMAT
    assert len(export.preferences) == ROWS - 1  # sam's rows, history included
    assert all(kind_of(p.value) == p.kind for p in export.preferences)
    by_key = _by_key(export.preferences)
    assert by_key["constraint:max_height"][0].value == Constraint(rule=MaxHeight(levels=3))
    assert by_key["confirmation"][-1].value == Confirmation(policy="never")
    with ProfileStore(tmp_path / "new.db", terms=preference_terms) as store:
        assert store.import_profile("ann", export) == ROWS - 1
        active = {p.key: p.value for p in store.preferences("ann")}
        assert active["placement:color=red"].target == Target(region="bottom_right")
        assert "favourite:object" not in active  # removed before the export
        assert store.integrity_problems() == []


def test_an_old_export_with_a_bad_value_names_it():
    old = json.loads(OLD_EXPORT.read_text())
    old["preferences"][4]["value"] = {"attribute": "color"}
    from bus.schema import DecodeFailure

    with pytest.raises(DecodeFailure) as caught:
        decode_export(json.dumps(old).encode())
    assert caught.value.field == "$.preferences[4].value"
    assert "cannot type the favourite value" in str(caught.value)
