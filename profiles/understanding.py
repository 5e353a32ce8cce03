"""A person's message → preference operations (add, supersede, remove).

Two readers. The learned one (profiles.extraction_model, the default): two small heads over
all-MiniLM-L6-v2's word states say what the message does to the profile and mark the spans
its value is read from, trained on generated statements (profiles.statements) and chosen on
held-out writers. The rules (``extract_rules``, the bench's baseline): patterns read the
structure (who, what, where: "red stuff goes top left" → placement of colour=red at
top_left); the encoder decides what they cannot: whether a sentence states a standing
preference at all (nearest prototypes, written apart from the labelled test set), and which
category an unfamiliar noun names ("crockery" → dishes). A message that states no
preference ("put the red block in the corner", "what is on the table?") yields no
operation. Corrections ("actually, from now on …") supersede; "forget that …" removes.
Every reading builds its typed value (bus.preference_values); the value's class is the kind.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import msgspec
import numpy as np

from bus import vocab
from bus.preference_values import (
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
    PreferenceValue,
    Style,
    Subject,
    Target,
    kind_of,
)
from bus.profile_messages import Operation
from language.encoder import TextModel
from profiles.extraction_model import ExtractionModel, decode, free_key, placement_key
from profiles.statements import words

PREFERENCE_MIN_SIM = 0.45  # nearest preference prototype must be at least this similar …
PREFERENCE_MARGIN = 0.02  # … and beat the nearest non-preference prototype by this much
CATEGORY_MIN_SIM = 0.55  # an unknown subject noun maps to a category above this similarity
LEARNED_MIN_P = 0.8  # the learned reading's class probability under which the rules decide
RULES_SEVERAL = 2  # the rules reading this many operations in one message add theirs
RULE_CONFIDENCE = 0.9
MODEL_CONFIDENCE = 0.6

PROTOTYPES: dict[str, tuple[str, ...]] = {
    "preference": (
        "I like things arranged neatly",
        "I prefer my workspace uncluttered",
        "I care a lot about keeping the table tidy",
        "I want my desk organised by the evening",
        "it matters to me that fragile things are handled gently",
        "I am allergic to peanuts so keep nuts away",
        "I would rather you work slowly and carefully",
        "I hate it when things are piled up",
        "I always want the heavy things at the back",
        "my preference is for the lights to stay on",
        "I enjoy seeing the table symmetrical",
        "I tend to keep my keys near the door",
    ),
    "none": (
        "put the red block in the top left corner",
        "pick up the apple",
        "move the cup next to the plate",
        "stack the blue block on the green one",
        "tidy up the table",
        "what colour is the block on the left?",
        "where is the banana?",
        "how many objects are on the table?",
        "can you see the teddy bear?",
        "thanks, that was great",
        "hello there",
        "the apple is red",
        "I am tired today",
        "it is raining outside",
        "that looks good",
        "undo that",
        "stop",
        "what did you just do?",
        "is the bowl empty?",
        "push the ball to the centre",
        "good morning robot",
        "the table is a mess",
    ),
}

_QUESTION_START = re.compile(
    r"^(what|where|which|who|why|how)\b|^(is|are|was|were|do|does|did|can|could|have|has) "
    r"(you|i|we|it|the|there|my|this|that)\b"
)
_IMPERATIVE = re.compile(r"^(please )?(put|move|place|pick|grab|give|bring|stack|push|hand|take)\b")
_CORRECTION = re.compile(
    r"\b(actually|from now on|instead|changed my mind|change of plan|^rather|scratch that|"
    r"correction|i meant|on second thought|now i want|these days|nowadays|not anymore|"
    r"any ?more|no longer)\b"
)
_REMOVE = re.compile(
    r"^(?:please |ok |okay |and |also )?(?:forget|never ?mind|disregard|drop|remove|delete|"
    r"ignore|cancel|scrap|undo|erase|clear)\b(?: (?:that|about|the fact that|what i said about|"
    r"my preference (?:for|about)|the rule (?:about|for)|where))*\s*(?P<rest>.*)$"
)
_NO_LONGER = re.compile(
    r"\bi (?:no longer|don't|do not) (?:like|love|care about|mind where|care where)\b(?P<rest>.*)"
)
# a placement said with its verb negated is not a placement: "reds don't go top left" is no
# rule about where reds go; it is kept as the person's words, never acted on as its opposite
_NEGATED = re.compile(r"\b(never|not|no longer|nowhere)\b|n't\b")
# ... and said as ended ("cylinders no longer go in the bin") it removes the rule
_STOPPED = re.compile(r"\b(no longer|not anymore|any ?more)\b")
_STANDING = re.compile(
    r"\b(always|from now on|in future|in the future|by default|whenever|every time|each time|"
    r"should|belongs?|goes|go|lives?|live|stays?|keep|kept|usually|my rule|rule|i (?:like|want|"
    r"prefer|would like)|henceforth|from here on|where .* belong|home for|place for|"
    r"are to go|have to go|must go|need to go)\b"
)
_GENERIC_SUBJECT = re.compile(
    r"\b(all|any|every|anything|everything|each)\b|"
    r"\b[a-z]+ (stuff|things|ones|items|objects|blocks|pieces|toys|fruit)\b|s\b"
)
_TARGET_RECEPTACLE = re.compile(
    r"\b(?:in|into|inside|on|onto|to)\s+(?:the\s+|my\s+|a\s+)?"
    r"(?P<name>(?:[a-z]+\s+)?(?:bin|tray|basket|box|bowl|drawer|shelf|crate|tub))\b"
)
_NAME = re.compile(
    r"\b(?:call me|my name is|my name's|i go by|you can call me|i'm called|i am called|"
    r"refer to me as|address me as|name's|just call me)\s+(?P<name>[A-Za-z][A-Za-z'\-]*)"
)
_NAME_NOT = frozenset({"a", "an", "the", "not", "by", "that", "it", "you", "me", "whatever"})
NUMBER_WORDS = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5}

Found = tuple[str, PreferenceValue]  # (the slot's key, the value a rule read)


@dataclass(frozen=True)
class Clause:
    text: str  # lower case, normalised
    original: str
    op: str  # "add" | "supersede" | "remove"
    source: str  # "stated" | "correction"
    said: str = ""  # lower case, before correction words were taken out


class Understanding:
    """``extract(text)`` → operations; holds the model and the prototype embeddings."""

    def __init__(self, model: TextModel, learned: ExtractionModel | str | None = "shipped") -> None:
        """``learned``: the learned extraction's heads (profiles.extraction_model); "shipped"
        loads profiles/extraction_checkpoint, None reads with the rules alone."""
        self.model = model
        self.learned = ExtractionModel.load() if learned == "shipped" else learned
        self._labels = [label for label, texts in PROTOTYPES.items() for _ in texts]
        self._protos = model.encode([t for texts in PROTOTYPES.values() for t in texts])
        self._categories = list(vocab.CATEGORIES) + list(vocab.CATEGORY_ALIASES)
        self._category_vecs = model.encode(self._categories)

    # --- the model's part -----------------------------------------------------------------

    def preference_scores(self, text: str) -> tuple[float, float]:
        """(nearest preference prototype, nearest non-preference prototype) similarity."""
        sims = self._protos @ self.model.encode([text], cache=False)[0]
        pref = max(s for s, label in zip(sims, self._labels, strict=True) if label != "none")
        none = max(s for s, label in zip(sims, self._labels, strict=True) if label == "none")
        return float(pref), float(none)

    def states_preference(self, text: str) -> bool:
        pref, none = self.preference_scores(text)
        return pref >= PREFERENCE_MIN_SIM and pref >= none + PREFERENCE_MARGIN

    def nearest_category(self, phrase: str) -> str | None:
        if not phrase.strip():
            return None
        sims = self._category_vecs @ self.model.encode([phrase], cache=False)[0]
        best = int(np.argmax(sims))
        if sims[best] < CATEGORY_MIN_SIM:
            return None
        name = self._categories[best]
        return vocab.CATEGORY_ALIASES.get(name, name)

    # --- the whole message ----------------------------------------------------------------

    def subject_of(self, phrase: str) -> Subject | None:
        """A placement's subject from its words: the world's word lists, then the nearest
        category by the encoder ("crockery" -> dishes)."""
        subject = _subject(phrase)
        if subject is None:
            category = self.nearest_category(_subject_phrase(phrase))
            subject = Subject(category=category) if category else None
        return subject

    def extract(self, text: str) -> list[Operation]:
        """The learned reading; the rules' where it finds an operation but is less sure of
        it than LEARNED_MIN_P; and where the rules read several operations in the message
        ("call me Sam and I'm a lefty": the learned reader gives one) and one of them is the
        learned reader's (or it read none), theirs of other keys too. This combination was
        chosen on the held-out dev writers (README, bench profiles)."""
        if self.learned is None:
            return self.extract_rules(text)
        rules = self.extract_rules(text)
        ops = self.extract_learned(text)
        if ops and min(op.confidence for op in ops) < LEARNED_MIN_P:
            ops = rules
        agree = not ops or any(r.key == o.key for r in rules for o in ops)
        if len(rules) >= RULES_SEVERAL and agree:
            ops = [*ops, *(op for op in rules if all(o.key != op.key for o in ops))]
        return ops

    def extract_learned(self, text: str) -> list[Operation]:
        """The learned reader's operation (at most one), its class probability as the
        confidence."""
        if self.learned is None:
            raise ValueError("no learned extraction loaded: Understanding(model, learned=...)")
        ws = words(text)
        if not any(w.isalnum() for w in ws):
            return []
        reading = self.learned.read(self.model.token_states([ws], self.learned.config.layers)[0])
        ops = decode(ws, reading.label, reading.tags, text.strip(), self.subject_of,
                     self.model.knows)  # fmt: skip
        return [msgspec.structs.replace(op, confidence=round(reading.probability, 4)) for op in ops]

    def extract_rules(self, text: str) -> list[Operation]:
        ops: list[Operation] = []
        for clause in clauses(text):
            op = self._clause(clause)
            if op is not None and all(o.key != op.key for o in ops):
                ops.append(op)
        return ops

    def _clause(self, clause: Clause) -> Operation | None:
        t = clause.text
        if _is_question(t) and not re.search(r"\b(call me|always|from now on|never)\b", t):
            return None
        if re.fullmatch(r"(please )?forget (me|everything( about me)?|all about me)", t):
            return None  # erasing the user is the forget API, not a preference
        if clause.op == "remove":
            return self._removal(clause)
        found = (
            _name(clause)
            or _handedness(t)
            or _confirmation(t)
            or _style(t)
            or _constraint(t)
            or self._placement(t)
            or (None if _IMPERATIVE.match(t) else _favourite(t))
        )
        if found is None:
            if _IMPERATIVE.match(t) and not _STANDING.search(clause.said):
                return None
            if not (
                _FIRST_PERSON_PREFERENCE.match(t) or _says_where_not(t) or self.states_preference(t)
            ):
                return None
            key, value = free_key(t), FreeText(text=clause.original)
            confidence = MODEL_CONFIDENCE
        else:
            key, value = found
            confidence = RULE_CONFIDENCE
            if (
                isinstance(value, Placement)
                and not _STANDING.search(clause.said)
                and not self.states_preference(t)
            ):
                return None
        return Operation(
            op=clause.op, kind=kind_of(value), key=key, value=value, words=clause.original,
            confidence=confidence, source=clause.source,
        )  # fmt: skip

    def _removal(self, clause: Clause) -> Operation | None:
        """What "forget …" points at: the slot's key (and the value, when it names one)."""
        t = clause.text
        found: tuple[str, str, PreferenceValue | None] | None = None  # (kind, key, value)
        if re.search(r"\b(name|calling me|call me)\b", t):
            found = ("name", "name", None)
        elif re.search(r"\b(handed|lefty|righty|hand)\b", t):
            found = ("handedness", "handedness", None)
        elif re.search(r"\b(ask|asking|confirm|confirmation|permission)\b", t):
            found = ("confirmation", "confirmation", None)
        elif re.search(r"\b(brief|short|detail|detailed|explain|verbose|concise)\b", t):
            found = ("style", "style:verbosity", None)
        elif re.search(r"\b(favourite|fave|like|love|preference for)\b", t):
            colors, objects = vocab.find_colors(t), vocab.find_objects(t)
            if colors:
                found = ("favourite", "favourite:color",
                         Favourite(attribute="color", value=colors[0]))  # fmt: skip
            elif objects:
                found = ("favourite", "favourite:object", Favourite(object=objects[0]))
            elif re.search(r"\bcolou?r\b", t):
                found = ("favourite", "favourite:color", None)
        if found is None:
            constraint = _constraint(t)
            if constraint is not None:
                found = ("constraint", constraint[0], None)
        if found is None:
            subject = _subject(t)
            if subject is None:
                return None
            found = ("placement", placement_key(subject), None)
        kind, key, value = found
        return Operation(
            op="remove", kind=kind, key=key, value=value, words=clause.original,
            confidence=RULE_CONFIDENCE, source=clause.source,
        )  # fmt: skip

    def _placement(self, t: str) -> Found | None:
        target, cut = _target(t)
        if target is None:
            return None
        subject_text = t[:cut]
        if _NEGATED.search(subject_text):
            return None  # where they must not go: kept as words (see _says_where_not)
        subject = self.subject_of(subject_text)
        if subject is None:
            return None
        if not (_STANDING.search(t) or _GENERIC_SUBJECT.search(subject_text)):
            return None
        return placement_key(subject), Placement(subject=subject, target=target)


