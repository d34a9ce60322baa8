"""Word tables of the offline compiler: function words, attributes, ordinals, superlatives, synonyms.

Everything here is data. Multi-word entries are tuples of lower-case tokens. The relation and viewpoint
phrase tables live in ``relations.py`` and ``view_phrases.py``; noun matching against scene labels in
``nouns.py``.
"""

from __future__ import annotations

import re
from functools import lru_cache

from ..scene.attributes import is_attribute_word as scene_is_attribute_word

# ------------------------------------------------------------------ text normalisation
CONTRACTIONS = {
    "isn't": "is not", "isnt": "is not", "aren't": "are not", "arent": "are not", "doesn't": "does not",
    "doesnt": "does not", "don't": "do not", "dont": "do not", "wasn't": "was not", "won't": "will not",
    "can't": "can not", "cannot": "can not", "it's": "it is", "its": "its", "that's": "that is",
    "thats": "that is", "there's": "there is", "theres": "there is", "you're": "you are", "youre": "you are",
    "you'll": "you will", "i'm": "i am", "im": "i am", "what's": "what is", "he's": "he is", "she's": "she is",
    "they're": "they are", "haven't": "have not", "hasn't": "has not", "shouldn't": "should not",
    "wouldn't": "would not", "let's": "let us", "one's": "one is", "here's": "here is",
}

ORDINAL_SUFFIX_RE = re.compile(r"^(\d+)(st|nd|rd|th)$")

# ------------------------------------------------------------------ function words (understood, no content)
DETERMINERS = {"the", "a", "an", "this", "these", "those", "that", "some", "any", "each", "every", "another",
               "other", "its", "their", "his", "her", "my", "your", "our", "both", "all", "same"}
# words that never carry meaning for grounding (verbs of existence, politeness, discourse)
FILLER = {
    "is", "are", "was", "were", "be", "been", "being", "am", "it", "which", "who", "whose", "there", "here",
    "please", "kindly", "you", "i", "we", "me", "us", "they", "them", "he", "she", "want", "need", "looking",
    "for", "correct", "target", "answer", "object", "item", "thing", "one", "ones", "choose",
    "find", "select", "pick", "locate", "identify", "click", "get", "grab", "show", "spot", "see", "can",
    "could", "would", "should", "will", "shall", "may", "might", "must", "do", "does", "did", "so", "just",
    "exactly", "directly", "immediately", "immediate", "very", "really", "quite", "slightly", "somewhat", "more",
    "most", "much", "also", "too", "only", "single", "alone", "located", "positioned", "placed", "situated",
    "set", "sitting", "standing", "lying", "laying", "resting", "found", "kept", "stored", "put", "is located",
    "of", "as", "than", "to", "at", "in", "on", "with", "by", "from", "and", "or", "but", "then", "if",
    "when", "while", "where", "whereas", "what", "how", "yes", "ok", "okay", "like", "has", "have", "having",
    "got", "own", "itself", "themselves", "yourself", "an", "up", "out", "over", "into", "onto", "off",
    "about", "around", "actually", "basically", "obviously", "clearly", "definitely", "im", "let",
    "say", "said", "called", "named", "known", "type", "kind", "sort", "style", "shape", "shaped", "colored",
    "coloured", "color", "colour", "looks", "look", "seems", "appears", "appear", "option", "choice",
    "instance", "piece", "part", "portion", "unit", "section", "area", "space", "place", "side",
    "room", "way", "group", "pair", "row", "bunch", "lot", "lots", "many", "few", "several",
    "number", "amount", "total", "both", "either", "neither", "whole", "entire", "full", "fully", "partially",
    "mostly", "almost", "nearly", "through", "via", "kind of", "sort of", "currently", "now", "still", "already",
}

