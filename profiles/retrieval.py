"""Retrieval: for an instruction and a scene, the active preferences that apply, ranked.

Each preference is indexed by the terms it is about ("color:red", "object:apple",
"region:top_left", words of free text); the instruction and the scene give the query terms,
so even 100,000 preferences cost one indexed lookup. Preferences that bear on every request
(handedness, style, name, confirmation, constraints) are always candidates, and so are the
free-text preferences closest in meaning to the instruction (all-MiniLM-L6-v2; their
vectors were computed when they were written); both are searched in memory, per person
(profiles/index.py). Candidates are scored by the terms they meet, their kind and
confidence, and free text also by that closeness.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from bus import vocab
from bus.preference_values import (
    Careful,
    Constraint,
    Favourite,
    FreeText,
    KeepClear,
    NoStackOn,
    NoTouch,
    Placement,
    PreferenceValue,
)
from bus.profile_messages import Retrieved, SceneItem
from language.encoder import TextModel
from profiles.index import KIND_CODE, KINDS, UserIndex
from profiles.store import ProfileStore

ALWAYS_KINDS = ("handedness", "style", "name", "confirmation", "constraint")
TERM_WEIGHT = {"object": 1.0, "color": 0.8, "shape": 0.6, "category": 0.7, "region": 0.5,
               "receptacle": 0.5, "word": 0.3}  # fmt: skip
OTHER_TERM_WEIGHT = 0.3  # a term of a field not in TERM_WEIGHT
KIND_PRIOR = {"constraint": 0.6, "placement": 0.4, "favourite": 0.3, "confirmation": 0.35,
              "handedness": 0.25, "style": 0.2, "name": 0.1, "free_text": 0.1}  # fmt: skip
SCENE_FACTOR = 0.5  # a term met only through the scene counts this much of a mentioned one
PRIOR_BY_CODE = np.array([KIND_PRIOR.get(kind, 0.0) for kind in KINDS])  # by index.KIND_CODE
CONFIDENCE_WEIGHT = 0.2
SEMANTIC_WEIGHT = 0.5
SEMANTIC_TOP = 8  # free-text preferences closest in meaning that join the candidates
SEMANTIC_FLOOR = 0.3  # ... when at least this close (cosine); nearer noise than meaning below
FAVOURITE_BONUS = 1.0  # the instruction says "favourite"


def preference_terms(value: PreferenceValue) -> list[str]:
    """What a preference is about, for the index (the store calls this on every write)."""
    terms: list[str] = []

    def add_object(name: str) -> None:
        terms.append(f"object:{name}")
        terms.extend(f"color:{c}" for c in vocab.find_colors(name))
        terms.extend(f"shape:{s}" for s in vocab.find_shapes(name))

    match value:
        case Placement(subject=subject, target=target):
            for field, named in subject.fields().items():
                if field == "object":
                    add_object(named)
                else:
                    terms.append(f"{field}:{named}")
            if target.region is not None:
                terms.append(f"region:{target.region}")
            if target.receptacle is not None:
                terms.append(f"receptacle:{target.receptacle.split()[-1]}")
        case Favourite(object=str(name)):
            add_object(name)
        case Favourite(attribute=str(attribute), value=str(named)):
            terms.append(f"{attribute}:{named}")
        case Constraint(rule=NoTouch(object=name) | Careful(object=name) | NoStackOn(object=name)):
            add_object(name)
        case Constraint(rule=KeepClear(region=region)):
            terms.append(f"region:{region}")
        case FreeText(text=text):
            terms.extend(f"word:{w}" for w in vocab.content_words(text))
    return terms


def term_weight(term: str) -> float:
    """How much meeting ``term`` ("color:red") counts, by its field."""
    return TERM_WEIGHT.get(term.partition(":")[0], OTHER_TERM_WEIGHT)


def names_favourite(instruction: str) -> bool:
    """The instruction asks for a favourite ("my favourite mug"): favourites join the
    candidates and earn FAVOURITE_BONUS."""
    low = instruction.lower()
    return "favourite" in low or "favorite" in low


def query_terms(instruction: str, scene: Iterable[SceneItem]) -> dict[str, float]:
    """Terms of the instruction (weight 1) and of the scene (weight SCENE_FACTOR)."""
    terms: dict[str, float] = {}

    def put(term: str, weight: float) -> None:
        terms[term] = max(terms.get(term, 0.0), weight)

    text = instruction.lower()
    for c in vocab.find_colors(text):
        put(f"color:{c}", 1.0)
    for s in vocab.find_shapes(text):
        put(f"shape:{s}", 1.0)
    for c in vocab.find_categories(text):
        put(f"category:{c}", 1.0)
    for o in vocab.find_objects(text):
        put(f"object:{o}", 1.0)
    region = vocab.find_region(text)
    if region:
        put(f"region:{region}", 1.0)
    for r in vocab.RECEPTACLES:
        if r in text:
            put(f"receptacle:{r}", 1.0)
    for w in vocab.content_words(text):
        put(f"word:{w}", 1.0)
    for item in scene:
        name = item.name.lower()
        put(f"object:{name}", SCENE_FACTOR)
        for field in ("color", "shape", "category"):
            value = getattr(item, field)
            if value:
                put(f"{field}:{value}", SCENE_FACTOR)
        for c in vocab.find_colors(name):
            put(f"color:{c}", SCENE_FACTOR)
        if item.color and item.shape:
            put(f"object:{item.color} {item.shape}", SCENE_FACTOR)
            put(f"object:{item.color} block", SCENE_FACTOR)
    return terms


def full_scan(
    store: ProfileStore, user: str, instruction: str, scene: list[SceneItem]
) -> list[tuple[float, int]]:
    """(score, id) of every active preference, best first: each read from the store, decoded
    and scored by its terms as ``retrieve`` scores it without the encoder. The reference the
    index is tested against, and the bench's baseline."""
    terms = query_terms(instruction, scene)
    favourite = names_favourite(instruction)
    scored = []
    for pref in store.preferences(user):
        score = KIND_PRIOR.get(pref.kind, 0.0) + CONFIDENCE_WEIGHT * pref.confidence
        score += sum(
            term_weight(t) * terms[t] for t in set(preference_terms(pref.value)) if t in terms
        )
        if favourite and pref.kind == "favourite":
            score += FAVOURITE_BONUS
        scored.append((score, pref.valid_from, pref.id))
    scored.sort(reverse=True)
    return [(score, pid) for score, _, pid in scored]