def clauses(text: str) -> list[Clause]:
    """Sentences and 'and'-joined statements, each with its operation and source."""
    parts = re.split(
        r"(?<=[.!?;])\s+|\s*;\s*|,?\s+(?:and also|but|and then)\s+|,?\s+and (?=i\b|i'm\b|"
        r"my\b|call\b|always\b|never\b|please\b|don't\b|be\b)|(?<=\w) and (?=[\w ]{0,30}\b"
        r"(?:goes?|belongs?|should go)\b)",
        text.strip(),
        flags=re.IGNORECASE,
    )
    out = []
    for part in parts:
        original = part.strip().strip(".!").strip()
        if not original:
            continue
        low = _normalise(original)
        op, source = "add", "stated"
        removal = _REMOVE.match(low)
        no_longer = _NO_LONGER.search(low)
        if removal and removal.group("rest"):
            low, op = removal.group("rest"), "remove"
        elif no_longer and not re.search(r"\b(ask|asking|confirm)", low):
            low, op = "i like" + no_longer.group("rest"), "remove"
        elif _STOPPED.search(low) and _says_where_not(low):
            op = "remove"  # "cylinders no longer go in the bin": the rule ends
        elif _CORRECTION.search(low):
            op, source = "supersede", "correction"
            low = _CORRECTION.sub(" ", low)
            low = re.sub(r"\s+", " ", low).strip(" ,")
        out.append(Clause(low, original, op, source, _normalise(original)))
    return out