PRONOUN_HEADS = {"one", "ones", "it", "object", "item", "thing", "things", "objects", "items", "stuff"}
# extents that only say an object is tall or wide ("floor to ceiling curtains"): understood, no constraint
EXTENT_PHRASES = {tuple(p.split()) for p in (
    "floor to ceiling", "from floor to ceiling", "floor to the ceiling", "from the floor to the ceiling",
    "from floor to the ceiling", "ceiling to floor", "from ceiling to floor", "wall to wall", "from wall to wall")}
MAX_EXTENT_LEN = max(len(p) for p in EXTENT_PHRASES)
# a device's power state ("a monitor that is turned on to a white screen", "the lamp that is turned on"): no
# relation ("on" is no support here) and nothing the scan shows
POWER_PHRASES = {(v, s) for v in ("turned", "switched", "powered") for s in ("on", "off")}
ANAPHORA = {"it", "them", "this", "that", "these", "those", "its", "their", "itself", "themselves"}

NEGATIONS = {"not", "no", "never", "n't", "nor", "except", "excluding", "unlike", "instead"}

NUMBER_WORDS = {"two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8, "nine": 9,
                "ten": 10, "pair": 2, "couple": 2, "both": 2}

ORDINALS = {"first": 1, "second": 2, "third": 3, "fourth": 4, "fifth": 5, "sixth": 6, "seventh": 7,
            "eighth": 8, "ninth": 9, "tenth": 10, "1st": 1, "2nd": 2, "3rd": 3, "4th": 4, "5th": 5,
            "6th": 6, "7th": 7, "8th": 8, "9th": 9, "10th": 10, "last": -1, "final": -1,
            "next": 0}  # "next" is handled by relation phrases first ("next to"); alone it is ignored

# superlatives / comparatives -> (ordering key, index into the ascending order: 0 = least, -1 = most)
#   keys: volume | height | length | footprint | largest_face | bottom (z) | left | front
SUPERLATIVES: dict[str, tuple[str, int]] = {
    "largest": ("volume", -1), "biggest": ("volume", -1), "larger": ("volume", -1), "bigger": ("volume", -1),
    "smallest": ("volume", 0), "smaller": ("volume", 0), "tiniest": ("volume", 0), "littlest": ("volume", 0),
    "tallest": ("height", -1), "taller": ("height", -1), "shortest": ("height", 0), "shorter": ("height", 0),
    "longest": ("length", -1), "longer": ("length", -1),
    "widest": ("footprint", -1), "wider": ("footprint", -1), "narrowest": ("footprint", 0),
    "narrower": ("footprint", 0), "thinnest": ("footprint", 0), "thinner": ("footprint", 0),
    "skinnier": ("footprint", 0), "skinniest": ("footprint", 0),
    "highest": ("bottom", -1), "higher": ("bottom", -1), "upper": ("bottom", -1), "uppermost": ("bottom", -1),
    "topmost": ("bottom", -1), "lowest": ("bottom", 0), "lower": ("bottom", 0), "lowermost": ("bottom", 0),
    "bottommost": ("bottom", 0), "elevated": ("bottom", -1),
    "leftmost": ("left", 0), "rightmost": ("left", -1), "left most": ("left", 0), "right most": ("left", -1),
    "frontmost": ("front", 0), "backmost": ("front", -1), "rearmost": ("front", -1),
}
# multi-word superlatives
SUPERLATIVE_PHRASES: dict[tuple[str, ...], tuple[str, int]] = {
    ("far", "left"): ("left", 0), ("far", "right"): ("left", -1), ("left", "most"): ("left", 0),
    ("right", "most"): ("left", -1), ("most", "left"): ("left", 0), ("most", "right"): ("left", -1),
    ("top", "most"): ("bottom", -1), ("bottom", "most"): ("bottom", 0),
    ("furthest", "to", "the", "right"): ("left", -1), ("farthest", "to", "the", "right"): ("left", -1),
    ("furthest", "to", "the", "left"): ("left", 0), ("farthest", "to", "the", "left"): ("left", 0),
    ("furthest", "right"): ("left", -1), ("farthest", "right"): ("left", -1), ("furthest", "left"): ("left", 0),
    ("farthest", "left"): ("left", 0), ("most", "to", "the", "right"): ("left", -1),
    ("most", "to", "the", "left"): ("left", 0), ("all", "the", "way", "to", "the", "left"): ("left", 0),
    ("all", "the", "way", "to", "the", "right"): ("left", -1), ("all", "the", "way", "left"): ("left", 0),
    ("all", "the", "way", "right"): ("left", -1), ("at", "the", "far", "left"): ("left", 0),
    ("at", "the", "far", "right"): ("left", -1), ("on", "the", "far", "left"): ("left", 0),
    ("on", "the", "far", "right"): ("left", -1), ("to", "the", "far", "left"): ("left", 0),
    ("to", "the", "far", "right"): ("left", -1), ("on", "the", "very", "left"): ("left", 0),
    ("on", "the", "very", "right"): ("left", -1), ("very", "top"): ("bottom", -1), ("very", "bottom"): ("bottom", 0),
    ("on", "the", "very", "top"): ("bottom", -1), ("on", "the", "very", "bottom"): ("bottom", 0),
    ("at", "the", "very", "top"): ("bottom", -1), ("at", "the", "very", "bottom"): ("bottom", 0),
    ("up", "high"): ("bottom", -1), ("down", "low"): ("bottom", 0),
}
MAX_SUP_LEN = max(len(k) for k in SUPERLATIVE_PHRASES)