def retrieve(
    store: ProfileStore,
    index: UserIndex,
    user: str,
    instruction: str,
    scene: list[SceneItem],
    limit: int = 10,
    model: TextModel | None = None,
) -> list[Retrieved]:
    """The ``limit`` best of the person's active preferences (``index``, theirs) for
    ``instruction`` in ``scene``; by meaning too when given the encoder. Every candidate is
    scored exactly, in numpy; only the ``limit`` kept are read from the store."""
    terms = query_terms(instruction, scene)
    weights = {t: term_weight(t) * w for t, w in terms.items()}
    favourite = names_favourite(instruction)
    kinds = (*ALWAYS_KINDS, "favourite") if favourite else ALWAYS_KINDS
    by_terms = index.term_scores(weights)
    candidate = (by_terms > 0) | index.kind_rows(kinds)
    sims = None
    if model is not None and index.has_vectors():
        query = model.encode([instruction], cache=False)[0]  # the person's words: not kept
        sims = index.similarities(query)
        candidate[index.closest_rows(sims, SEMANTIC_TOP, SEMANTIC_FLOOR)] = True
    rows = np.flatnonzero(candidate & index.alive)
    codes, confidence, valid_from = index.columns(rows)
    scores = by_terms[rows] + PRIOR_BY_CODE[codes] + CONFIDENCE_WEIGHT * confidence
    if favourite:
        scores += FAVOURITE_BONUS * (codes == KIND_CODE["favourite"])
    meaning = index.meaning(rows, sims) if sims is not None else np.full(len(rows), np.nan)
    scores += SEMANTIC_WEIGHT * np.nan_to_num(np.clip(meaning, 0.0, 1.0))
    order = np.lexsort((-valid_from, -scores))[:limit]  # best first; the newer of a tie
    kept = [int(pid) for pid in index.ids(rows[order])]
    prefs = {p.id: p for p in store.preferences_by_id(user, kept)}
    matched = store.matched_terms(user, kept, terms)
    out = []
    for i, pid in zip(order, kept, strict=True):
        kind, reasons = KINDS[codes[i]], []
        for term in matched[pid]:
            field, _, value = term.partition(":")
            where = "instruction" if terms[term] >= 1.0 else "scene"
            reasons.append(f"{field} {value} in the {where}")
        if kind == "favourite" and favourite:
            reasons.append("the instruction names a favourite")
        if not matched[pid] and kind in ALWAYS_KINDS:
            reasons.append(f"a {kind} preference applies to every request")
        if not np.isnan(meaning[i]):
            reasons.append(f"close in meaning ({meaning[i]:.2f})")
        out.append(Retrieved(preference=prefs[pid], score=round(float(scores[i]), 4),
                             reasons=reasons))  # fmt: skip
    return out