def _normalise(text: str) -> str:
    low = text.lower().replace("\u2019", "'").replace("colour", "color")
    low = low.replace("favorite", "favourite")
    low = re.sub(r"[^a-z0-9' \-?]", " ", low)
    return re.sub(r"\s+", " ", low).strip()


def _is_question(t: str) -> bool:
    return t.endswith("?") or bool(_QUESTION_START.match(t))


def _name(clause: Clause) -> Found | None:
    original = clause.original.replace("\u2019", "'")
    match = _NAME.search(original) or _NAME.search(original.lower())
    if match is None:
        match = re.fullmatch(
            r"(?i:(?:hi,? |hello,? )?(?:i'm|i am|it's|this is)) (?P<name>[A-Z][a-z]+)",
            original.strip(),
        )
        if match is None:
            return None
    name = match.group("name")
    if name.lower() in _NAME_NOT:
        return None
    return "name", Name(name=name[:1].upper() + name[1:])


_HANDS = (
    ("left", re.compile(r"\b(lefty|leftie|left[- ]hander|southpaw|left[- ]handed)\b")),
    ("right", re.compile(r"\b(righty|rightie|right[- ]hander|right[- ]handed)\b")),
    ("", re.compile(
        r"\b(?:i (?:use|write with|eat with|prefer|favour|throw with)|my (?:dominant|main|"
        r"strong|good)(?: hand)? is)\s+(?:my\s+|the\s+)?(left|right)\b(?:\s+hand)?")),
)  # fmt: skip
_NEGATION_BEFORE = re.compile(r"\b(not|n't|no longer|never)\b(?:\s+\S+){0,2}\s*$")