# ------------------------------------------------------------------ attributes (fallback list)
COLOUR_WORDS = {
    "red", "maroon", "orange", "yellow", "green", "olive", "aqua", "blue", "navy", "purple", "pink", "white",
    "gray", "grey", "black", "brown", "beige", "tan", "teal", "turquoise", "cyan", "magenta", "violet",
    "silver", "gold", "golden", "cream", "ivory", "khaki", "lavender", "lilac", "burgundy", "crimson",
    "wooden", "wood", "metal", "metallic", "glass", "plastic", "leather", "fabric", "dark", "light", "pale",
    "bright", "colorful", "colourful", "striped", "patterned", "floral", "clear", "transparent",
}
SIZE_SHAPE_WORDS = {
    "big", "large", "huge", "giant", "massive", "small", "little", "tiny", "mini", "tall", "short", "long",
    "wide", "narrow", "thin", "skinny", "thick", "fat", "round", "circular", "square", "rectangular",
    "oval", "flat", "low", "high", "deep", "shallow", "cylindrical", "curved", "l", "tallish",
}
STATE_WORDS = {"open", "closed", "empty", "full", "folded", "stacked", "broken", "clean", "dirty"}


def fallback_is_attribute_word(word: str) -> bool:
    """Our own attribute words (those the attribute tool does not score are still not nouns)."""
    if word in COLOUR_WORDS or word in SIZE_SHAPE_WORDS:
        return True
    # "reddish", "redish", "bluish", "greyish": a colour with -ish
    if not word.endswith("ish") or len(word) < 6:
        return False
    stem = word[:-3]
    return bool({stem, stem + "e", stem[:-1]} & COLOUR_WORDS)


@lru_cache(maxsize=4096)
def is_attribute_word(word: str) -> bool:
    """Colour / size / shape word (the attribute tool's vocabulary, plus our fallback list)?"""
    return scene_is_attribute_word(word) or fallback_is_attribute_word(word)


@lru_cache(maxsize=4096)
def attribute_accepted(word: str) -> bool:
    """Does the attribute tool accept this word?"""
    return scene_is_attribute_word(word)


