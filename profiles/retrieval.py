"""Retrieval: for an instruction and a scene, the active preferences that apply, ranked.

Each preference is indexed by the terms it is about ("color:red", "object:apple",
"region:top_left", words of free text); the instruction and the scene give the query terms,
so even 100,000 preferences cost one indexed lookup. Preferences that bear on every request
(handedness, style, name, confirmation, constraints) are always candidates. Candidates are
scored by the terms they meet, their kind and confidence; the best free-text candidates
also by how close (all-MiniLM-L6-v2) the person's words are to the instruction.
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
from bus.profile_messages import Preference, Retrieved, SceneItem
from language.encoder import TextModel
from profiles.store import ProfileStore

ALWAYS_KINDS = ("handedness", "style", "name", "confirmation", "constraint")
TERM_WEIGHT = {"object": 1.0, "color": 0.8, "shape": 0.6, "category": 0.7, "region": 0.5,
               "receptacle": 0.5, "word": 0.3}  # fmt: skip
KIND_PRIOR = {"constraint": 0.6, "placement": 0.4, "favourite": 0.3, "confirmation": 0.35,
              "handedness": 0.25, "style": 0.2, "name": 0.1, "free_text": 0.1}  # fmt: skip
SCENE_FACTOR = 0.5  # a term met only through the scene counts this much of a mentioned one
CONFIDENCE_WEIGHT = 0.2
SEMANTIC_WEIGHT = 0.5
SEMANTIC_TOP = 8  # free-text candidates re-ranked by the text model (one batched encode)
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


def retrieve(
    store: ProfileStore,
    user: str,
    instruction: str,
    scene: list[SceneItem],
    limit: int = 10,
    model: TextModel | None = None,
) -> list[Retrieved]:
    terms = query_terms(instruction, scene)
    favourite = "favourite" in instruction.lower() or "favorite" in instruction.lower()
    kinds = (*ALWAYS_KINDS, "favourite") if favourite else ALWAYS_KINDS
    scored: list[tuple[float, Preference, list[str]]] = []
    for pref, matched in store.candidates(user, terms, kinds):
        score = KIND_PRIOR.get(pref.kind, 0.0) + CONFIDENCE_WEIGHT * pref.confidence
        reasons = []
        for term in matched:
            field, _, value = term.partition(":")
            score += TERM_WEIGHT.get(field, 0.3) * terms[term]
            where = "instruction" if terms[term] >= 1.0 else "scene"
            reasons.append(f"{field} {value} in the {where}")
        if pref.kind == "favourite" and favourite:
            score += FAVOURITE_BONUS
            reasons.append("the instruction names a favourite")
        if not matched and pref.kind in ALWAYS_KINDS:
            reasons.append(f"a {pref.kind} preference applies to every request")
        scored.append((score, pref, reasons))
    scored.sort(key=lambda s: (-s[0], -s[1].valid_from))
    free = [i for i, (_, pref, _) in enumerate(scored) if pref.kind == "free_text"]
    if model is not None and free:
        # structured preferences are matched by their terms; free text by its meaning
        chosen = free[:SEMANTIC_TOP]
        sims = model.similarity([instruction], [scored[i][1].words for i in chosen])[0]
        for i, sim in zip(chosen, sims, strict=True):
            score, pref, reasons = scored[i]
            bonus = SEMANTIC_WEIGHT * float(np.clip(sim, 0.0, 1.0))
            scored[i] = (score + bonus, pref, [*reasons, f"close in meaning ({sim:.2f})"])
        scored.sort(key=lambda s: (-s[0], -s[1].valid_from))
    return [
        Retrieved(preference=pref, score=round(score, 4), reasons=reasons)
        for score, pref, reasons in scored[:limit]
    ]
