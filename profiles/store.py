"""The preference store: one SQLite file, WAL, foreign keys, versioned migrations.

Every read and write takes a user name and touches only that user's rows (all tables hang
off ``users`` with ``ON DELETE CASCADE``), so erasing a user is one DELETE and leaves no row
behind; ``secure_delete`` overwrites the freed pages too. Nothing is silently overwritten: a
newer preference for the same key closes the older one (``valid_to``, ``superseded_by``), and
every change lands in ``history``. A partial unique index keeps at most one active preference
per (user, key) even with several writer processes; writes are ``BEGIN IMMEDIATE``
transactions, so a writer killed mid-way leaves the database as it was before that write.
A value is stored as the JSON of its typed class (:mod:`bus.preference_values`); schema 3
typed the values that schema 2 stored as plain dicts; schema 4 keeps each free-text
preference's embedding beside it, computed once when it is written (profiles/index.py
searches them).
"""

from __future__ import annotations

import json
import logging
import os
import sqlite3
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np
import platformdirs

from bus.preference_values import PreferenceValue, from_legacy
from bus.profile_messages import (
    MAX_WORDS_CHARS,
    Example,
    HistoryEntry,
    Operation,
    Preference,
    ProfileExport,
)
from language.encoder import DIM

APP_NAME = "tabletalk"
DB_FILE = "profiles.db"
DB_ENV = "TABLETALK_PROFILES_DB"
BUSY_TIMEOUT_MS = 30_000  # a writer waits this long for another writer's transaction
MAX_USER_LEN = 64
MAX_WORDS_LEN = MAX_WORDS_CHARS  # what a message may carry, and what a long text keeps


def _type_values(db: sqlite3.Connection) -> None:
    """Schema 3: every stored value (a plain dict until schema 2) as its typed class's JSON."""
    rows = db.execute("SELECT id, kind, value FROM preferences").fetchall()
    for pref_id, kind, value in rows:
        try:
            typed = from_legacy(kind, json.loads(value))
        except ValueError as error:
            raise StoreError(f"preference {pref_id}: {error}") from None
        db.execute("UPDATE preferences SET value = ? WHERE id = ?", (_value_json(typed), pref_id))


Migration = str | Callable[[sqlite3.Connection], None]  # SQL statements, or a Python step
MIGRATIONS: tuple[Migration, ...] = (
    # 1: users, messages, preferences, examples, history
    """
    CREATE TABLE users (
        id INTEGER PRIMARY KEY,
        name TEXT NOT NULL UNIQUE,
        created_at REAL NOT NULL
    );
    CREATE TABLE messages (
        id INTEGER PRIMARY KEY,
        user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        message_id TEXT NOT NULL,
        text TEXT NOT NULL,
        said_at REAL NOT NULL
    );
    CREATE TABLE preferences (
        id INTEGER PRIMARY KEY,
        user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        kind TEXT NOT NULL,
        key TEXT NOT NULL,
        value TEXT NOT NULL,
        words TEXT NOT NULL,
        source TEXT NOT NULL CHECK (source IN ('stated', 'correction', 'example', 'inferred')),
        confidence REAL NOT NULL CHECK (confidence >= 0 AND confidence <= 1),
        valid_from REAL NOT NULL,
        valid_to REAL,
        superseded_by INTEGER REFERENCES preferences(id) ON DELETE SET NULL,
        message_id TEXT NOT NULL DEFAULT '',
        said_at REAL NOT NULL DEFAULT 0
    );
    CREATE UNIQUE INDEX preferences_active ON preferences(user_id, key) WHERE valid_to IS NULL;
    CREATE INDEX preferences_user ON preferences(user_id, valid_to);
    CREATE TABLE examples (
        id INTEGER PRIMARY KEY,
        user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        object TEXT NOT NULL,
        place TEXT NOT NULL,
        source TEXT NOT NULL CHECK (source IN ('seen', 'corrected')),
        message_id TEXT NOT NULL DEFAULT '',
        at REAL NOT NULL
    );
    CREATE INDEX examples_user ON examples(user_id);
    CREATE TABLE history (
        id INTEGER PRIMARY KEY,
        user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        at REAL NOT NULL,
        action TEXT NOT NULL,
        preference_id INTEGER REFERENCES preferences(id) ON DELETE CASCADE,
        detail TEXT NOT NULL DEFAULT ''
    );
    CREATE INDEX history_user ON history(user_id);
    """,
    # 2: retrieval terms: what each preference is about ("color:red", "object:apple", ...)
    """
    CREATE TABLE preference_terms (
        preference_id INTEGER NOT NULL REFERENCES preferences(id) ON DELETE CASCADE,
        user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        term TEXT NOT NULL,
        PRIMARY KEY (user_id, term, preference_id)
    ) WITHOUT ROWID;
    CREATE INDEX preference_terms_pref ON preference_terms(preference_id);
    """,
    # 3: typed preference values ({"kind": ..., ...}); their terms are unchanged
    _type_values,
    # 4: the embedding of each free-text preference's words (float32, unit length)
    """
    CREATE TABLE preference_vectors (
        preference_id INTEGER PRIMARY KEY REFERENCES preferences(id) ON DELETE CASCADE,
        user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
        vector BLOB NOT NULL
    );
    CREATE INDEX preference_vectors_user ON preference_vectors(user_id);
    """,
)
USER_TABLES = (
    "preferences", "preference_terms", "preference_vectors", "examples", "history", "messages",
)  # fmt: skip
EMBEDDED_KIND = "free_text"  # the preferences searched by meaning; the rest by their terms
Embed = Callable[[list[str]], np.ndarray]  # texts -> (n, DIM) float32 unit rows
MAX_SQL_TERMS = 400  # values bound in one statement (SQLite allows 32,766; kept far under)
SCRUB_TRIES = 20  # checkpoints tried after an erase while a reader holds the log
SCRUB_WAIT_S = 0.05
log = logging.getLogger(__name__)