def _handedness(t: str) -> Found | None:
    """The hand said; a negated mention ("not right-handed") means the other hand, unless
    the other is said too ("I'm not right-handed, I'm a leftie": left)."""
    said: list[tuple[str, bool]] = []  # (hand, negated), in the order said
    for hand, pattern in _HANDS:
        for match in pattern.finditer(t):
            named = hand or match.group(1)
            said.append((named, bool(_NEGATION_BEFORE.search(t[: match.start()]))))
    if not said:
        return None
    plain = [hand for hand, negated in said if not negated]
    if plain:
        return "handedness", Handedness(hand=plain[-1])
    return "handedness", Handedness(hand="right" if said[-1][0] == "left" else "left")


def _confirmation(t: str) -> Found | None:
    asks = r"(ask|asking|check with me|checking with me|confirm|confirmation|permission|approval)"
    never = re.search(
        rf"\b(don't|do not|never|no need to|stop|you don't have to|no more|without|quit|"
        rf"needn't|not necessary to)\b.*\b{asks}\b|\bjust (do|go ahead)\b", t,
    )  # fmt: skip
    always = re.search(
        rf"\b{asks}\b.*\b(before|first)\b|\balways {asks}\b|\b(get|wait for) my (ok|okay|"
        rf"permission|approval|go-ahead)\b|\bcheck (with me )?before\b", t,
    )  # fmt: skip
    if never:
        return "confirmation", Confirmation(policy="never")
    if always:
        return "confirmation", Confirmation(policy="always")
    return None


