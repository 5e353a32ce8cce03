"""The SQLite store: supersede keeps history, users are isolated, forget erases every row,
import --replace is all or nothing, concurrent writer processes lose nothing, and kill -9
mid-write leaves it consistent."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import msgspec
import pytest

from bus.preference_values import Favourite, Name, Placement, PreferenceValue, Subject, Target
from bus.profile_messages import Example, Operation, Preference, ProfileExport
from profiles.retrieval import preference_terms
from profiles.store import MIGRATIONS, ProfileStore, StoreError

REPO = Path(__file__).resolve().parents[2]


def _op(
    key: str, value: PreferenceValue | None, op: str = "add", kind: str = "placement"
) -> Operation:
    return Operation(op=op, kind=kind, key=key, value=value, words=f"words for {key} {value}")


def _goes(region: str, **subject: str) -> Placement:
    return Placement(subject=Subject(**subject), target=Target(region=region))


@pytest.fixture
def store(tmp_path) -> ProfileStore:
    with ProfileStore(tmp_path / "p.db", terms=preference_terms) as s:
        yield s


def test_schema_is_migrated_wal_and_foreign_keys(store, tmp_path):
    assert store.schema_version() == len(MIGRATIONS)
    assert store.db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert store.db.execute("PRAGMA foreign_keys").fetchone()[0] == 1
    with ProfileStore(tmp_path / "p.db") as again:  # reopening migrates nothing twice
        assert again.schema_version() == len(MIGRATIONS)


def test_newer_statement_supersedes_and_history_keeps_the_old(store):
    red = _goes("top_left", color="red")
    store.apply("sam", [_op("placement:color=red", red)], text="red stuff goes top left")
    moved = _goes("bottom_right", color="red")
    applied = store.apply("sam", [_op("placement:color=red", moved)], text="actually reds go …")
    assert [o.op for o in applied.operations] == ["supersede"]
    (active,) = store.preferences("sam")
    assert active.value == moved
    old, new = store.preferences("sam", history=True)
    assert old.valid_to is not None and old.superseded_by == new.id and new.valid_to is None
    assert [h.action for h in store.history("sam")] == ["add", "supersede"]
    again = store.apply("sam", [_op("placement:color=red", moved)])  # said again: no new row
    assert again.operations == [] and len(store.preferences("sam", history=True)) == 2
    removed = store.apply("sam", [_op("placement:color=red", None, op="remove")])
    assert [o.op for o in removed.operations] == ["remove"] and store.preferences("sam") == []
    assert store.integrity_problems() == []


def test_remove_with_a_value_only_removes_a_match(store):
    blue = Favourite(attribute="color", value="blue")
    store.apply("sam", [_op("favourite:color", blue, kind="favourite")])
    red = Favourite(attribute="color", value="red")
    store.apply("sam", [_op("favourite:color", red, op="remove", kind="favourite")])
    assert len(store.preferences("sam")) == 1
    store.apply("sam", [_op("favourite:color", blue, op="remove", kind="favourite")])
    assert store.preferences("sam") == []


def test_store_as_a_read_as_b_gives_nothing(store):
    store.apply(
        "alice", [_op("placement:color=red", _goes("left", color="red"))],
        text="alice secret", examples=[Example(object="apple", place="bowl")],
    )  # fmt: skip
    assert store.preferences("bob") == [] and store.examples("bob") == []
    assert store.history("bob") == [] and store.messages("bob") == []
    assert store.index_rows("bob") == [] and store.active_terms("bob") == []
    assert store.vectors("bob")[0].size == 0 and store.unembedded("bob") == []
    assert store.export("bob").preferences == []
    with pytest.raises(StoreError, match="bad user 'a/b'"):
        store.preferences("a/b")


def test_forget_leaves_no_row_anywhere(store, tmp_path):
    secret = "zanzibar-quokka"
    ops = [_op(f"placement:object={secret}{i}", _goes("left", object=f"{secret}{i}"))
           for i in range(5)]  # fmt: skip
    store.apply("alice", ops, text=f"the {secret} goes left",
                examples=[Example(object=secret, place="bin")])  # fmt: skip
    store.apply("alice", [_op(f"placement:object={secret}0", _goes("right", object=secret))])
    store.apply("bob", [_op("name", Name(name="Bob"), kind="name")], text="call me Bob")
    counts = store.forget("alice")
    assert counts["users"] == 1 and counts["preferences"] == 6 and counts["messages"] == 1
    # no checkpoint of our own: forget leaves the write-ahead log holding nothing of hers
    # (before it truncated the log, the log kept the erased pages until the next checkpoint)
    for name in ("p.db", "p.db-wal"):
        on_disk = tmp_path / name
        assert not on_disk.exists() or secret.encode() not in on_disk.read_bytes(), name
    tables = [r[0] for r in store.db.execute("SELECT name FROM sqlite_master WHERE type='table'")]
    for table in tables:
        for row in store.db.execute(f"SELECT * FROM {table}"):
            assert secret not in repr(tuple(row)) and "alice" not in repr(tuple(row)), table
    assert store.db.execute("SELECT COUNT(*) FROM users").fetchone()[0] == 1  # bob stays
    assert len(store.preferences("bob")) == 1
    raw = (tmp_path / "p.db").read_bytes()
    assert secret.encode() not in raw  # secure_delete: not even in free pages


def test_export_import_round_trip(store):
    store.apply("sam", [_op("placement:color=red", _goes("left", color="red"))], text="hi")
    store.apply("sam", [_op("placement:color=red", _goes("right", color="red"))])
    exported = store.export("sam")
    assert store.import_profile("kim", exported) == 2
    values = [p.value for p in store.preferences("kim")]
    assert values == [p.value for p in store.preferences("sam")]
    assert len(store.preferences("kim", history=True)) == 2 and store.messages("kim") == ["hi"]
    assert store.integrity_problems() == []


def _profile_of(store: ProfileStore, user: str) -> tuple:
    return (store.preferences(user, history=True), store.examples(user), store.history(user),
            store.messages(user))  # fmt: skip


def test_import_replace_that_fails_midway_leaves_the_profile_as_it_was(store):
    store.apply(
        "sam", [_op("placement:color=red", _goes("top_left", color="red"))],
        text="red stuff goes top left", examples=[Example(object="cup", place="tray")],
    )  # fmt: skip
    before = _profile_of(store, "sam")
    good = Preference(id=1, kind="name", key="name", value=Name(name="Kim"), words="call me Kim",
                      source="stated", confidence=1.0, valid_from=1.0)  # fmt: skip
    bad = Preference(id=2, kind="name", key="name:2", value=Name(name="Jo"), words="w",
                     source="stated", confidence=1.5, valid_from=2.0)  # fmt: skip
    export = ProfileExport(user="kim", exported_at=3.0, preferences=[good, bad], examples=[],
                           history=[], messages=["call me Kim"])  # fmt: skip
    with pytest.raises(StoreError, match="profile unchanged: CHECK constraint failed"):
        store.import_profile("sam", export, replace=True)  # the second row breaks a CHECK
    assert _profile_of(store, "sam") == before  # the erase was rolled back with the import
    only_good = msgspec.structs.replace(export, preferences=[good])
    assert store.import_profile("sam", only_good, replace=True) == 1
    assert [p.value for p in store.preferences("sam")] == [Name(name="Kim")]
    assert store.examples("sam") == [] and store.integrity_problems() == []
    wal = Path(f"{store.path}-wal")  # the replaced profile is off the disk, log included
    assert not wal.exists() or b"red stuff goes top left" not in wal.read_bytes()
    assert b"red stuff goes top left" not in store.path.read_bytes()


WRITER = """
import sys
from bus.preference_values import Placement, Subject, Target
from bus.profile_messages import Operation
from profiles.store import ProfileStore
from profiles.retrieval import preference_terms
db, who, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
with ProfileStore(db, terms=preference_terms) as store:
    for i in range(n):
        op = Operation(op="add", kind="placement", key=f"placement:object={who}-{i}",
                       value=Placement(subject=Subject(object=f"{who}-{i}"),
                                       target=Target(region="left")), words="w")
        store.apply(sys.argv[4] if len(sys.argv) > 4 else "shared", [op], text=f"{who} {i}")
