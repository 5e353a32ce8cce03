"""Inference from examples (tidying like TidyBot): seen object → receptacle, predict the rest.

TidyBot asks an LLM to summarise the seen placements into rules ("clothes go in the drawer")
and then applies them. Here the same idea runs on a small sentence encoder: every object is
seen through several *views* — its name, its head noun, a soft category and a soft function
(zero-shot against label words with all-MiniLM-L6-v2), its colour family, light or dark tone,
and material (parsed from the name, zero-shot when the name does not say) — and each view is
a nearest-neighbour rule over the seen examples. Which rule the person follows is decided by
leave-one-out accuracy on the seen examples themselves: the views that explain them best get
the weight, and their votes place the unseen objects. The nearest seen example by name alone
is the baseline (``nearest_example``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from bus.profile_messages import Placements, Scenario
from language.encoder import TextModel

# Zero-shot label banks: broad household knowledge, written independently of any scenario.
CATEGORY_LABELS = (
    "clothing", "shoes and footwear", "hats", "socks", "pants and trousers", "shirts and tops",
    "coats and jackets", "toys", "stuffed animals", "toy vehicles", "dolls and figures",
    "building toys", "games and puzzles", "food", "fruit", "vegetables", "snacks", "drinks",
    "dairy products", "canned food", "bread and baked goods", "spices and condiments",
    "dishes", "cutlery", "cups and glasses", "pots and pans", "kitchen utensils",
    "stationery", "pens and pencils", "paper products", "office supplies", "art supplies",
    "books", "magazines and newspapers", "music and movies", "electronics", "cables and chargers",
    "batteries", "audio equipment", "toiletries", "dental care", "hair care", "skin care",
    "shaving supplies", "cleaning supplies", "cleaning tools", "tools", "screws and nails",
    "garden tools", "sports equipment", "balls", "rackets and bats", "exercise equipment",
    "medicine", "jewelry", "decorations", "bedding", "towels", "containers", "recycling",
)  # fmt: skip
FUNCTION_LABELS = (
    "for writing", "for drawing and painting", "for cutting", "for cleaning", "for drinking",
    "for eating", "for cooking", "for reading", "for playing", "for wearing",
    "for charging devices", "for listening to music", "for watching movies",
    "for fixing and building things", "for gardening", "for exercise and sports",
    "for washing your body", "for brushing teeth", "for styling hair", "for sleeping",
    "for storing things", "for decorating", "for taking medicine", "for measuring",
    "for holding paper together", "for lighting",
)  # fmt: skip
MATERIAL_WORDS = {
    "plastic": "plastic", "glass": "glass", "metal": "metal", "aluminum": "metal",
    "aluminium": "metal", "tin": "metal", "steel": "metal", "iron": "metal", "copper": "metal",
    "paper": "paper", "cardboard": "paper", "carton": "paper", "wooden": "wood", "wood": "wood",
    "bamboo": "wood", "cotton": "fabric", "wool": "fabric", "linen": "fabric", "silk": "fabric",
    "denim": "fabric", "fleece": "fabric", "cloth": "fabric", "ceramic": "ceramic",
    "porcelain": "ceramic", "leather": "leather", "rubber": "rubber",
}  # fmt: skip
# colour word -> (family, tone); tone "" when the colour is neither light nor dark
COLOR_WORDS: dict[str, tuple[str, str]] = {
    "red": ("red", ""), "crimson": ("red", "dark"), "maroon": ("red", "dark"),
    "burgundy": ("red", "dark"), "scarlet": ("red", ""), "blue": ("blue", ""),
    "navy": ("blue", "dark"), "teal": ("blue", ""), "turquoise": ("blue", ""),
    "green": ("green", ""), "olive": ("green", "dark"), "lime": ("green", "light"),
    "yellow": ("yellow", ""), "golden": ("yellow", ""), "gold": ("yellow", ""),
    "mustard": ("yellow", ""), "black": ("black", "dark"), "charcoal": ("black", "dark"),
    "white": ("white", "light"), "ivory": ("white", "light"), "cream": ("white", "light"),
    "pink": ("pink", ""), "purple": ("purple", ""), "lavender": ("purple", "light"),
    "violet": ("purple", ""), "orange": ("orange", ""), "peach-colored": ("orange", "light"),
    "brown": ("brown", "dark"), "tan": ("brown", "light"), "beige": ("brown", "light"),
    "gray": ("gray", ""), "grey": ("gray", ""), "silver": ("gray", "light"),
}  # fmt: skip
TONE_MODIFIERS = {"light": "light", "pale": "light", "pastel": "light", "dark": "dark",
                  "deep": "dark", "hot": ""}  # fmt: skip

FUNCTION_TEMPERATURE = 0.1  # softmax over function-label similarities
VIEW_TEMPERATURE = 0.05  # softmax over per-receptacle similarities
SEMANTIC_VIEWS = ("name", "function", "concepts")
DISCRETE_VIEWS = ("color", "tone", "material")
DISCRETE_MIN_FIT = 0.5  # share of unseen objects an attribute rule must cover to be used
DISCRETE_GENERALITY = 0.2  # bonus for a rule with fewer values than examples
RECEPTACLE_NAME_FIT = 1.0  # receptacle names vote only when they explain every example


@dataclass(frozen=True)
class Attributes:
    color: str  # family, "" when the name names none
    tone: str  # "light" | "dark" | ""
    material: str  # from the words, "" when the name does not say
    head: str  # the name without colour and material words


def attributes(name: str) -> Attributes:
    """Colour, tone, material and head noun read off an object's name."""
    words = re.findall(r"[a-z][a-z'\-]*", name.lower())
    color = tone = material = ""
    rest: list[str] = []
    for i, word in enumerate(words):
        last = i == len(words) - 1
        if word in TONE_MODIFIERS and not last and words[i + 1] in COLOR_WORDS:
            tone = TONE_MODIFIERS[word] or tone
            continue
        if word in COLOR_WORDS and not last:  # an adjective: "navy sweater", not "orange"
            family, word_tone = COLOR_WORDS[word]
            color, tone = family, tone or word_tone
            continue
        if word in MATERIAL_WORDS and not last:
            material = MATERIAL_WORDS[word]
            continue
        rest.append(word)
    head = " ".join(rest) or name.lower()
    return Attributes(color, tone, material, head)