def _style(t: str) -> Found | None:
    brief = re.search(
        r"\b(be (more )?(brief|concise|short|terse|succinct)|keep (it|answers|replies|things|your "
        r"answers|explanations) (short|brief)|short(er)? (answers|replies|explanations)|fewer "
        r"words|(talk|say) less|less (talk|chatty|wordy|detail)|don't explain|no need to explain|"
        r"skip the (explanations|details)|too (wordy|chatty|long-winded)|less chatter|"
        r"stop (explaining|rambling)|just the (essentials|basics)|brief(er)? (answers|replies))\b",
        t,
    )
    detailed = re.search(
        r"\b(more detail(s|ed)?|explain (more|everything|your reasoning|in detail|step by step|"
        r"what you're doing|why)|be (more )?(detailed|thorough|verbose)|longer (answers|"
        r"explanations)|tell me (why|what you're doing|everything)|walk me through|in detail|"
        r"detailed (answers|explanations))\b",
        t,
    )
    if brief:
        return "style:verbosity", Style(verbosity="brief")
    if detailed:
        return "style:verbosity", Style(verbosity="detailed")
    if re.search(r"\b(be|sound|talk|speak) (more )?(formal|polite|professional)\b", t):
        return "style:tone", Style(tone="formal")
    if re.search(r"\b(be|sound|talk|speak) (more )?(casual|relaxed|friendly|informal)\b", t):
        return "style:tone", Style(tone="casual")
    return None