# ------------------------------------------------------------------ noun synonyms (extra to scene/labels.py)
# phrase -> list of label phrases it may name (tried in order; the first that exists in the scene wins,
# all existing ones are unioned when ``union`` is requested)
NOUN_SYNONYMS: dict[str, tuple[str, ...]] = {
    "entrance": ("door", "doorframe", "door frame"),
    "entry": ("door",),
    "entryway": ("door",),
    "doorway": ("door", "doorframe", "door frame"),
    "exit": ("door",),
    "way in": ("door",),
    "way out": ("door",),
    "guy": ("person",),
    "man": ("person",),
    "woman": ("person",),
    "lady": ("person",),
    "human": ("person",),
    "people": ("person",),
    "tv": ("tv", "television", "monitor"),
    "television": ("tv", "television", "monitor"),
    "telly": ("tv", "television"),
    "couch": ("couch", "sofa", "sofa chair", "loveseat"),
    "sofa": ("sofa", "couch", "loveseat"),
    "loveseat": ("loveseat", "sofa", "couch"),
    "fridge": ("refrigerator", "mini fridge", "fridge"),
    "refrigerator": ("refrigerator", "mini fridge", "fridge"),
    "trash can": ("trash can", "trash bin", "garbage bin", "recycling bin", "wastebasket", "bin"),
    "trashcan": ("trash can", "trash bin", "garbage bin", "recycling bin", "wastebasket"),
    "garbage can": ("trash can", "garbage bin", "trash bin", "recycling bin"),
    "garbage bin": ("garbage bin", "trash can", "trash bin", "recycling bin"),
    "garbage": ("trash can", "garbage bin", "trash bin"),
    "trash": ("trash can", "trash bin", "garbage bin"),
    "recycling bin": ("recycling bin", "recycle bin", "trash can", "trash bin"),
    "recycling can": ("recycling bin", "trash can"),
    "recycle bin": ("recycling bin", "trash can"),
    "bin": ("trash can", "recycling bin", "bin", "garbage bin", "trash bin", "storage bin"),
    "waste basket": ("trash can", "wastebasket"),
    "wastebasket": ("trash can", "wastebasket"),
    "nightstand": ("nightstand", "night stand", "end table"),
    "night stand": ("nightstand", "night stand", "end table"),
    "bedside table": ("nightstand", "end table"),
    "side table": ("end table", "side table", "nightstand"),
    "end table": ("end table", "side table", "nightstand"),
    "bookcase": ("bookshelf", "bookcase", "shelf"),
    "bookshelf": ("bookshelf", "bookcase", "shelf"),
    "shelf": ("shelf", "shelves", "bookshelf", "wall shelf"),
    "shelving": ("shelf", "bookshelf"),
    "dresser": ("dresser", "cabinet", "drawer"),
    "drawer": ("drawer", "dresser", "cabinet"),
    "cupboard": ("cabinet", "kitchen cabinet", "cabinets", "kitchen cabinets"),
    "cabinet": ("cabinet", "cabinets", "kitchen cabinet", "kitchen cabinets", "file cabinet", "bathroom vanity"),
    "kitchen cabinet": ("kitchen cabinet", "kitchen cabinets", "cabinet"),
    "file cabinet": ("file cabinet", "filing cabinet", "cabinet"),
    "filing cabinet": ("file cabinet", "filing cabinet", "cabinet"),
    "whiteboard": ("whiteboard", "white board", "board", "blackboard"),
    "white board": ("whiteboard", "white board", "board"),
    "chalkboard": ("blackboard", "chalkboard", "board", "whiteboard"),
    "blackboard": ("blackboard", "chalkboard", "board"),
    "board": ("board", "whiteboard", "blackboard", "bulletin board"),
    "monitor": ("monitor", "computer monitor", "screen", "tv", "television"),
    "screen": ("monitor", "screen", "tv", "television", "projector screen"),
    "computer": ("computer tower", "computer", "monitor", "laptop", "pc"),
    "pc": ("computer tower", "computer"),
    "cpu": ("computer tower", "computer"),
    "tower": ("computer tower", "tower"),
    "desk": ("desk", "table"),
    "table": ("table", "desk", "coffee table", "end table", "dining table"),
    "chair": ("chair", "office chair", "armchair", "sofa chair", "seat"),
    "seat": ("chair", "seat", "office chair", "armchair", "sofa chair", "stool", "sofa", "couch", "bench"),
    "stool": ("stool", "footstool", "ottoman"),
    "ottoman": ("ottoman", "footstool", "stool"),
    "footrest": ("footstool", "ottoman", "foot rest", "stool"),
    "foot rest": ("footstool", "ottoman", "footrest", "stool"),
    "footstool": ("footstool", "ottoman", "stool"),
    "armchair": ("armchair", "sofa chair", "chair"),
    "recliner": ("recliner", "massage chair", "armchair", "sofa chair"),
    "massage chair": ("massage chair", "recliner", "armchair"),
    "bunk": ("bunk bed", "loft bed"),
    "bunk bed": ("bunk bed", "loft bed", "bed"),
    "loft bed": ("loft bed", "bunk bed", "bed"),
    "sofa chair": ("sofa chair", "armchair", "chair"), "couch chair": ("sofa chair", "armchair", "chair"),
    "lounge chair": ("armchair", "sofa chair", "chair"), "easy chair": ("armchair", "sofa chair", "chair"),
    "arm chair": ("armchair", "sofa chair", "chair"), "accent chair": ("armchair", "sofa chair", "chair"),
    # chairs named by their wheels or swivel: the office chairs when the scene has both kinds
    "rolling chair": ("office chair", "chair"), "swivel chair": ("office chair", "chair"),
    "wheeled chair": ("office chair", "chair"), "rolly chair": ("office chair", "chair"),
    "computer chair": ("office chair", "chair"), "task chair": ("office chair", "chair"),
    "rug": ("rug", "carpet", "mat"),
    "carpet": ("carpet", "rug", "mat"),
    "mat": ("mat", "rug", "bath mat"),
    "lamp": ("lamp", "light", "table lamp", "floor lamp", "ceiling light"),
    "light": ("light", "lamp", "ceiling light"),
    "picture": ("picture", "pictures", "poster", "painting", "photo", "frame", "picture frame"),
    "painting": ("picture", "painting", "poster"),
    "poster": ("poster", "picture"),
    "photo": ("picture", "photo"),
    "frame": ("picture", "frame", "picture frame"),
    "sink": ("sink", "kitchen sink", "bathroom sink"),
    "basin": ("sink",),
    "tap": ("faucet",),
    "toilet": ("toilet",),
    "loo": ("toilet",),
    "commode": ("toilet",),
    "tub": ("bathtub", "tub"),
    "bath": ("bathtub",),
    "bath tub": ("bathtub",),
    "shower": ("shower", "shower curtain", "shower walls"),
    "plant": ("plant", "potted plant", "flower", "plants"),
    "flower": ("plant", "flower", "flowers"),
    "flowers": ("plant", "flower", "flowers"),
    "pillow": ("pillow", "cushion", "pillows"),
    "cushion": ("pillow", "cushion", "couch", "sofa", "armchair"),  # else the seat the cushions are part of
    "backpack": ("backpack", "bag"),
    "bag": ("bag", "backpack", "purse", "suitcase"),
    "suitcase": ("suitcase", "luggage", "bag"),
    "luggage": ("suitcase", "luggage"),
    "box": ("box", "boxes", "cardboard box"),
    "clothes": ("clothes", "clothing", "shirt", "jacket"),
    "clothing": ("clothes", "clothing"),
    "laptop": ("laptop", "computer"),
    "printer": ("printer", "copier"),
    "copier": ("copier", "printer"),
    "copy machine": ("copier", "printer"), "copying machine": ("copier", "printer"),
    "photocopier": ("copier", "printer"), "xerox": ("copier", "printer"),
    "keyboard": ("keyboard", "piano"),
    # a scan without curtain labels has them in its windows
    "curtain": ("curtain", "curtains", "shower curtain", "blinds", "window"),
    "curtains": ("curtain", "curtains", "window"),
    "blinds": ("blinds", "curtain", "window"),
    "windowsill": ("windowsill", "window"),
    "window sill": ("windowsill", "window"),
    "counter": ("counter", "kitchen counter", "bathroom counter"),
    "countertop": ("counter", "kitchen counter"),
    "oven": ("oven", "stove"),
    "stove": ("stove", "oven"),
    "microwave": ("microwave",),
    "heater": ("radiator", "heater"),
    "radiator": ("radiator", "heater"),
    "ac": ("air conditioner",),
    "air conditioning": ("air conditioner",),
    "washer": ("washing machine", "washer"),
    "dryer": ("clothes dryer", "dryer"),
    "mirror": ("mirror",),
    "window": ("window", "windowsill", "curtain", "curtains", "blinds"),
    "windows": ("window", "windowsill", "curtain", "curtains", "blinds"),
    "bed": ("bed", "bunk bed"),
    "wall": ("wall",),
    "floor": ("floor",),
    "ceiling": ("ceiling",),
    "stairs": ("stairs", "stair", "staircase"),
    "staircase": ("stairs", "staircase"),
    "bottle": ("bottle", "bottles", "water bottle"),
    "cup": ("cup", "mug"),
    "jug": ("jug", "jar", "pitcher", "vase", "bottle", "kettle"),
    "pitcher": ("pitcher", "jug", "jar", "vase", "kettle"),
    "jar": ("jar", "jug", "container", "bottle"),
    "mug": ("mug", "cup"),
    "book": ("book", "books"),
    "books": ("books", "book"),
    "paper towel dispenser": ("paper towel dispenser",),
    "soap": ("soap", "soap dispenser", "soap dish"),
    "towel": ("towel", "towels"),
    "towels": ("towel", "towels"),
    "shoe": ("shoe", "shoes"),
    "shoes": ("shoes", "shoe"),
    "cabinets": ("cabinets", "cabinet", "kitchen cabinets", "kitchen cabinet"),
    "closet": ("closet", "wardrobe", "closet door"),
    "wardrobe": ("wardrobe", "closet"),
    "bench": ("bench",),
    "piano": ("piano",),
    "fan": ("fan", "ceiling fan"),
    # parts of objects: nouns, but never objects of their own
    "backrest": (), "back rest": (), "armrest": (), "arm rest": (), "headboard": (), "head board": (),
    "footboard": (), "foot board": (), "handle": (), "knob": (), "leg": (), "drawer handle": (),
}