class TidyInference:
    """Answers scenarios; one instance holds the model and its label embeddings."""

    def __init__(self, model: TextModel) -> None:
        self.model = model
        self._cat = model.encode(list(CATEGORY_LABELS))
        self._fun = model.encode([f"something used {label}" for label in FUNCTION_LABELS])

    def kernels(self, objects: list[str]) -> dict[str, np.ndarray]:
        """Object-object similarity (n, n) per view; NaN where a view says nothing."""
        attrs = [attributes(o) for o in objects]
        names = self.model.encode(objects)
        phrased = self.model.encode([f"a {o}" for o in objects])
        function = _softmax(phrased @ self._fun.T / FUNCTION_TEMPERATURE)
        concepts = phrased @ np.concatenate([self._cat, self._fun]).T
        concepts = (concepts - concepts.mean(1, keepdims=True)) / concepts.std(1, keepdims=True)
        return {
            "name": names @ names.T,
            "function": _cosine(function),
            "concepts": _cosine(concepts),
            "color": _match([a.color for a in attrs]),
            "tone": _match([a.tone for a in attrs]),
            "material": _match([a.material for a in attrs]),
        }

    def answer(self, scenario: Scenario) -> Placements:
        return Placements(placements=self.place(scenario)[0])

    def place(self, scenario: Scenario) -> tuple[list[list[str]], str]:
        """Placements for the unseen objects, and the rule that placed them (``semantic``, or
        the attribute: ``color``, ``tone``, ``material``)."""
        receptacles = _check(scenario)
        seen = [(o, receptacles.index(r)) for o, r in scenario.seen_placements]
        unseen = list(scenario.unseen_objects)
        if not unseen:
            return [], "none"
        objects = [o for o, _ in seen] + unseen
        n_seen, k = len(seen), len(receptacles)
        labels = np.array([r for _, r in seen])
        views = self.kernels(objects)
        semantic = sum(_nearest(views[v], labels, k) for v in SEMANTIC_VIEWS) / len(SEMANTIC_VIEWS)
        rec_scores = self.model.encode(objects) @ self.model.encode(receptacles).T
        if _fit_of_scores(rec_scores[:n_seen], labels) >= RECEPTACLE_NAME_FIT:
            semantic = (semantic + _softmax(rec_scores[n_seen:] / VIEW_TEMPERATURE)) / 2
        rule, best_fit, best_vote = "semantic", DISCRETE_MIN_FIT, None
        for name in DISCRETE_VIEWS:
            fit, vote = _discrete_rule(views[name], labels, k)
            if vote is not None and fit > best_fit:
                rule, best_fit, best_vote = name, fit, vote
        total = (
            semantic if best_vote is None else np.where(np.isnan(best_vote), semantic, best_vote)
        )
        choice = np.asarray(total).argmax(axis=1)
        placed = [[o, receptacles[int(c)]] for o, c in zip(unseen, choice, strict=True)]
        return placed, rule