class StoreError(ValueError):
    """A request the store refuses (a bad user name, an unknown preference)."""


def default_db_path() -> Path:
    """``$TABLETALK_PROFILES_DB``, else the per-user data folder from platformdirs
    (e.g. ~/.local/share/tabletalk/profiles.db)."""
    override = os.environ.get(DB_ENV)
    return Path(override) if override else Path(platformdirs.user_data_dir(APP_NAME)) / DB_FILE


def check_user(user: str) -> str:
    if not user or len(user) > MAX_USER_LEN or not all(c.isalnum() or c in "_-." for c in user):
        raise StoreError(f"bad user {user!r}: use 1-{MAX_USER_LEN} letters, digits, '_-.'")
    return user


@dataclass(frozen=True)
class Applied:
    """What one write did: the operations as applied and the preferences it touched."""

    operations: list[Operation]
    changed: list[Preference]
    examples: int


class ProfileStore:
    """One connection to the database; use one per thread or process (SQLite's rule)."""

    def __init__(
        self,
        path: str | Path,
        terms: Callable[[PreferenceValue], Iterable[str]] | None = None,
        embed: Embed | None = None,
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._terms = terms  # value -> retrieval terms; None: no terms
        self._embed = embed  # None: vectors are left to whoever searches (ProfileIndex.of)
        self.db = sqlite3.connect(
            self.path, timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None,
            check_same_thread=False,
        )  # fmt: skip
        self.db.row_factory = sqlite3.Row
        try:
            self.db.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
            self.db.execute("PRAGMA journal_mode = WAL")
            self.db.execute("PRAGMA synchronous = NORMAL")
            self.db.execute("PRAGMA foreign_keys = ON")
            self.db.execute("PRAGMA secure_delete = ON")
            self._migrate()
        except sqlite3.DatabaseError as error:  # another file at that path: never overwritten
            self.db.close()
            raise StoreError(f"{self.path} is not a profile database ({error})") from None

    def close(self) -> None:
        self.db.close()

    def __enter__(self) -> ProfileStore:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # --- schema -----------------------------------------------------------------------------

    def schema_version(self) -> int:
        return int(self.db.execute("PRAGMA user_version").fetchone()[0])

    def _migrate(self) -> None:
        with self._write():
            version = self.schema_version()
            if version > len(MIGRATIONS):
                raise StoreError(
                    f"database {self.path} has schema {version}, newer than this code "
                    f"({len(MIGRATIONS)})"
                )
            for number, step in enumerate(MIGRATIONS[version:], start=version + 1):
                if callable(step):
                    step(self.db)
                else:
                    for statement in filter(str.strip, step.split(";")):
                        self.db.execute(statement)
                self.db.execute(f"PRAGMA user_version = {number}")

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        """One IMMEDIATE transaction: other writers wait; all or nothing."""
        self.db.execute("BEGIN IMMEDIATE")
        try:
            yield self.db
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        self.db.execute("COMMIT")

    # --- users ------------------------------------------------------------------------------

    def _user_id(self, user: str, create: bool) -> int | None:
        check_user(user)
        row = self.db.execute("SELECT id FROM users WHERE name = ?", (user,)).fetchone()
        if row is not None:
            return int(row[0])
        if not create:
            return None
        cursor = self.db.execute(
            "INSERT INTO users(name, created_at) VALUES (?, ?)", (user, time.time())
        )
        return int(cursor.lastrowid)

    def users(self) -> list[str]:
        return [row[0] for row in self.db.execute("SELECT name FROM users ORDER BY name")]

    # --- writes -----------------------------------------------------------------------------

    def apply(
        self,
        user: str,
        operations: Iterable[Operation],
        *,
        text: str = "",
        message_id: str = "",
        said_at: float = 0.0,
        examples: Iterable[Example] = (),
    ) -> Applied:
        """Apply operations (and record examples) from one message, in one transaction.

        add/supersede: a different value for an active key closes the old preference and
        links it to the new one; the same value again only refreshes nothing (no new row).
        remove: closes the active preference of that key (when ``value`` is given, only if
        the active one says the same).
        """
        operations = list(operations)
        vectors = self._vectors_for(operations)  # before the transaction: it holds the lock
        now = time.time()
        said = said_at or now
        applied: list[Operation] = []
        changed_ids: list[int] = []
        n_examples = 0
        with self._write() as db:
            uid = self._user_id(user, create=True)
            if text:
                db.execute(
                    "INSERT INTO messages(user_id, message_id, text, said_at) VALUES (?,?,?,?)",
                    (uid, message_id, text[:MAX_WORDS_LEN], said),
                )
            for op in operations:
                result = self._apply_one(db, uid, op, now, said, message_id, vectors)
                if result is not None:
                    applied.append(result[0])
                    changed_ids.extend(result[1])
            for example in examples:
                db.execute(
                    "INSERT INTO examples(user_id, object, place, source, message_id, at) "
                    "VALUES (?,?,?,?,?,?)",
                    (uid, example.object, example.place, example.source,
                     example.message_id or message_id, example.at or said),
                )  # fmt: skip
                self._history(db, uid, now, "example", None, f"{example.object} -> {example.place}")
                n_examples += 1
        changed = self.preferences_by_id(user, changed_ids)
        return Applied(applied, changed, n_examples)

    def terms_of(self, value: PreferenceValue) -> set[str]:
        """What ``value`` is indexed under (none when the store was opened without terms)."""
        return set(self._terms(value)) if self._terms is not None else set()

    def _vectors_for(self, operations: list[Operation]) -> dict[str, np.ndarray]:
        """The embedding of each free-text operation's words, in one batch."""
        if self._embed is None:
            return {}
        texts = list(
            dict.fromkeys(
                op.words[:MAX_WORDS_LEN] for op in operations
                if op.kind == EMBEDDED_KIND and op.op != "remove"
            )
        )  # fmt: skip
        return dict(zip(texts, self._embed(texts), strict=True)) if texts else {}

    def _apply_one(
        self, db: sqlite3.Connection, uid: int, op: Operation, now: float, said: float, mid: str,
        vectors: dict[str, np.ndarray],
    ) -> tuple[Operation, list[int]] | None:  # fmt: skip
        active = db.execute(
            "SELECT id, value FROM preferences WHERE user_id = ? AND key = ? AND valid_to IS NULL",
            (uid, op.key),
        ).fetchone()
        if op.op == "remove":
            if active is None:
                return None
            if op.value is not None and _value(active["value"]) != op.value:
                return None
            db.execute("UPDATE preferences SET valid_to = ? WHERE id = ?", (now, active["id"]))
            self._history(db, uid, now, "remove", active["id"], op.words)
            return op, [active["id"]]
        if op.value is None:  # Operation refuses this; a hand-built struct could still try
            raise StoreError(f"bad {op.op} operation for {op.key!r}: it needs a value")
        value = _value_json(op.value)
        if active is not None and _value(active["value"]) == op.value:
            return None  # said again: nothing new
        if active is not None:
            db.execute("UPDATE preferences SET valid_to = ? WHERE id = ?", (now, active["id"]))
        new_id = db.execute(
            "INSERT INTO preferences(user_id, kind, key, value, words, source, confidence, "
            "valid_from, message_id, said_at) VALUES (?,?,?,?,?,?,?,?,?,?)",
            (uid, op.kind, op.key, value, op.words[:MAX_WORDS_LEN], op.source,
             min(1.0, max(0.0, op.confidence)), now, mid, said),
        ).lastrowid  # fmt: skip
        db.executemany(
            "INSERT OR IGNORE INTO preference_terms(preference_id, user_id, term) VALUES (?,?,?)",
            [(new_id, uid, term) for term in self.terms_of(op.value)],
        )
        vector = vectors.get(op.words[:MAX_WORDS_LEN]) if op.kind == EMBEDDED_KIND else None
        if vector is not None:
            db.execute(
                "INSERT INTO preference_vectors(preference_id, user_id, vector) VALUES (?,?,?)",
                (new_id, uid, _vector_blob(vector)),
            )
        if active is None:
            self._history(db, uid, now, "add", new_id, op.words)
            return Operation(**{**_fields(op), "op": "add"}), [new_id]
        db.execute("UPDATE preferences SET superseded_by = ? WHERE id = ?", (new_id, active["id"]))
        self._history(db, uid, now, "supersede", new_id, f"supersedes #{active['id']}: {op.words}")
        return Operation(**{**_fields(op), "op": "supersede"}), [active["id"], new_id]

    @staticmethod
    def _history(
        db: sqlite3.Connection, uid: int, at: float, action: str, pref: int | None, detail: str
    ) -> None:
        db.execute(
            "INSERT INTO history(user_id, at, action, preference_id, detail) VALUES (?,?,?,?,?)",
            (uid, at, action, pref, detail[:MAX_WORDS_LEN]),
        )

    def forget(self, user: str) -> dict[str, int]:
        """Erase the user and every row that belongs to them; returns rows deleted by table.
        Nothing of theirs is left on disk when it returns: not in the file (secure_delete
        zeroes the freed pages) and not in the write-ahead log (see ``_scrub_log``)."""
        with self._write() as db:
            counts = self._erase(db, user)
        self._scrub_log()
        return counts

    def _scrub_log(self) -> None:
        """Copy the write-ahead log into the file and truncate it: until then the log still
        holds the pages as they were before an erase, the erased words with them. Another
        connection reading an older snapshot can hold the log back; that is retried briefly
        and then said, since the next checkpoint does it."""
        for _ in range(SCRUB_TRIES):
            busy, _, _ = self.db.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchone()
            if not busy:
                return
            time.sleep(SCRUB_WAIT_S)
        log.warning("profiles: the write-ahead log of %s is held by a reader; the erased rows "
                    "leave it at the next checkpoint", self.path)  # fmt: skip

    def _erase(self, db: sqlite3.Connection, user: str) -> dict[str, int]:
        """The erase of :meth:`forget`, inside the caller's transaction."""
        uid = self._user_id(user, create=False)
        if uid is None:
            return {table: 0 for table in (*USER_TABLES, "users")}
        counts = {
            table: int(
                db.execute(f"SELECT COUNT(*) FROM {table} WHERE user_id = ?", (uid,)).fetchone()[0]
            )
            for table in USER_TABLES
        }
        db.execute("DELETE FROM users WHERE id = ?", (uid,))  # cascades to every table
        counts["users"] = 1
        return counts

    def import_profile(self, user: str, profile: ProfileExport, replace: bool = False) -> int:
        """Load an export (of this or another name) as ``user``; returns preferences written.

        Ids are renumbered; superseded links inside the export are kept. One transaction:
        with ``replace`` the erase and the import commit together, so an import that fails
        part-way leaves the profile as it was (a StoreError says why).
        """
        try:
            written = self._import(user, profile, replace)
        except sqlite3.IntegrityError as error:
            raise StoreError(f"import for {user!r} refused, profile unchanged: {error}") from None
        if replace:  # the profile it replaced is erased: off the disk too
            self._scrub_log()
        return written

    def _import(self, user: str, profile: ProfileExport, replace: bool) -> int:
        written = 0
        with self._write() as db:
            if replace:
                self._erase(db, user)
            uid = self._user_id(user, create=True)
            new_ids: dict[int, int] = {}
            for pref in sorted(profile.preferences, key=lambda p: (p.valid_from, p.id)):
                if pref.valid_to is None:
                    old = db.execute(
                        "SELECT id FROM preferences WHERE user_id=? AND key=? AND valid_to IS NULL",
                        (uid, pref.key),
                    ).fetchone()
                    if old is not None:
                        db.execute(
                            "UPDATE preferences SET valid_to = ? WHERE id = ?",
                            (pref.valid_from, old[0]),
                        )
                new_ids[pref.id] = db.execute(
                    "INSERT INTO preferences(user_id, kind, key, value, words, source, "
                    "confidence, valid_from, valid_to, message_id, said_at) "
                    "VALUES (?,?,?,?,?,?,?,?,?,?,?)",
                    (uid, pref.kind, pref.key, _value_json(pref.value),
                     pref.words, pref.source, pref.confidence, pref.valid_from, pref.valid_to,
                     pref.message_id, pref.said_at),
                ).lastrowid  # fmt: skip
                db.executemany(
                    "INSERT OR IGNORE INTO preference_terms VALUES (?,?,?)",
                    [(new_ids[pref.id], uid, t) for t in self.terms_of(pref.value)],
                )
                self._history(db, uid, time.time(), "import", new_ids[pref.id], pref.words)
                written += 1
            for pref in profile.preferences:
                if pref.superseded_by in new_ids:
                    db.execute(
                        "UPDATE preferences SET superseded_by = ? WHERE id = ?",
                        (new_ids[pref.superseded_by], new_ids[pref.id]),
                    )
            for ex in profile.examples:
                db.execute(
                    "INSERT INTO examples(user_id, object, place, source, message_id, at) "
                    "VALUES (?,?,?,?,?,?)",
                    (uid, ex.object, ex.place, ex.source, ex.message_id, ex.at),
                )
            for text in profile.messages:
                db.execute(
                    "INSERT INTO messages(user_id, message_id, text, said_at) VALUES (?,?,?,?)",
                    (uid, "", text, profile.exported_at),
                )
        return written

    # --- reads ------------------------------------------------------------------------------

    def preferences(self, user: str, history: bool = False) -> list[Preference]:
        uid = self._user_id(user, create=False)
        if uid is None:
            return []
        where = "" if history else " AND valid_to IS NULL"
        rows = self.db.execute(
            f"SELECT * FROM preferences WHERE user_id = ?{where} ORDER BY id", (uid,)
        )
        return [_preference(row) for row in rows]

    def index_rows(self, user: str) -> list[tuple[int, str, float, float]]:
        """(id, kind, confidence, valid_from) of the person's active preferences, by id: what
        profiles/index.py holds of each, without decoding a value."""
        uid = self._user_id(user, create=False)
        if uid is None:
            return []
        return self.db.execute(
            "SELECT id, kind, confidence, valid_from FROM preferences "
            "WHERE user_id = ? AND valid_to IS NULL ORDER BY id",
            (uid,),
        ).fetchall()

    def active_terms(self, user: str) -> list[tuple[str, int]]:
        """(term, preference id) of the person's active preferences, by id within a term."""
        uid = self._user_id(user, create=False)
        if uid is None:
            return []
        return self.db.execute(
            "SELECT t.term, t.preference_id FROM preference_terms t "
            "JOIN preferences p ON p.id = t.preference_id "
            "WHERE t.user_id = ? AND p.valid_to IS NULL ORDER BY t.term, t.preference_id",
            (uid,),
        ).fetchall()

    def matched_terms(
        self, user: str, ids: Iterable[int], terms: Iterable[str]
    ) -> dict[int, list[str]]:
        """Which of ``terms`` each of ``ids`` is indexed under (the reasons it was found)."""
        uid = self._user_id(user, create=False)
        ids, terms = sorted(set(ids)), sorted(set(terms))
        out: dict[int, list[str]] = {pid: [] for pid in ids}
        if uid is None or not ids or not terms:
            return out
        for start in range(0, len(terms), MAX_SQL_TERMS):
            chunk = terms[start : start + MAX_SQL_TERMS]
            for pid, term in self.db.execute(
                "SELECT preference_id, term FROM preference_terms WHERE user_id = ? "
                f"AND preference_id IN ({','.join('?' * len(ids))}) "
                f"AND term IN ({','.join('?' * len(chunk))}) ORDER BY preference_id, term",
                (uid, *ids, *chunk),
            ):
                out[pid].append(term)
        return out

    def preferences_by_id(self, user: str, ids: Iterable[int]) -> list[Preference]:
        """The person's preferences of ``ids`` (another person's ids give nothing), by id."""
        uid = self._user_id(user, create=False)
        ids = sorted(set(ids))
        if uid is None or not ids:
            return []
        out: list[Preference] = []
        for start in range(0, len(ids), MAX_SQL_TERMS):
            chunk = ids[start : start + MAX_SQL_TERMS]
            marks = ",".join("?" * len(chunk))
            rows = self.db.execute(
                # "+user_id": look the rows up by id, not by scanning the person's index
                f"SELECT * FROM preferences WHERE +user_id = ? AND id IN ({marks}) ORDER BY id",
                (uid, *chunk),
            )
            out += [_preference(row) for row in rows]
        return out

    def vectors(self, user: str, ids: list[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(ids ascending, (n, DIM) matrix) of the person's active free-text preferences that
        have a vector (only ``ids``, when given)."""
        uid = self._user_id(user, create=False)
        rows: list[tuple[int, bytes]] = []
        if uid is not None:
            select = (
                "SELECT v.preference_id, v.vector FROM preference_vectors v "
                "JOIN preferences p ON p.id = v.preference_id AND p.valid_to IS NULL "
            )
            if ids is None:
                rows = self.db.execute(
                    select + "WHERE v.user_id = ? ORDER BY v.preference_id", (uid,)
                ).fetchall()
            wanted = sorted(ids or ())
            for start in range(0, len(wanted), MAX_SQL_TERMS):
                chunk = wanted[start : start + MAX_SQL_TERMS]
                rows += self.db.execute(
                    select + f"WHERE v.preference_id IN ({','.join('?' * len(chunk))}) "
                    "AND +v.user_id = ? ORDER BY v.preference_id",  # "+": by id, not by person
                    (*chunk, uid),
                ).fetchall()
        if not rows:
            return np.zeros(0, np.int64), np.zeros((0, DIM), np.float32)
        matrix = np.frombuffer(b"".join(row[1] for row in rows), np.float32)
        return np.array([row[0] for row in rows], np.int64), matrix.reshape(len(rows), DIM)

    def unembedded(self, user: str) -> list[tuple[int, str]]:
        """(id, words) of the person's active free-text preferences that have no vector yet."""
        uid = self._user_id(user, create=False)
        if uid is None:
            return []
        rows = self.db.execute(
            "SELECT p.id, p.words FROM preferences p LEFT JOIN preference_vectors v "
            "ON v.preference_id = p.id WHERE p.user_id = ? AND p.kind = ? "
            "AND p.valid_to IS NULL AND v.preference_id IS NULL ORDER BY p.id",
            (uid, EMBEDDED_KIND),
        )
        return [(int(row[0]), row[1]) for row in rows]

    def embed_missing(self, user: str) -> int:
        """Embed and store the person's free-text preferences written without a vector (an
        import, a store opened with no encoder, a database from before schema 4); returns
        how many. Nothing, when this store has no encoder."""
        embed = self._embed
        missing = self.unembedded(user) if embed is not None else []
        if embed is None or not missing:
            return 0
        vectors = embed([words for _, words in missing])  # before the write: it holds the lock
        with self._write() as db:
            uid = self._user_id(user, create=False)
            if uid is None:  # forgotten meanwhile
                return 0
            db.executemany(
                "INSERT OR REPLACE INTO preference_vectors(preference_id, user_id, vector) "
                "SELECT id, user_id, ? FROM preferences WHERE id = ? AND user_id = ?",
                [(_vector_blob(v), pid, uid) for (pid, _), v in zip(missing, vectors, strict=True)],
            )
        return len(missing)

    def examples(self, user: str) -> list[Example]:
        uid = self._user_id(user, create=False)
        if uid is None:
            return []
        rows = self.db.execute(
            "SELECT object, place, source, message_id, at FROM examples WHERE user_id = ? "
            "ORDER BY id",
            (uid,),
        )
        return [
            Example(object=r[0], place=r[1], source=r[2], message_id=r[3], at=r[4]) for r in rows
        ]

    def history(self, user: str) -> list[HistoryEntry]:
        uid = self._user_id(user, create=False)
        if uid is None:
            return []
        rows = self.db.execute(
            "SELECT at, action, preference_id, detail FROM history WHERE user_id = ? ORDER BY id",
            (uid,),
        )
        return [HistoryEntry(at=r[0], action=r[1], preference_id=r[2], detail=r[3]) for r in rows]

    def messages(self, user: str) -> list[str]:
        uid = self._user_id(user, create=False)
        if uid is None:
            return []
        rows = self.db.execute("SELECT text FROM messages WHERE user_id = ? ORDER BY id", (uid,))
        return [r[0] for r in rows]

    def export(self, user: str) -> ProfileExport:
        return ProfileExport(
            user=user,
            exported_at=time.time(),
            preferences=self.preferences(user, history=True),
            examples=self.examples(user),
            history=self.history(user),
            messages=self.messages(user),
        )

    def integrity_problems(self) -> list[str]:
        """Consistency checks beyond SQLite's own: empty when the database is sound."""
        problems = [r[0] for r in self.db.execute("PRAGMA integrity_check") if r[0] != "ok"]
        problems += [
            f"foreign key: {tuple(r)}" for r in self.db.execute("PRAGMA foreign_key_check")
        ]
        for row in self.db.execute(
            "SELECT user_id, key, COUNT(*) FROM preferences WHERE valid_to IS NULL "
            "GROUP BY user_id, key HAVING COUNT(*) > 1"
        ):
            problems.append(f"several active preferences for user {row[0]} key {row[1]!r}")
        for row in self.db.execute(
            "SELECT p.id FROM preferences p WHERE NOT EXISTS "
            "(SELECT 1 FROM history h WHERE h.preference_id = p.id)"
        ):
            problems.append(f"preference {row[0]} has no history entry")
        for row in self.db.execute(
            "SELECT id FROM preferences WHERE superseded_by IS NOT NULL AND valid_to IS NULL"
        ):
            problems.append(f"preference {row[0]} is superseded but still active")
        return problems


def _fields(op: Operation) -> dict:
    return {f: getattr(op, f) for f in op.__struct_fields__}


def _vector_blob(vector: np.ndarray) -> bytes:
    if vector.shape != (DIM,):
        raise StoreError(f"bad vector shape {vector.shape}: expected ({DIM},)")
    return np.asarray(vector, np.float32).tobytes()


def _value_json(value: PreferenceValue) -> str:
    return msgspec.json.encode(value).decode()


def _value(stored: str) -> PreferenceValue:
    return msgspec.json.decode(stored, type=PreferenceValue)


def _preference(row: sqlite3.Row) -> Preference:
    return Preference(
        id=row["id"],
        kind=row["kind"],
        key=row["key"],
        value=_value(row["value"]),
        words=row["words"],
        source=row["source"],
        confidence=row["confidence"],
        valid_from=row["valid_from"],
        valid_to=row["valid_to"],
        superseded_by=row["superseded_by"],
        message_id=row["message_id"],
        said_at=row["said_at"],
    )