"""


def _writers(db: Path, n: int, per: int) -> list[subprocess.Popen]:
    return [
        subprocess.Popen([sys.executable, "-c", WRITER, str(db), f"w{k}", str(per)], cwd=REPO)
        for k in range(n)
    ]


def test_concurrent_writer_processes_lose_no_write(tmp_path):
    db = tmp_path / "c.db"
    ProfileStore(db).close()
    writers = _writers(db, 4, 40)
    assert [w.wait(timeout=120) for w in writers] == [0, 0, 0, 0]
    with ProfileStore(db) as store:
        assert len(store.preferences("shared")) == 160
        assert len(store.messages("shared")) == 160
        assert store.integrity_problems() == []


def test_kill_9_in_the_middle_of_writes_leaves_a_consistent_database(tmp_path):
    db = tmp_path / "k.db"
    ProfileStore(db).close()
    (victim,) = _writers(db, 1, 100_000)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        time.sleep(0.2)
        with sqlite3.connect(db, timeout=30) as probe:
            if probe.execute("SELECT COUNT(*) FROM preferences").fetchone()[0] > 50:
                break
    os.kill(victim.pid, signal.SIGKILL)
    victim.wait(timeout=10)
    with ProfileStore(db) as store:
        assert store.integrity_problems() == []
        prefs = len(store.preferences("shared"))
        assert prefs > 50
        assert len(store.messages("shared")) == prefs  # each write all or nothing