def _object_phrase(text: str) -> str | None:
    objects = vocab.find_objects(text)
    colors = vocab.find_colors(text)
    shapes = vocab.find_shapes(text)
    if objects:
        return objects[0]
    if colors and (shapes or re.search(r"\b(one|thing|object)\b", text)):
        return f"{colors[0]} {shapes[0] if shapes else 'block'}"
    return None


def _constraint(t: str) -> Found | None:
    limit = re.search(
        r"\b(?:stack|pile|tower|towers|stacks)\b.*\b(?:more than|higher than|taller than|over|"
        r"above|at most|no more than|max(?:imum)? of|beyond)\s+(one|two|three|four|five|\d+)"
        r"|\bat most (one|two|three|four|five|\d+) (?:high|tall|levels|blocks high)\b", t,
    )  # fmt: skip
    if limit and re.search(r"\b(never|don't|do not|no|not|at most|only|keep|max)\b", t):
        word = limit.group(1) or limit.group(2)
        levels = NUMBER_WORDS.get(word) or int(word)
        return "constraint:max_height", Constraint(rule=MaxHeight(levels=levels))
    region = vocab.find_region(_ON_TOP_OF.sub("on", t))  # "on top of X" is X, not the top
    if region and re.search(
        r"\b(keep|leave) (the )?[a-z ]*(clear|empty|free)\b|\bnothing (goes |should go )?(in|on|"
        r"at) the\b|\bdon't (put|leave|place) anything (in|on|at)\b|\bnever (put|leave|place) "
        r"anything\b", t,
    ):  # fmt: skip
        return f"constraint:keep_clear:{region}", Constraint(rule=KeepClear(region=region))
    forbid = re.search(
        r"\b(never|don't|do not|please don't|avoid|stay away from|keep away from|hands off|"
        r"leave|no touching|not allowed to)\b.*?\b(touch|touching|move|moving|handle|pick up|grab|"
        r"bump|disturb|alone|the)\b", t,
    )  # fmt: skip
    phrase = _object_phrase(t)
    if phrase and re.search(r"\b(don't|do not|never) (put|stack|place) anything on\b", t):
        return f"constraint:no_stack_on:{phrase}", Constraint(rule=NoStackOn(object=phrase))
    if phrase and re.search(r"\b(careful|gently|gentle|fragile)\b", t):
        return f"constraint:careful:{phrase}", Constraint(rule=Careful(object=phrase))
    if phrase and forbid and re.search(_TOUCH_VERBS, t):
        return f"constraint:no_touch:{phrase}", Constraint(rule=NoTouch(object=phrase))
    return None


_ON_TOP_OF = re.compile(r"\bon top of\b")
_TOUCH_VERBS = (
    r"\b(touch|touching|move|moving|handle|pick up|grab|bump|disturb|alone|hands off|"
    r"stay away|keep away)\b"
)


def _receptacle_name(said: str) -> str:
    """A receptacle as the world names it: the noun, with a colour when one is said ("red
    basket"); any other word before it ("teh bowl", "my fruit bowl") is not part of it."""
    *before, noun = said.split()
    return f"{before[0]} {noun}" if before and vocab.find_colors(before[0]) else noun