# anchors the scene may not have, read through the objects that stand where they are (anchors only, never a
# target: a radiator is no window). Each pair is a co-location measured over all ScanNet scans that have both
# labels (share of the first within 0.3 m of the second, box footprints): radiators stand under windows (89 %
# of radiators), counter tops on the base cabinets (kitchen counter / kitchen cabinets 97 %), kitchen appliances
# on the counter (coffee maker 91 %, stove 92 %, microwave 77 %), a stove under its range hood (100 %), a sink in
# its vanity or counter (90 / 85 %), a tv on its stand (100 %), a monitor on a desk (90 %), a keyboard at its
# monitor (98 %), toilet paper by the toilet (85 %); a bar is a counter.
ANCHOR_PROXIES: dict[str, tuple[str, ...]] = {
    "window": ("radiator", "heater"),
    "windows": ("radiator", "heater"),
    "air conditioner": ("radiator", "heater"),
    "air conditioning": ("radiator", "heater"),
    "ac": ("radiator", "heater"),
    "bar": ("counter", "kitchen counter", "kitchen island"),
    "counter": ("kitchen island", "kitchen cabinets", "kitchen cabinet", "cabinet", "cabinets"),
    "countertop": ("kitchen island", "kitchen cabinets", "kitchen cabinet", "cabinet", "cabinets"),
    "coffee maker": ("kitchen counter", "counter"),
    "coffee machine": ("kitchen counter", "counter"),
    "toaster": ("kitchen counter", "counter"),
    "kettle": ("kitchen counter", "counter"),
    "stove": ("range hood", "kitchen counter", "counter"),
    "oven": ("range hood", "kitchen counter", "counter"),
    "microwave": ("kitchen counter", "counter"),
    "sink": ("bathroom counter", "bathroom vanity", "kitchen counter", "counter"),
    "tv": ("tv stand",),
    "television": ("tv stand",),
    "monitor": ("desk",),
    "screen": ("desk",),
    "keyboard": ("monitor", "computer monitor", "desk"),
    "toilet": ("toilet paper", "toilet paper holder"),
}

