"""Synthetic tidying scenarios (TidyBot-like): household objects in rooms, receptacles, and a
person's rule that the seen examples follow and the unseen objects must be placed by.

Rules are by category ("clothes in the closet, toys in the toy box"), subcategory ("shirts
in the drawer, socks in the basket"), attribute (colour, light vs dark, material) or
function ("things for writing in the cup"). The items of every subcategory are split in two:
the ``dev`` split (for tuning) and the ``test`` split (what the bench reports) never share
an object name, and their scenarios come from different seeds. Inference never imports
this module: only the scenarios' words reach it.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

from bus.profile_messages import Scenario

SPLITS = ("dev", "test")
RULE_KINDS = ("category", "subcategory", "attribute", "function")
MIN_RECEPTACLES, MAX_RECEPTACLES = 2, 5
MIN_SEEN, MAX_SEEN = 4, 10
MIN_UNSEEN, MAX_UNSEEN = 2, 8

# category -> subcategory -> items
TAXONOMY: dict[str, dict[str, list[str]]] = {
    "clothing": {
        "shirts": [
            "t-shirt",
            "polo shirt",
            "dress shirt",
            "tank top",
            "blouse",
            "flannel shirt",
            "jersey",
            "button-down shirt",
        ],
        "pants": [
            "jeans",
            "trousers",
            "shorts",
            "sweatpants",
            "leggings",
            "chinos",
            "cargo pants",
            "joggers",
        ],
        "socks": [
            "ankle socks",
            "wool socks",
            "knee socks",
            "athletic socks",
            "dress socks",
            "slipper socks",
        ],
        "outerwear": [
            "jacket",
            "raincoat",
            "hoodie",
            "sweater",
            "cardigan",
            "parka",
            "fleece",
            "blazer",
        ],
        "hats": ["baseball cap", "beanie", "sun hat", "bucket hat", "fedora", "visor"],
        "shoes": [
            "sneakers",
            "sandals",
            "boots",
            "slippers",
            "loafers",
            "flip flops",
            "high heels",
            "running shoes",
        ],
    },
    "toys": {
        "stuffed animals": [
            "teddy bear",
            "stuffed bunny",
            "plush dog",
            "stuffed elephant",
            "plush unicorn",
            "stuffed monkey",
            "plush cat",
            "stuffed penguin",
        ],
        "vehicles": [
            "toy car",
            "toy truck",
            "toy train",
            "toy airplane",
            "fire truck toy",
            "toy boat",
            "toy bus",
            "toy tractor",
        ],
        "building toys": [
            "lego bricks",
            "wooden blocks",
            "magnetic tiles",
            "building set",
            "duplo blocks",
            "toy bricks",
        ],
        "dolls": [
            "doll",
            "action figure",
            "barbie doll",
            "baby doll",
            "toy soldier",
            "superhero figure",
        ],
        "puzzles and games": [
            "jigsaw puzzle",
            "board game",
            "deck of cards",
            "rubik's cube",
            "dominoes",
            "chess set",
            "dice",
        ],
    },
    "food": {
        "fruit": [
            "apple",
            "banana",
            "orange",
            "pear",
            "peach",
            "grapes",
            "mango",
            "plum",
            "kiwi",
            "lemon",
            "strawberries",
            "watermelon",
        ],
        "vegetables": [
            "carrot",
            "broccoli",
            "potato",
            "onion",
            "cucumber",
            "bell pepper",
            "lettuce",
            "tomato",
            "zucchini",
            "celery",
        ],
        "snacks": [
            "potato chips",
            "granola bar",
            "crackers",
            "pretzels",
            "cookies",
            "popcorn",
            "candy bar",
            "trail mix",
        ],
        "drinks": [
            "soda can",
            "juice box",
            "bottle of water",
            "milk carton",
            "iced tea",
            "energy drink",
            "sparkling water",
            "lemonade",
        ],
        "canned goods": [
            "can of soup",
            "canned beans",
            "canned tuna",
            "canned corn",
            "tomato sauce can",
            "canned peaches",
        ],
        "dairy": ["yogurt", "cheese", "butter", "cream cheese", "sour cream", "string cheese"],
    },
    "kitchenware": {
        "cutlery": [
            "fork",
            "spoon",
            "butter knife",
            "teaspoon",
            "steak knife",
            "chopsticks",
            "soup spoon",
            "dessert fork",
        ],
        "dishes": ["plate", "bowl", "saucer", "platter", "cereal bowl", "side plate"],
        "drinkware": [
            "mug",
            "glass",
            "wine glass",
            "coffee cup",
            "tumbler",
            "water bottle",
            "teacup",
        ],
        "cookware": [
            "frying pan",
            "saucepan",
            "pot",
            "baking sheet",
            "wok",
            "skillet",
            "casserole dish",
            "muffin tin",
        ],
        "cooking utensils": [
            "spatula",
            "ladle",
            "whisk",
            "tongs",
            "wooden spoon",
            "peeler",
            "grater",
            "rolling pin",
        ],
    },
    "stationery": {
        "writing tools": [
            "pen",
            "pencil",
            "marker",
            "highlighter",
            "ballpoint pen",
            "fountain pen",
            "felt-tip pen",
            "mechanical pencil",
        ],
        "paper goods": [
            "notebook",
            "sticky notes",
            "envelope",
            "notepad",
            "index cards",
            "printer paper",
            "folder",
        ],
        "office supplies": [
            "stapler",
            "paper clips",
            "tape dispenser",
            "scissors",
            "hole punch",
            "rubber bands",
            "binder clip",
            "ruler",
        ],
        "art supplies": [
            "crayons",
            "paintbrush",
            "watercolor set",
            "colored pencils",
            "glue stick",
            "sketchbook",
            "chalk",
            "modeling clay",
        ],
    },
    "books and media": {
        "books": [
            "novel",
            "cookbook",
            "textbook",
            "picture book",
            "dictionary",
            "comic book",
            "paperback",
            "atlas",
        ],
        "periodicals": ["magazine", "newspaper", "catalog", "brochure", "journal"],
        "discs": ["dvd", "cd", "blu-ray disc", "video game", "vinyl record"],
    },
    "electronics": {
        "devices": [
            "phone",
            "tablet",
            "laptop",
            "e-reader",
            "smartwatch",
            "camera",
            "game controller",
            "tv remote",
        ],
        "cables and chargers": [
            "charging cable",
            "phone charger",
            "usb cable",
            "power strip",
            "hdmi cable",
            "extension cord",
            "laptop charger",
        ],
        "audio": ["headphones", "earbuds", "bluetooth speaker", "microphone", "radio"],
        "batteries": [
            "aa batteries",
            "aaa batteries",
            "power bank",
            "9-volt battery",
            "button battery",
        ],
    },
    "toiletries": {
        "dental care": [
            "toothbrush",
            "toothpaste",
            "dental floss",
            "mouthwash",
            "electric toothbrush",
        ],
        "hair care": [
            "shampoo",
            "conditioner",
            "hairbrush",
            "comb",
            "hair dryer",
            "hair gel",
            "hair ties",
        ],
        "skin care": [
            "lotion",
            "sunscreen",
            "face wash",
            "moisturizer",
            "lip balm",
            "hand cream",
            "bar of soap",
        ],
        "shaving": ["razor", "shaving cream", "aftershave", "electric shaver"],
    },
    "cleaning supplies": {
        "cleaners": [
            "dish soap",
            "glass cleaner",
            "bleach",
            "all-purpose spray",
            "laundry detergent",
            "disinfectant wipes",
        ],
        "cleaning tools": [
            "sponge",
            "scrub brush",
            "mop",
            "broom",
            "dustpan",
            "rag",
            "feather duster",
            "squeegee",
        ],
    },
    "tools": {
        "hand tools": [
            "hammer",
            "screwdriver",
            "wrench",
            "pliers",
            "tape measure",
            "saw",
            "utility knife",
            "level",
        ],
        "fasteners": ["nails", "screws", "bolts", "washers", "wall anchors", "zip ties"],
        "garden tools": [
            "trowel",
            "pruning shears",
            "watering can",
            "rake",
            "garden gloves",
            "hose nozzle",
        ],
    },
    "sports equipment": {
        "balls": [
            "soccer ball",
            "basketball",
            "tennis ball",
            "baseball",
            "football",
            "volleyball",
            "golf ball",
        ],
        "rackets and bats": [
            "tennis racket",
            "baseball bat",
            "badminton racket",
            "ping pong paddle",
            "hockey stick",
            "golf club",
        ],
        "fitness gear": [
            "dumbbell",
            "yoga mat",
            "jump rope",
            "resistance band",
            "kettlebell",
            "foam roller",
        ],
    },
}

ROOMS: dict[str, dict[str, list[str]]] = {
    "kitchen": {
        "categories": ["food", "kitchenware", "cleaning supplies"],
        "receptacles": [
            "fridge",
            "pantry",
            "top drawer",
            "bottom drawer",
            "cabinet",
            "dish rack",
            "countertop",
            "shelf",
            "recycling bin",
            "basket",
        ],
    },
    "bedroom": {
        "categories": ["clothing", "toys", "books and media", "electronics"],
        "receptacles": [
            "closet",
            "dresser",
            "top drawer",
            "bottom drawer",
            "laundry basket",
            "shelf",
            "nightstand",
            "bed",
            "toy box",
            "storage bin",
        ],
    },
    "living room": {
        "categories": ["toys", "books and media", "electronics", "sports equipment"],
        "receptacles": [
            "bookshelf",
            "coffee table",
            "cabinet",
            "toy chest",
            "basket",
            "sofa",
            "tv stand",
            "storage bin",
            "side table",
            "drawer",
        ],
    },
    "office": {
        "categories": ["stationery", "electronics", "books and media"],
        "receptacles": [
            "desk",
            "top drawer",
            "bottom drawer",
            "filing cabinet",
            "shelf",
            "pen cup",
            "box",
            "tray",
            "bookcase",
            "bin",
        ],
    },
    "bathroom": {
        "categories": ["toiletries", "cleaning supplies"],
        "receptacles": [
            "medicine cabinet",
            "vanity drawer",
            "shower caddy",
            "under the sink",
            "shelf",
            "basket",
            "counter",
            "bin",
        ],
    },
    "garage": {
        "categories": ["tools", "sports equipment", "cleaning supplies"],
        "receptacles": [
            "workbench",
            "toolbox",
            "pegboard",
            "shelf",
            "storage bin",
            "cabinet",
            "bucket",
            "crate",
            "drawer",
        ],
    },
    "kids room": {
        "categories": ["toys", "clothing", "stationery", "books and media"],
        "receptacles": [
            "toy box",
            "closet",
            "dresser",
            "bookshelf",
            "desk",
            "bin",
            "basket",
            "shelf",
            "bed",
            "drawer",
        ],
    },
}

COLOR_FAMILIES: dict[str, list[str]] = {
    "red": ["red", "crimson", "maroon"],
    "blue": ["blue", "navy", "light blue"],
    "green": ["green", "olive", "lime green"],
    "yellow": ["yellow", "golden", "mustard"],
    "black": ["black", "charcoal"],
    "white": ["white", "ivory", "cream"],
    "pink": ["pink", "hot pink"],
    "purple": ["purple", "lavender"],
    "orange": ["orange", "peach-colored"],
    "brown": ["brown", "tan", "beige"],
}
TONES: dict[str, list[str]] = {
    "light": [
        "white",
        "cream",
        "beige",
        "light blue",
        "pastel pink",
        "light gray",
        "ivory",
        "pale yellow",
        "lavender",
    ],
    "dark": [
        "black",
        "navy",
        "charcoal",
        "dark green",
        "maroon",
        "dark brown",
        "dark gray",
        "dark purple",
        "burgundy",
    ],
}
COLORABLE = (
    "shirts",
    "pants",
    "socks",
    "outerwear",
    "hats",
    "shoes",
    "stuffed animals",
    "vehicles",
    "drinkware",
    "dishes",
    "writing tools",
    "balls",
    "towels",
)
MATERIALS: dict[str, list[str]] = {
    "plastic": [
        "plastic bottle",
        "plastic cup",
        "plastic container",
        "plastic bag",
        "plastic spoon",
        "plastic tub",
        "plastic lid",
        "plastic straw",
        "plastic jug",
        "plastic tray",
    ],
    "glass": [
        "glass jar",
        "glass bottle",
        "glass vase",
        "wine bottle",
        "glass bowl",
        "drinking glass",
        "glass cup",
        "mason jar",
        "glass plate",
        "perfume bottle",
    ],
    "metal": [
        "metal can",
        "aluminum can",
        "tin can",
        "metal spoon",
        "steel pot",
        "metal lid",
        "aluminum foil",
        "soda can",
        "metal tray",
        "steel bottle",
    ],
    "paper": [
        "cardboard box",
        "paper bag",
        "newspaper",
        "cereal box",
        "paper cup",
        "egg carton",
        "paper towel roll",
        "pizza box",
        "magazine",
        "envelope",
    ],
    "fabric": [
        "cotton shirt",
        "wool scarf",
        "linen napkin",
        "towel",
        "cloth rag",
        "denim jacket",
        "silk tie",
        "fleece blanket",
        "tote bag",
        "pillowcase",
    ],
    "wood": [
        "wooden spoon",
        "cutting board",
        "wooden bowl",
        "wooden box",
        "chopsticks",
        "wooden spatula",
        "wooden toy",
        "picture frame",
        "wooden tray",
        "coaster",
    ],
}
FUNCTIONS: dict[str, list[str]] = {
    "writing": [
        "pen",
        "pencil",
        "marker",
        "crayon",
        "chalk",
        "highlighter",
        "fountain pen",
        "felt-tip pen",
        "ballpoint pen",
        "colored pencil",
    ],
    "cutting": [
        "scissors",
        "knife",
        "box cutter",
        "pizza cutter",
        "pruning shears",
        "utility knife",
        "razor",
        "paper trimmer",
        "nail clippers",
        "saw",
    ],
    "cleaning": [
        "sponge",
        "broom",
        "mop",
        "scrub brush",
        "rag",
        "duster",
        "squeegee",
        "disinfectant wipes",
        "dish soap",
        "vacuum",
    ],
    "drinking": [
        "mug",
        "cup",
        "glass",
        "water bottle",
        "straw",
        "teacup",
        "tumbler",
        "thermos",
        "wine glass",
        "sippy cup",
    ],
    "eating": [
        "fork",
        "plate",
        "bowl",
        "spoon",
        "chopsticks",
        "napkin",
        "butter knife",
        "cereal bowl",
        "dessert fork",
        "placemat",
    ],
    "reading": [
        "book",
        "magazine",
        "newspaper",
        "e-reader",
        "comic book",
        "reading glasses",
        "bookmark",
        "novel",
        "textbook",
        "atlas",
    ],
    "playing": [
        "ball",
        "toy car",
        "doll",
        "puzzle",
        "board game",
        "frisbee",
        "kite",
        "yo-yo",
        "teddy bear",
        "jump rope",
    ],
    "wearing": [
        "shirt",
        "hat",
        "scarf",
        "gloves",
        "socks",
        "jacket",
        "belt",
        "sweater",
        "jeans",
        "sneakers",
    ],
    "charging": [
        "phone charger",
        "charging cable",
        "power bank",
        "laptop charger",
        "usb cable",
        "wireless charger",
        "battery charger",
        "power adapter",
        "charging dock",
        "extension cord",
    ],
    "listening to music": [
        "headphones",
        "earbuds",
        "speaker",
        "radio",
        "record player",
        "mp3 player",
        "vinyl record",
        "cd",
        "guitar",
        "microphone",
    ],
    "cooking": [
        "frying pan",
        "saucepan",
        "spatula",
        "ladle",
        "whisk",
        "pot",
        "wok",
        "tongs",
        "baking sheet",
        "oven mitt",
    ],
    "fixing things": [
        "hammer",
        "screwdriver",
        "wrench",
        "pliers",
        "nails",
        "screws",
        "tape measure",
        "drill",
        "duct tape",
        "glue",
    ],
}


def split_items(items: list[str], split: str) -> list[str]:
    """Alternate items between the splits (dev: even positions, test: odd)."""
    if split not in SPLITS:
        raise ValueError(f"bad split {split!r} (use {', '.join(SPLITS)})")
    return items[(0 if split == "dev" else 1) :: 2]


@dataclass(frozen=True)
class LabelledScenario:
    """A scenario with its answer and the rule that made it."""

    scenario: Scenario
    answer: list[list[str]]
    rule: str  # "category", "subcategory", "attribute" or "function"
    room: str
    groups: dict[str, str]  # value of the rule -> receptacle


def _groups(rng: random.Random, rule: str, room: str, split: str) -> dict[str, list[str]]:
    """Values of the rule dimension -> candidate object names (at least two each)."""
    cats = ROOMS[room]["categories"]
    if rule == "category":
        return {
            c: [i for sub in TAXONOMY[c].values() for i in split_items(sub, split)] for c in cats
        }
    if rule == "subcategory":
        cat = rng.choice(cats)
        return {s: split_items(items, split) for s, items in TAXONOMY[cat].items()}
    if rule == "function":
        return {f: split_items(items, split) for f, items in FUNCTIONS.items()}
    kind = rng.choice(("color", "tone", "material"))
    if kind == "material":
        return {f"material:{m}": split_items(items, split) for m, items in MATERIALS.items()}
    bases = [
        i
        for sub in COLORABLE
        for c in TAXONOMY.values()
        for s, items in c.items()
        if s == sub
        for i in split_items(items, split)
    ]
    rng.shuffle(bases)
    bases = bases[:12]
    if kind == "tone":
        return {
            f"tone:{t}": [f"{split_items(words, split)[j % 4]} {b}" for j, b in enumerate(bases)]
            for t, words in TONES.items()
        }
    return {
        f"color:{c}": [f"{words[j % len(words)]} {b}" for j, b in enumerate(bases)]
        for c, words in COLOR_FAMILIES.items()
    }


def make_scenario(rng: random.Random, split: str, rule: str | None = None) -> LabelledScenario:
    """One scenario; drawn again until it has 4-10 seen examples and 2-8 unseen objects."""
    rule = rule or rng.choice(RULE_KINDS)
    while True:
        made = _draw(rng, split, rule)
        seen = made.scenario.seen_placements
        if MIN_SEEN <= len(seen) <= MAX_SEEN and len(made.answer) >= MIN_UNSEEN:
            return made


def _draw(rng: random.Random, split: str, rule: str) -> LabelledScenario:
    while True:
        room = rng.choice(sorted(ROOMS))
        groups = {k: v for k, v in _groups(rng, rule, room, split).items() if len(v) >= 2}
        k = rng.randint(MIN_RECEPTACLES, min(MAX_RECEPTACLES, len(groups)))
        if len(groups) >= MIN_RECEPTACLES and len(ROOMS[room]["receptacles"]) >= k:
            break
    values = rng.sample(sorted(groups), k)
    receptacles = rng.sample(ROOMS[room]["receptacles"], k)
    mapping = dict(zip(values, receptacles, strict=True))
    n_seen = rng.randint(max(MIN_SEEN, k), MAX_SEEN)
    n_unseen = rng.randint(MIN_UNSEEN, MAX_UNSEEN)
    pools = {v: rng.sample(groups[v], len(groups[v])) for v in values}
    seen: list[list[str]] = []
    unseen: list[list[str]] = []
    for v in values:  # every receptacle gets one seen example first
        seen.append([pools[v].pop(), mapping[v]])
    used = {o for o, _ in seen}
    order = [v for v in values for _ in range(len(pools[v]))]
    rng.shuffle(order)
    for v in order:
        if not pools[v]:
            continue
        name = pools[v].pop()
        if name in used:
            continue
        used.add(name)
        if len(seen) < n_seen and len(pools[v]) >= 1:
            seen.append([name, mapping[v]])
        elif len(unseen) < n_unseen:
            unseen.append([name, mapping[v]])
    rng.shuffle(seen)
    scenario = Scenario(
        receptacles=receptacles,
        seen_placements=seen,
        unseen_objects=[o for o, _ in unseen],
    )
    return LabelledScenario(scenario, unseen, rule, room, mapping)


def scenarios(split: str, n: int, seed: int | None = None) -> list[LabelledScenario]:
    """``n`` scenarios of ``split``, rules in turn; the seed defaults per split."""
    rng = random.Random(seed if seed is not None else (1000 if split == "dev" else 2000))
    return [make_scenario(rng, split, RULE_KINDS[i % len(RULE_KINDS)]) for i in range(n)]
