"""The words the world is named by: colours, shapes, object categories, table regions,
receptacles. Shared by every process that reads a person's text (profiles' preference rules,
the assistant's instructions), so both read "upper left corner" the same way. Regions follow
the world's names (README, "The world"); categories are the household ones plus common
synonyms. The text model covers what these lists miss."""

from __future__ import annotations

import re

COLORS = (
    "red", "green", "blue", "yellow", "white", "black", "purple", "orange", "pink", "brown",
    "gray",
)  # fmt: skip
COLOR_ALIASES = {"grey": "gray", "violet": "purple", "reds": "red", "greens": "green",
                 "blues": "blue", "yellows": "yellow", "whites": "white", "blacks": "black",
                 "purples": "purple", "oranges": "orange", "pinks": "pink", "browns": "brown",
                 "grays": "gray", "greys": "gray"}  # fmt: skip
SHAPES = ("cube", "cylinder", "triangle", "bar", "block")
SHAPE_ALIASES = {"cubes": "cube", "cylinders": "cylinder", "triangles": "triangle",
                 "bars": "bar", "blocks": "block", "prisms": "triangle"}  # fmt: skip
CATEGORIES = ("fruit", "toy", "dishes", "stationery", "electronics", "cleaning", "bathroom",
              "block")  # fmt: skip
CATEGORY_ALIASES = {
    "fruits": "fruit", "toys": "toy", "dish": "dishes", "crockery": "dishes",
    "kitchenware": "dishes", "utensils": "dishes", "cutlery": "dishes", "tableware": "dishes",
    "office supplies": "stationery", "school supplies": "stationery", "pens": "stationery",
    "gadgets": "electronics", "devices": "electronics", "electronic": "electronics",
    "cleaning supplies": "cleaning", "toiletries": "bathroom", "playthings": "toy",
    "produce": "fruit",
}  # fmt: skip
OBJECTS = (
    "apple", "orange", "lemon", "banana", "pear", "plum", "toy car", "ball", "rubber duck",
    "toy robot", "dice", "teddy bear", "cup", "bowl", "plate", "spoon", "pencil", "eraser",
    "marker", "glue stick", "stapler", "notebook", "phone", "remote", "sponge", "soap",
)  # fmt: skip
REGIONS = ("top_left", "top_right", "bottom_left", "bottom_right", "top", "bottom", "left",
           "right", "center")  # fmt: skip
RECEPTACLES = ("bin", "tray", "basket", "box", "bowl", "drawer", "shelf", "crate", "tub")

_REGION_PATTERNS: tuple[tuple[str, str], ...] = (
    (r"(top|upper|back)[ -]?left", "top_left"),
    (r"(top|upper|back)[ -]?right", "top_right"),
    (r"(bottom|lower|near|front)[ -]?left", "bottom_left"),
    (r"(bottom|lower|near|front)[ -]?right", "bottom_right"),
    (r"left[ -](top|upper)", "top_left"),
    (r"right[ -](top|upper)", "top_right"),
    (r"left[ -](bottom|lower)", "bottom_left"),
    (r"right[ -](bottom|lower)", "bottom_right"),
    (r"(centre|center|middle)", "center"),
    (r"(top|upper|far|back) (side|edge|half|end)|\btop\b", "top"),
    (r"(bottom|lower|near|front) (side|edge|half|end)|\bbottom\b", "bottom"),
    (r"\bleft\b( (side|edge|half|end))?|\bleft[ -]hand side", "left"),
    (r"\bright\b( (side|edge|half|end))?|\bright[ -]hand side", "right"),
)
REGION_RE = [(re.compile(rf"\b(?:{pattern})\b"), name) for pattern, name in _REGION_PATTERNS]


def find_region(text: str) -> str | None:
    """The first region named in ``text`` ("upper left corner" → top_left), or None."""
    for pattern, name in REGION_RE:
        if pattern.search(text):
            return name
    return None


def find_colors(text: str) -> list[str]:
    words = re.findall(r"[a-z]+", text.lower())
    found = []
    for word in words:
        color = COLOR_ALIASES.get(word, word)
        if color in COLORS and color not in found:
            found.append(color)
    return found


def find_shapes(text: str) -> list[str]:
    found = []
    for word in re.findall(r"[a-z]+", text.lower()):
        shape = SHAPE_ALIASES.get(word, word)
        if shape in SHAPES and shape not in found:
            found.append(shape)
    return found


_CATEGORY_RE = tuple(
    (re.compile(rf"\b{re.escape(alias)}\b"), category)
    for alias, category in sorted(CATEGORY_ALIASES.items(), key=lambda kv: -len(kv[0]))
) + tuple((re.compile(rf"\b{c}s?\b"), c) for c in CATEGORIES if c != "block")
_OBJECT_RE = tuple(
    (re.compile(rf"\b{re.escape(name)}(e?s)?\b"), name)
    for name in sorted(OBJECTS, key=len, reverse=True)
)


def find_categories(text: str) -> list[str]:
    low = text.lower()
    found = []
    for pattern, category in _CATEGORY_RE:  # the longest alias first
        if category not in found and pattern.search(low):
            found.append(category)
    return found


def find_objects(text: str) -> list[str]:
    low = text.lower()
    found = []
    for pattern, name in _OBJECT_RE:  # the longest name first
        if pattern.search(low) and not any(name in f for f in found):
            found.append(name)
    return found


def content_words(text: str) -> list[str]:
    """Words worth matching on (no stop words), for free-text preferences."""
    return [w for w in re.findall(r"[a-z]+", text.lower()) if len(w) > 2 and w not in STOP]


_STOP_WORDS = """the and for you your are with that this from have has not but all any can will just
    like love want please always never when what where which who why how its it's i'm me my
    mine our they them their there then than too very really should would could into onto
    over under about after before some more less most also put get got make let keep dont
    don't does did was were been being goes go going stuff things thing ones one"""
STOP = frozenset(_STOP_WORDS.split())