# broad nouns naming every scene object of several labels at once (the union of those present)
BROAD_NOUNS: dict[str, tuple[str, ...]] = {
    "machine": ("washing machine", "clothes dryer", "dryer", "copier", "printer", "vending machine",
                "sewing machine", "coffee maker", "dishwasher", "ice machine"),
    "appliance": ("microwave", "toaster", "toaster oven", "coffee maker", "kettle", "stove", "oven", "refrigerator",
                  "mini fridge", "dishwasher", "washing machine", "clothes dryer", "dryer", "blender", "rice cooker",
                  "water cooler", "range hood"),
}

# a part named as the target ("there are two armrests on it"): the objects that have it, in order
PART_OWNERS: dict[str, tuple[str, ...]] = {
    "armrest": ("armchair", "chair", "office chair", "sofa chair", "sofa"),
    "arm rest": ("armchair", "chair", "office chair", "sofa chair", "sofa"),
    "backrest": ("chair", "office chair", "armchair"), "back rest": ("chair", "office chair", "armchair"),
    "headboard": ("bed",), "head board": ("bed",), "footboard": ("bed",), "foot board": ("bed",),
}

# label words of object parts ("doorframe", "window frame", "trash can lid"): such a label is never a label
# variant of the whole object's class
PART_LABEL_WORDS = {"frame", "doorframe", "lid", "sill", "windowsill", "handle", "knob", "leg"}