def _target(t: str) -> tuple[Target | None, int]:
    """Where things go, and where in the text the target phrase starts."""
    receptacle = _TARGET_RECEPTACLE.search(t)
    if receptacle:
        return Target(receptacle=_receptacle_name(receptacle.group("name"))), receptacle.start()
    for pattern, name in vocab.REGION_RE:
        match = pattern.search(t)
        if match:
            start = match.start()
            prep = re.search(r"\b(in|on|at|to|into|onto|toward|towards|near)\s+(the\s+)?$",
                             t[:start])  # fmt: skip
            verb = re.search(r"\b(go|goes|belong|belongs|live|lives|stay|stays)\s*$", t[:start])
            if prep or verb:
                return Target(region=name), prep.start() if prep else start
    return None, len(t)


def _says_where_not(t: str) -> bool:
    """Whether ``t`` says where something must not go ("greens never go in the middle").
    There is no such placement rule, so the words are kept and never acted on as their
    opposite."""
    target, cut = _target(t)
    return target is not None and bool(_NEGATED.search(t[:cut])) and _subject(t[:cut]) is not None


def _subject(text: str) -> Subject | None:
    objects = vocab.find_objects(text)
    colors = vocab.find_colors(text)
    categories = vocab.find_categories(text)
    shapes = [s for s in vocab.find_shapes(text) if s != "block"]
    if "orange" in objects and colors == ["orange"] and not re.search(r"\boranges?\b(?! )", text):
        objects.remove("orange")
    if objects and not colors:
        return Subject(object=objects[0])
    if colors or shapes:
        return Subject(color=colors[0] if colors else None, shape=shapes[0] if shapes else None)
    if categories:
        return Subject(category=categories[0])
    return None


def _subject_phrase(text: str) -> str:
    words = [w for w in vocab.content_words(text) if w not in _SUBJECT_FILLER]
    return " ".join(words[-3:])


_FIRST_PERSON_PREFERENCE = re.compile(
    r"^i(?:'d| would)? (?:really |do |much )?(?:prefer|like|love|hate|want|care|need|enjoy|"
    r"dislike|can't stand|rather)\b|^it (?:bothers|annoys|bugs) me\b|^i'm allergic\b"
)
_SUBJECT_FILLER = frozenset(
    [
        "want",
        "prefer",
        "would",
        "rule",
        "where",
        "belong",
        "belongs",
        "place",
        "home",
        "lives",
        "live",
        "stay",
        "stays",
        "usually",
        "from",
        "now",
        "default",
        "whenever",
        "every",
        "time",
        "each",
    ]
)


def _favourite(t: str) -> Found | None:
    fav = re.search(r"\b(favourite|fave|favourites)\b", t)
    like = re.search(
        r"\bi(?: really| just| absolutely| kind of| do)? (?:like|love|adore|prefer|am fond of|"
        r"dig)\b(?P<rest>.*)|\bi'm fond of\b(?P<rest2>.*)", t,
    )  # fmt: skip
    if not fav and not like:
        return None
    rest = (like.group("rest") or like.group("rest2") or "") if like else ""
    scope = rest if like and not fav else t
    if like and not fav and re.match(r"\s*(it|when|to|having|you|that|things|my|the way)\b", rest):
        return None
    objects = vocab.find_objects(scope)
    colors = vocab.find_colors(scope)
    shapes = [s for s in vocab.find_shapes(scope) if s != "block"]
    if colors and (not objects or re.search(r"\b(color|colors)\b", scope)):
        if "orange" in objects and re.search(r"\boranges\b", scope):
            return "favourite:object", Favourite(object="orange")
        return "favourite:color", Favourite(attribute="color", value=colors[0])
    if objects:
        return "favourite:object", Favourite(object=objects[0])
    if shapes:
        return "favourite:shape", Favourite(attribute="shape", value=shapes[0])
    return None


def signature(op: Operation) -> tuple:
    """What a correct extraction must get right (the bench's precision and recall): the kind
    and key, and for an add or supersede the value (free text: the kind alone)."""
    if op.kind == "free_text":
        return (op.op, op.kind)
    if op.op == "remove":
        return (op.op, op.kind, op.key)
    return (op.op, op.kind, op.key, op.value)
