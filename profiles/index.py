"""What retrieval searches, held in memory per person: the terms, kinds, confidences and
ages of their active preferences, and the vectors of their free-text ones.

SQLite keeps all of it durably (``preference_terms``; ``preference_vectors``, each free-text
preference embedded once, when it is written); this is the same data laid out for one
query to be a few numpy operations: term postings summed by ``bincount``, every free-text
vector compared in one matrix-vector product, exact (at 100,000 preferences that is a few
milliseconds on 2 cores, so an approximate index would buy nothing but recall loss; and
Python's sqlite3 here cannot load extensions such as sqlite-vec). A person's index is
loaded on their first search, follows their writes, and is dropped when they are
forgotten: nothing of one person is in another's search, or in memory after a forget.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from bus.preference_values import KIND_OF
from bus.profile_messages import Preference
from language.encoder import DIM
from profiles.store import EMBEDDED_KIND, ProfileStore

KINDS: tuple[str, ...] = tuple(KIND_OF.values())
KIND_CODE: dict[str, int] = {kind: i for i, kind in enumerate(KINDS)}
RELOAD_DEAD_SHARE = 0.5  # closed rows beyond this share of the index: load it afresh


class _Column:
    """A numpy array that grows by doubling, so appending rows is amortised O(1)."""

    def __init__(self, dtype: type, width: int = 0) -> None:
        self._data = np.zeros((16, width) if width else 16, dtype)
        self.n = 0

    def append(self, rows: np.ndarray) -> None:
        if self.n + len(rows) > len(self._data):
            grown = np.zeros((max(2 * len(self._data), self.n + len(rows)), *self._data.shape[1:]),
                             self._data.dtype)  # fmt: skip
            grown[: self.n] = self._data[: self.n]
            self._data = grown
        self._data[self.n : self.n + len(rows)] = rows
        self.n += len(rows)

    @property
    def values(self) -> np.ndarray:
        return self._data[: self.n]


class UserIndex:
    """One person's active preferences, one row each in append order. Ids only grow
    (SQLite's rowids), so the rows stay sorted by id; a closed preference is marked dead in
    place and its row kept, so a row's position never changes and the term postings and
    vectors can name rows by position."""

    def __init__(self) -> None:
        self._ids, self._kinds = _Column(np.int64), _Column(np.int8)
        self._confidence, self._valid_from = _Column(np.float64), _Column(np.float64)
        self._alive = _Column(np.bool_)
        self._postings: dict[str, list[int]] = {}  # term -> rows
        self._posting_arrays: dict[str, np.ndarray] = {}  # the same, as arrays, built on use
        self._vectors, self._vector_rows = _Column(np.float32, DIM), _Column(np.int64)
        self._vector_of_row = _Column(np.int64)  # per row, its vector's position; -1: none
        self.dead = 0

    def __len__(self) -> int:
        return self._ids.n - self.dead

    def last_id(self) -> int:
        return int(self._ids.values[-1]) if self._ids.n else 0

    def add(self, rows: list[tuple[int, str, float, float]], terms: list[tuple[str, int]],
            vectors: tuple[np.ndarray, np.ndarray]) -> None:  # fmt: skip
        """Preferences written after every one held: (id, kind, confidence, valid_from)
        rows, their (term, id) postings and their free-text (ids, matrix)."""
        if not rows:
            return
        ids = np.array([r[0] for r in rows], np.int64)
        if np.any(np.diff(ids) <= 0) or (self._ids.n and ids[0] <= self.last_id()):
            raise ValueError(f"index: ids {ids[:3]}... are not ascending after {self.last_id()}")
        first = self._ids.n
        self._ids.append(ids)
        self._kinds.append(np.array([KIND_CODE[r[1]] for r in rows], np.int8))
        self._confidence.append(np.array([r[2] for r in rows], np.float64))
        self._valid_from.append(np.array([r[3] for r in rows], np.float64))
        self._alive.append(np.ones(len(rows), np.bool_))
        self._vector_of_row.append(np.full(len(rows), -1, np.int64))
        row_of = {int(pid): first + k for k, pid in enumerate(ids)}
        for term, pid in terms:
            self._postings.setdefault(term, []).append(row_of[pid])
            self._posting_arrays.pop(term, None)
        vector_ids, matrix = vectors
        if len(vector_ids):
            rows_of_vectors = np.array([row_of[int(pid)] for pid in vector_ids], np.int64)
            self._vector_of_row.values[rows_of_vectors] = self._vectors.n + np.arange(
                len(rows_of_vectors)
            )
            self._vectors.append(matrix)
            self._vector_rows.append(rows_of_vectors)

    def close(self, ids: list[int]) -> None:
        """Preferences no longer active (superseded or removed)."""
        rows, hit = _positions(self._ids.values, ids)
        rows = rows[hit][self._alive.values[rows[hit]]]
        self._alive.values[rows] = False
        self.dead += len(rows)

    def needs_reload(self) -> bool:
        return self.dead > RELOAD_DEAD_SHARE * max(1, self._ids.n)

    # --- queries: rows in, rows out; ``ids`` turns rows into preference ids ----------------

    def term_scores(self, weights: dict[str, float]) -> np.ndarray:
        """Per row, the summed weight of the terms of ``weights`` it is indexed under."""
        rows, each = [], []
        for term, weight in weights.items():
            posting = self._posting_arrays.get(term)
            if posting is None and term in self._postings:
                posting = self._posting_arrays[term] = np.array(self._postings[term], np.int64)
            if posting is not None:
                rows.append(posting)
                each.append(np.full(len(posting), weight))
        if not rows:
            return np.zeros(self._ids.n)
        return np.bincount(np.concatenate(rows), np.concatenate(each), minlength=self._ids.n)

    def kind_rows(self, kinds: Iterable[str]) -> np.ndarray:
        """A mask of the rows of ``kinds``."""
        return np.isin(self._kinds.values, [KIND_CODE[k] for k in kinds if k in KIND_CODE])

    @property
    def alive(self) -> np.ndarray:
        return self._alive.values

    def ids(self, rows: np.ndarray) -> np.ndarray:
        return self._ids.values[rows]

    def columns(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(kind codes, confidences, valid_froms) of ``rows``; a code indexes KINDS."""
        return (
            self._kinds.values[rows],
            self._confidence.values[rows],
            self._valid_from.values[rows],
        )

    def has_vectors(self) -> bool:
        return bool(self._alive.values[self._vector_rows.values].any())

    def similarities(self, query: np.ndarray) -> np.ndarray:
        """Per vector held, the cosine similarity of its free text to ``query`` (a unit
        vector); -inf for a closed preference's."""
        sims = self._vectors.values @ query
        sims[~self._alive.values[self._vector_rows.values]] = -np.inf
        return sims

    def closest_rows(self, sims: np.ndarray, k: int, floor: float) -> np.ndarray:
        """The rows of the ``k`` highest ``sims`` (from ``similarities``) that reach ``floor``."""
        k = min(k, len(sims))
        if k < 1:
            return np.zeros(0, np.int64)
        top = np.argpartition(-sims, k - 1)[:k]
        return self._vector_rows.values[top[sims[top] >= floor]]

    def meaning(self, rows: np.ndarray, sims: np.ndarray) -> np.ndarray:
        """The similarity in ``sims`` of each of ``rows`` (nan: a row with no vector)."""
        at = self._vector_of_row.values[rows]
        return np.where(at >= 0, sims[np.maximum(at, 0)] if len(sims) else np.nan, np.nan)

    def vector_ids(self) -> np.ndarray:
        """The ids of the active free-text preferences held with a vector."""
        rows = self._vector_rows.values
        return self._ids.values[rows[self._alive.values[rows]]]


def _positions(sorted_ids: np.ndarray, ids: Iterable[int]) -> tuple[np.ndarray, np.ndarray]:
    """Where each of ``ids`` sits in ``sorted_ids``, and whether it is there at all."""
    wanted = np.asarray(ids, np.int64)
    if not len(sorted_ids):
        return np.zeros(len(wanted), np.int64), np.zeros(len(wanted), np.bool_)
    at = np.minimum(np.searchsorted(sorted_ids, wanted), len(sorted_ids) - 1)
    return at, sorted_ids[at] == wanted


class ProfileIndex:
    """Every person's UserIndex, loaded on demand from the store. Not thread-safe: the
    engine calls it under its lock."""

    def __init__(self, store: ProfileStore) -> None:
        self.store = store  # its terms and its encoder are the index's too
        self._users: dict[str, UserIndex] = {}

    def of(self, user: str) -> UserIndex:
        """The person's index; a free-text preference written without a vector (an import,
        a store opened with no encoder, a database from before schema 4) is embedded and
        stored first."""
        index = self._users.get(user)
        if index is None or index.needs_reload():
            self.store.embed_missing(user)
            index = UserIndex()
            index.add(self.store.index_rows(user), self.store.active_terms(user),
                      self.store.vectors(user))  # fmt: skip
            if len(index):  # nobody's name, however many are asked for, is held for nothing
                self._users[user] = index
            else:
                self._users.pop(user, None)
        return index

    def changed(self, user: str, prefs: list[Preference]) -> None:
        """Follow one write: ``prefs`` are the preferences it closed or made."""
        index = self._users.get(user)
        if index is None:
            return
        index.close([p.id for p in prefs if p.valid_to is not None])
        made = sorted((p for p in prefs if p.valid_to is None), key=lambda p: p.id)
        if made and index.last_id() >= made[0].id:  # a rowid SQLite gave out again
            self.drop(user)
            return
        index.add(
            [(p.id, p.kind, p.confidence, p.valid_from) for p in made],
            [(term, p.id) for p in made for term in self.store.terms_of(p.value)],
            self.store.vectors(user, [p.id for p in made if p.kind == EMBEDDED_KIND]),
        )

    def drop(self, user: str) -> None:
        """Forget the person's index in memory (their rows leave with the store's erase)."""
        self._users.pop(user, None)

    def users(self) -> list[str]:
        """Whose indexes are held now (what a forget must not leave)."""
        return list(self._users)