# words that are nouns of the room itself, not objects: phrases with these as anchors cannot be
# resolved to objects ("in the middle of the room")
ROOM_WORDS = {"room", "bathroom", "kitchen", "bedroom", "office", "space", "area", "hallway", "hall", "house",
              "apartment", "scene", "place", "building", "lobby", "lounge", "classroom"}

# navigation verbs (lead a command)
NAV_VERBS: dict[tuple[str, ...], str] = {
    ("go", "to"): "go", ("go",): "go", ("navigate", "to"): "go", ("navigate",): "go", ("take", "me", "to"): "go",
    ("bring", "me", "to"): "go", ("move", "to"): "go", ("move", "near"): "go", ("move", "next", "to"): "go",
    ("walk", "to"): "go", ("drive", "to"): "go", ("head", "to"): "go", ("head", "over", "to"): "go",
    ("proceed", "to"): "go", ("travel", "to"): "go", ("approach",): "go", ("visit",): "go",
    ("move", "towards"): "go", ("go", "towards"): "go", ("go", "near"): "go", ("go", "next", "to"): "go",
    ("get", "to"): "go", ("come", "to"): "go", ("drive",): "go", ("walk",): "go", ("move",): "go",
    ("go", "over", "to"): "go", ("then", "to"): "go", ("and", "then", "to"): "go", ("go", "by"): "go",
    ("stop", "at"): "go", ("stop", "by"): "go", ("reach",): "go", ("find", "your", "way", "to"): "go",
    ("go", "in", "between"): "go", ("go", "between"): "go", ("move", "between"): "go",
    ("pass", "between"): "go", ("pass",): "go", ("drive", "between"): "go",
}
NAV_SEPARATORS = {"then", "after", "afterwards", "next", "finally", "lastly", "and then", "later"}