def nearest_example(model: TextModel, scenario: Scenario) -> Placements:
    """The baseline: each unseen object goes where its nearest seen example (by name) went."""
    _check(scenario)
    if not scenario.unseen_objects:
        return Placements(placements=[])
    seen = model.encode([o for o, _ in scenario.seen_placements])
    unseen = model.encode(list(scenario.unseen_objects))
    nearest = (unseen @ seen.T).argmax(axis=1)
    return Placements(
        placements=[
            [o, scenario.seen_placements[int(j)][1]]
            for o, j in zip(scenario.unseen_objects, nearest, strict=True)
        ]
    )


def _check(scenario: Scenario) -> list[str]:
    receptacles = list(scenario.receptacles)
    if not receptacles:
        raise ValueError("bad scenario: no receptacles")
    if not scenario.seen_placements:
        raise ValueError("bad scenario: no seen placements to learn from")
    for i, pair in enumerate(scenario.seen_placements):
        if len(pair) != 2:
            raise ValueError(f"bad seen_placements[{i}] {pair!r}: want [object, receptacle]")
        if pair[1] not in receptacles:
            raise ValueError(
                f"bad seen_placements[{i}]: receptacle {pair[1]!r} is not in receptacles"
            )
    return receptacles


def _cosine(vectors: np.ndarray) -> np.ndarray:
    unit = vectors / np.linalg.norm(vectors, axis=1, keepdims=True).clip(1e-9)
    return unit @ unit.T


def _match(values: list[str]) -> np.ndarray:
    """1 where two objects share a (non-empty) value, 0 where they differ, NaN if unknown."""
    n = len(values)
    out = np.full((n, n), np.nan)
    for i in range(n):
        for j in range(n):
            if values[i] and values[j]:
                out[i, j] = float(values[i] == values[j])
    return out


def _nearest(kernel: np.ndarray, labels: np.ndarray, k: int) -> np.ndarray:
    """(n_unseen, k) vote: softmax over each receptacle's most similar seen example."""
    n_seen = len(labels)
    sims = np.nan_to_num(kernel[n_seen:, :n_seen], nan=-1.0)
    scores = np.full((sims.shape[0], k), -1.0)
    for r in range(k):
        members = labels == r
        if members.any():
            scores[:, r] = sims[:, members].max(axis=1)
    return _softmax(scores / VIEW_TEMPERATURE)


def _fit_of_scores(scores: np.ndarray, labels: np.ndarray) -> float:
    best = scores.argmax(axis=1)
    return float(np.mean(best == labels))


def _discrete_rule(
    kernel: np.ndarray, labels: np.ndarray, k: int
) -> tuple[float, np.ndarray | None]:
    """A value → receptacle rule (colour, tone, material) from a 0/1/NaN match kernel.

    Fit: the seen examples must all have a value and no value may go to two receptacles;
    then the share of unseen objects whose value was seen says how well the rule carries
    over. Unseen objects with an unseen value get a uniform vote.
    """
    n_seen = len(labels)
    n = kernel.shape[0]
    defined = ~np.isnan(np.diag(kernel)) if n else np.array([])
    if not defined[:n_seen].all():
        return 0.0, None
    groups: list[int] = []  # representative seen index per value
    for j in range(n_seen):
        rep = next((g for g in groups if kernel[j, g] == 1.0), None)
        if rep is None:
            groups.append(j)
        elif labels[rep] != labels[j]:
            return 0.0, None  # one value, two receptacles: not this rule
    if len(groups) < 2 or len(set(labels[groups].tolist())) < 2:
        return 0.0, None  # one value explains nothing
    vote = np.full((n - n_seen, k), np.nan)
    covered = 0
    for i in range(n_seen, n):
        rep = next((g for g in groups if kernel[i, g] == 1.0), None)
        if rep is not None:
            vote[i - n_seen] = np.eye(k)[labels[rep]]
            covered += 1
    coverage = covered / (n - n_seen)
    generality = 1.0 - len(groups) / n_seen  # fewer values than examples: a real rule
    return coverage + DISCRETE_GENERALITY * generality, vote


def _softmax(x: np.ndarray) -> np.ndarray:
    x = x - x.max(axis=1, keepdims=True)
    e = np.exp(x)
    return e / e.sum(axis=1, keepdims=True)
