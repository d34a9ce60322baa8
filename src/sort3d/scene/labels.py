"""Normalised label matching: case, punctuation, plurals, multi-word labels, synonyms, broader words.

``match_label(phrase, scene)`` returns a boolean mask over the scene's objects. The match is exact on
normalised token sequences (lemmatised), then synonym-expanded; broader words ("seat", "furniture")
map to sets of labels. Deterministic and fast (results cached per scene).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .model import Scene

import re
from collections.abc import Iterable, Sequence
from functools import lru_cache

import numpy as np

_IRREGULAR = {
    "shelves": "shelf",
    "bookshelves": "bookshelf",
    "knives": "knife",
    "leaves": "leaf",
    "people": "person",
    "men": "man",
    "women": "woman",
    "feet": "foot",
    "mice": "mouse",
    "children": "child",
    "radii": "radius",
    "couches": "couch",
    "benches": "bench",
    "boxes": "box",
    "dishes": "dish",
    "glasses": "glass",
    "brushes": "brush",
    "stairs": "stair",
    "clothes": "clothes",
    "blinds": "blind",
    "pants": "pants",
    "scissors": "scissors",
    "speakers": "speaker",
    "series": "series",
    "chassis": "chassis",
    "dresses": "dress",
    "buses": "bus",
    "wardrobes": "wardrobe",
    "cabinets": "cabinet",
    "curtains": "curtain",
    "doors": "door",
    "books": "book",
    "shoes": "shoe",
    "pipes": "pipe",
    "mailboxes": "mailbox",
    "walls": "wall",
}
_NO_SINGULAR = {"glass", "grass", "class", "boss", "bus", "gas", "lens", "canvas", "cactus", "ottoman",
                "chassis", "series", "news", "bass", "mattress", "dress", "press", "clothes", "pants",
                "scissors", "tennis", "always", "this", "is", "was", "has", "its", "us", "yes", "atlas",
                "iris", "status", "bonus", "virus", "campus", "thermos", "trellis", "abacus", "compass",
                "bias", "chaos", "alias", "cross"}


def singular(word: str) -> str:
    w = word.lower()
    if w in _IRREGULAR:
        return _IRREGULAR[w]
    if w in _NO_SINGULAR or len(w) <= 3:
        return w
    if w.endswith("ies") and len(w) > 4:
        return w[:-3] + "y"
    if w.endswith(("ches", "shes", "sses", "xes", "zes")):
        return w[:-2]
    if w.endswith("oes") and w not in {"shoes", "toes"}:
        return w[:-2]
    if w.endswith("s") and not w.endswith(("ss", "us", "is")):
        return w[:-1]
    return w


_TOKEN_RE = re.compile(r"[a-z0-9]+")


def tokens(text: str) -> list[str]:
    return _TOKEN_RE.findall(text.lower().replace("_", " ").replace("-", " "))


@lru_cache(maxsize=65536)
def normalize(label: str) -> str:
    """Lower-case, split on non-alphanumerics, singularise each token; joined by single spaces.

    Compound spellings are unified: "trashcan" -> "trash can", "tv" -> "television".
    """
    toks = [singular(t) for t in tokens(label)]
    out: list[str] = []
    for t in toks:
        out.extend(_SPLIT_COMPOUNDS.get(t, (t,)))
    s = " ".join(out)
    return _CANONICAL.get(s, s)


@lru_cache(maxsize=65536)
def word_pieces(word: str) -> str:
    """The normalised tokens one word contributes to ``normalize`` (before the whole-phrase canonical map):
    ``normalize(" ".join(words)) == normalize_words(words)``, built from these."""
    out: list[str] = []
    for t in tokens(word):
        t = singular(t)
        out.extend(_SPLIT_COMPOUNDS.get(t, (t,)))
    return " ".join(out)


def normalize_words(words: Sequence[str]) -> str:
    """``normalize(" ".join(words))``, assembled from per-word pieces (cached per word): the same string
    at a fraction of the cost for the many distinct word spans a sentence offers."""
    s = " ".join(p for p in map(word_pieces, words) if p)
    return _CANONICAL.get(s, s)


def first_words(phrases: Iterable[str]) -> set[str]:
    """The first words ``" ".join(word_pieces(w) for w in span)`` must start with for
    ``normalize_words(span)`` to be one of ``phrases`` (normalised phrases): theirs, and those of the
    spellings the canonical map sends to one of them."""
    wanted = set(phrases)
    out = {ph.split(" ", 1)[0] for ph in wanted if ph}
    out |= {src.split(" ", 1)[0] for src, dst in _CANONICAL.items() if dst in wanted and src}
    return out


_SPLIT_COMPOUNDS = {
    "trashcan": ("trash", "can"),
    "trashbin": ("trash", "bin"),
    "nightstand": ("night", "stand"),
    "armchair": ("armchair",),
    "bookcase": ("bookshelf",),
    "tvstand": ("tv", "stand"),
    "whiteboard": ("whiteboard",),
    "dustbin": ("trash", "bin"),
    "wastebasket": ("trash", "can"),
    "wastebin": ("trash", "bin"),
    "sofachair": ("sofa", "chair"),
    "lightswitch": ("light", "switch"),
    "papertowel": ("paper", "towel"),
    "toiletpaper": ("toilet", "paper"),
    "doorframe": ("door", "frame"),
    "footstool": ("footstool",),
}

# whole-phrase canonical spellings (after singularisation)
_CANONICAL = {
    "tv": "television",
    "t v": "television",
    "tv monitor": "television",
    "telly": "television",
    "couch": "sofa",
    "settee": "sofa",
    "trash can": "trash can",
    "garbage can": "trash can",
    "garbage bin": "trash can",
    "trash bin": "trash can",
    "waste bin": "trash can",
    "waste basket": "trash can",
    "rubbish bin": "trash can",
    "bin": "trash can",
    "recycling bin": "trash can",
    "recycle bin": "trash can",
    "book case": "bookshelf",
    "book shelf": "bookshelf",
    "bookshelf": "bookshelf",
    "night stand": "nightstand",
    "bedside table": "nightstand",
    "end table": "end table",
    "refrigerator": "refrigerator",
    "fridge": "refrigerator",
    "mini fridge": "mini fridge",
    "monitor": "monitor",
    "computer monitor": "monitor",
    "screen": "monitor",
    "white board": "whiteboard",
    "black board": "blackboard",
    "dry erase board": "whiteboard",
    "pc": "computer tower",
    "computer": "computer tower",
    "cpu": "computer tower",
    "tower": "computer tower",
    "sink": "sink",
    "wash basin": "sink",
    "basin": "sink",
    "faucet": "faucet",
    "tap": "faucet",
    "rug": "rug",
    "carpet": "rug",
    "mat": "mat",
    "lamp": "lamp",
    "light": "lamp",
    "photo": "picture",
    "painting": "picture",
    "poster": "picture",
    "artwork": "picture",
    "frame": "picture",
    "closet": "closet",
    "wardrobe": "wardrobe",
    "cupboard": "cabinet",
    "drawers": "drawer",
    "loveseat": "sofa",
    "love seat": "sofa",
    "plant pot": "plant",
    "potted plant": "plant",
    "flower": "plant",
    "toilet paper roll": "toilet paper",
    "laptop computer": "laptop",
    "desk chair": "office chair",
    "swivel chair": "office chair",
    "stand": "stand",
    "ottoman": "ottoman",
    "pouf": "ottoman",
    "shelves": "shelf",
    "armchair": "armchair",
    "arm chair": "armchair",
    "sofa chair": "sofa chair",
    "ceiling light": "ceiling light",
    "keyboard": "keyboard",
}

# broader words: a phrase -> set of normalised labels it covers (in addition to exact match)
BROADER: dict[str, set[str]] = {
    "seat": {"chair", "sofa", "stool", "armchair", "office chair", "sofa chair", "bench", "seat", "ottoman",
             "couch", "recliner", "beanbag chair", "folding chair", "rocking chair", "desk chair"},
    "chair": {"chair", "office chair", "armchair", "sofa chair", "folding chair", "rocking chair", "desk chair",
              "dining chair", "stack of chairs", "beanbag chair", "massage chair", "high chair", "recliner"},
    "table": {"table", "end table", "coffee table", "dining table", "side table", "round table",
              "folded table", "kitchen table", "desk", "nightstand", "counter"},
    "cabinet": {"cabinet", "kitchen cabinet", "file cabinet", "bathroom cabinet", "cabinet door",
                "filing cabinet", "tv stand", "dresser", "kitchen cabinets"},
    "shelf": {"shelf", "bookshelf", "shelving", "wall shelf", "rack", "storage shelf"},
    "trash can": {"trash can", "recycling bin", "garbage bin", "trash bin", "wastebasket", "bin",
                  "recycle bin", "compost bin", "trash can lid"},
    "sofa": {"sofa", "couch", "loveseat", "sofa chair", "sectional"},
    "bed": {"bed", "bunk bed", "mattress", "loft bed"},
    "lamp": {"lamp", "table lamp", "floor lamp", "desk lamp", "light", "ceiling light", "wall lamp"},
    "picture": {"picture", "poster", "painting", "photo", "frame", "picture frame", "artwork", "canvas"},
    "counter": {"counter", "kitchen counter", "bathroom counter", "kitchen island", "bar"},
    "monitor": {"monitor", "computer monitor", "screen", "television", "display"},
    "television": {"television", "tv", "monitor"},
    "box": {"box", "boxes", "cardboard box", "storage box", "crate", "bin"},
    "bag": {"bag", "backpack", "purse", "handbag", "paper bag", "plastic bag", "suitcase", "duffel bag"},
    "door": {"door", "doors", "closet door", "closet doors", "bathroom door", "front door", "doorframe",
             "bathroom stall door", "door frame"},
    "window": {"window", "windowsill", "window frame"},
    "board": {"board", "whiteboard", "blackboard", "bulletin board", "cork board", "chalkboard"},
    "desk": {"desk", "table", "computer desk", "writing desk"},
    "furniture": {"chair", "table", "sofa", "bed", "desk", "cabinet", "shelf", "bookshelf", "dresser",
                  "nightstand", "stool", "bench", "armchair", "office chair", "coffee table", "end table",
                  "ottoman", "wardrobe", "tv stand"},
    "appliance": {"refrigerator", "microwave", "oven", "stove", "dishwasher", "washing machine",
                  "clothes dryer", "toaster", "kettle", "mini fridge"},
    "computer tower": {"computer tower", "computer", "pc"},
    "stool": {"stool", "footstool", "bar stool", "step stool"},
    "pillow": {"pillow", "cushion", "throw pillow"},
    "cushion": {"pillow", "cushion"},
    "towel": {"towel", "towels", "paper towel", "bath towel", "hand towel"},
    "clothes": {"clothes", "clothing", "shirt", "jacket", "coat"},
    "sink": {"sink", "kitchen sink", "bathroom sink"},
    "plant": {"plant", "potted plant", "flower", "flowers", "plant pot"},
    "printer": {"printer", "copier"},  # a copier is the large office printer
}

_BROADER_NORM: dict[str, frozenset[str]] = {}


def _broader_norm() -> dict[str, frozenset[str]]:
    if not _BROADER_NORM:
        for k, v in BROADER.items():
            _BROADER_NORM[normalize(k)] = frozenset(normalize(x) for x in v)
    return _BROADER_NORM


def phrase_matches_label(phrase: str, label: str, broad: bool = True) -> bool:
    """Does a noun phrase refer to objects with this label?

    Rules (on normalised strings): exact; the phrase names a broader class containing the label;
    the label is the phrase plus modifiers ending in the phrase's head ("office chair" for "chair").
    """
    p, lab = normalize(phrase), normalize(label)
    if not p:
        return False
    if p == lab:
        return True
    if broad:
        b = _broader_norm().get(p)
        if b and lab in b:
            return True
        # label ends with the phrase as whole words: "kitchen cabinet" ~ "cabinet"
        if lab.endswith(" " + p):
            return True
    return False


def match_label(phrase: str, scene: Scene, broad: bool = True) -> np.ndarray:
    """Boolean mask of scene objects whose label the phrase names. Exact matches win: when any object's
    label matches the phrase exactly (normalised), only exact matches are returned."""
    key = (phrase, broad)
    cache = scene.cache.label_matches
    if key in cache:
        return cache[key]
    p = normalize(phrase)
    norm = scene.cache.norm_labels
    exact = np.array([lab == p for lab in norm], dtype=bool)
    if exact.any() or not broad:
        mask = exact
    else:
        mask = np.array([phrase_matches_label(phrase, lab, broad=True) for lab in scene.labels], dtype=bool)
        if not mask.any():
            nyu = scene.nyu_labels
            mask = np.array([bool(n) and normalize(n) == p for n in nyu], dtype=bool)
    cache[key] = mask
    return mask
