"""Relation phrases of English spatial language and how each relation kind becomes a toolbox call.

A relation phrase ("to the left of", "on top of", "closest to", "in the middle of") is matched by
longest match on tokens and yields a relation *kind*. ``RELATION_KINDS`` says how a kind is compiled:
which tool, how many anchors, whether it is a superlative (the order is the answer: "closest") and
which ordering stands in when the phrase has no anchor ("the chair on the left").
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class KindSpec:
    tool: str | None  # tool for the anchored form (None: no anchored form)
    n_anchors: int = 1  # 1, or 2 for between
    superlative: bool = False  # the tool's order IS the answer (closest/farthest)
    order: str | None = None  # for closest/farthest: "closest" | "farthest"
    # anchorless form: (ordering tool, index into its order) e.g. left -> (order_left_to_right, 0)
    bare: tuple[str, int | str] | None = None
    viewpoint: bool = False  # takes facing / standing_at / frame


RELATION_KINDS: dict[str, KindSpec] = {
    "near": KindSpec("find_near"),
    "closest": KindSpec("order_by_distance", superlative=True, order="closest", bare=("order_front_to_back", 0)),
    "farthest": KindSpec("order_by_distance", superlative=True, order="farthest", bare=("order_front_to_back", -1)),
    "between": KindSpec("find_between", n_anchors=2, bare=("order_left_to_right", "middle")),
    "on": KindSpec("find_on", bare=("order_bottom_to_top", -1)),
    "supporting": KindSpec("find_supporting"),
    "above": KindSpec("find_above", bare=("order_bottom_to_top", -1)),
    "below": KindSpec("find_below", bare=("order_bottom_to_top", 0)),
    "inside": KindSpec("find_inside"),
    "left": KindSpec("find_left", bare=("order_left_to_right", 0), viewpoint=True),
    "right": KindSpec("find_right", bare=("order_left_to_right", -1), viewpoint=True),
    "front": KindSpec("find_in_front_of", bare=("order_front_to_back", 0), viewpoint=True),
    "behind": KindSpec("find_behind", bare=("order_front_to_back", -1), viewpoint=True),
    "corner": KindSpec("find_objects_near_room_corner", n_anchors=0, bare=("find_objects_near_room_corner", 0)),
    "middle": KindSpec("find_between", n_anchors=2, bare=("order_left_to_right", "middle")),
    "top": KindSpec("find_on", bare=("order_bottom_to_top", -1)),
    "bottom": KindSpec("find_below", bare=("order_bottom_to_top", 0)),
    "across": KindSpec("find_in_front_of", viewpoint=True, bare=("order_front_to_back", -1)),
    "facing": KindSpec("find_in_front_of", viewpoint=True),  # the object's own front (orientation.py)
    "back_to": KindSpec("find_behind", viewpoint=True),  # "with its back to the wall": its back (orientation.py)
    "with": KindSpec("find_near"),  # "the shelf with a picture frame": near / supporting, soft
    "has_on": KindSpec("find_supporting"),  # "with X on top", "has X on it"
    "contains": KindSpec("find_supporting"),  # "containing X": X on or in it
    "far": KindSpec("order_by_distance", superlative=True, order="farthest"),
    # "at the end of the table", "at the long side of the table": by that part of the anchor's footprint
    # (placement.py); the plain "near" reading when the anchor has no ends
    "end_of": KindSpec("find_near"),
    "tucked": KindSpec("find_near"),
    "untucked": KindSpec("find_near"),  # "the chair pulled out from the table": at it, the farthest out
    # "against the wall", "touching the desk": in contact, a gap of at most CONTACT_GAP
    "against": KindSpec("find_near"),
    "long_side": KindSpec("find_near"),
    # "on the side of the table by the window", "the far side of the desk": the side another object (the viewer)
    # names (placement.side_order); "near" when no side can be told
    "side_of": KindSpec("find_near"),
    # "by itself", "the lone chair": ranked against the other members of the target's own class
    "alone": KindSpec(None, n_anchors=0, bare=("rank_within_group", "isolated")),
    # the object's own front against the viewer: "it is facing the viewer", "this chair is facing away"
    "faces_viewer": KindSpec(None, n_anchors=0),
    "back_to_viewer": KindSpec(None, n_anchors=0),
    "faces_left": KindSpec(None, n_anchors=0),  # "this chair is facing left": its front to the viewer's left
    "faces_right": KindSpec(None, n_anchors=0),
    # "facing up and right", "facing the bottom left": the front along the viewer's image diagonals (up = away
    # from the viewer, down = toward the viewer; ScanRefer's annotators looked down on the scan)
    "faces_up_left": KindSpec(None, n_anchors=0),
    "faces_up_right": KindSpec(None, n_anchors=0),
    "faces_down_left": KindSpec(None, n_anchors=0),
    "faces_down_right": KindSpec(None, n_anchors=0),
}

# relation kinds that never take an anchor noun phrase ("the lone chair": chair is the target)
IMAGE_FACING_KINDS = {"faces_up_left", "faces_up_right", "faces_down_left", "faces_down_right"}
NO_ANCHOR_KINDS = {"alone", "faces_viewer", "back_to_viewer", "faces_left", "faces_right"} | IMAGE_FACING_KINDS
# the object's own front against the viewer
VIEWER_FACING_KINDS = {"faces_viewer", "back_to_viewer", "faces_left", "faces_right"} | IMAGE_FACING_KINDS


def _p(text: str) -> tuple[str, ...]:
    return tuple(text.split())


_RAW: dict[str, list[str]] = {
    "near": ["near", "near to", "nearby", "next to", "right next to", "directly next to", "beside", "besides",
             "by", "right by", "close to", "very close to", "adjacent to", "adjacent", "alongside",
             "along",
             "at the side of", "on the side of", "at", "neighboring", "neighbouring", "around",
             "hanging on", "mounted on", "attached to",
             "in line with", "lined up with", "by the side of", "closeby", "close by",
             "towards", "toward", "up to", "next", "on the edge of",
             "in the vicinity of", "within reach of", "nestled by", "the nearest to",
             "that is near", "is near", "not far from", "on the same wall as", "same wall as",
             "on the same side as", "same side as", "along the same wall as", "on the same wall with",
             "covering", "covers", "surrounded by", "surrounding", "surrounds", "that surrounds", "straddled by",
             "flanked by", "on the near side of", "near side of", "on the close side of"],
    "closest": ["closest to", "closest", "nearest to", "nearest", "the closest to", "closer to", "closer",
                "nearer to", "nearer", "most near", "the nearest", "closes to", "clostest to", "closet to",
                "closests to", "closest from", "nearest from", "closer from", "closest by", "closest with",
                # the viewer's side (anchorless: nearest the observer): "on the near side", "closest to us"
                "on the near side", "near side", "on the close side", "close side", "on our side",
                "on your side", "on this side", "closest to us", "closest to you", "closest to me",
                "closest to the viewer", "nearest to us", "nearest to you", "nearest to the viewer",
                "nearest the viewer", "closer to us", "closer to you", "closer to the viewer",
                "closest to the camera", "nearest to the camera"],
    "farthest": ["farthest from", "furthest from", "farthest", "furthest", "farther from", "further from",
                 "farther", "further", "far from", "far away from", "far away", "away from", "most distant from",
                 "most distant", "distant from", "furthest away from", "farthest away from", "furthest to",
                 "farthest to", "far", "furthest away", "farthest away", "the farthest from",
                 "on the far side of", "at the far end of", "on the opposite side of", "opposite side of",
                 "at the opposite end of", "on the other side of", "other side of", "opposite end of",
                 "separate from", "separated from",
                 # the side away from the viewer (anchorless): "this radiator is on the far side"
                 "on the far side", "at the far side", "far side", "in the far side", "to the far side",
                 "at the far end", "on the far end", "far end", "farthest from us", "farthest from you",
                 "furthest from us", "furthest from you", "farthest from the viewer",
                 "furthest from the viewer"],
    "between": ["between", "in between", "inbetween", "betwixt", "sandwiched between", "in the middle of",
                "in the center of", "in the centre of", "middle of", "center of", "centre of", "amongst",
                "among"],
    "on": ["on", "on top of", "atop", "upon", "onto", "lying on", "laying on", "sitting on", "resting on",
           "placed on", "set on", "sitting atop", "sits on", "rests on", "lies on", "lays on", "on the top of",
           "on top", "supported by", "sitting on top of", "resting on top of", "standing on", "stands on",
           "on the surface of", "is on", "that is on", "kept on", "stored on", "stacked on", "over top of",
           "stacked on top of", "placed on top of", "kept on top of", "set on top of", "lying on top of",
           "laying on top of", "sits on top of", "sat on top of", "stored on top of", "piled on top of"],
    "supporting": ["supporting", "supports", "holding", "holds", "holding up", "underneath of", "carrying",
                   "supporting the weight of"],
    "above": ["above", "over", "hanging above", "hanging over", "mounted above", "higher than", "up above",
              "on the wall above", "just above", "directly above", "right above", "overlooking"],
    "below": ["below", "under", "beneath", "underneath", "under neath", "lower than", "down below",
              "just below", "directly below", "right below", "directly under", "right under", "beneath of",
              "under the"],
    "inside": ["in", "inside", "inside of", "within", "into", "in the inside of", "contained in",
               "stored in", "placed in", "sitting in", "hanging in", "kept in", "enclosed in", "in the back of"],
    "left": ["left of", "to the left of", "on the left of", "on the left side of", "left side of",
             "to the left side of", "on the left hand side of", "to the left hand side of", "left hand side of",
             "at the left of", "at the left side of", "on left of", "on left side of", "to left of",
             "on the left", "to the left", "on the left side", "the left", "left", "left side", "on left",
             "at the left", "left hand side", "on your left", "to your left", "on the left hand side",
             "left of the", "lefthand", "left hand", "to the immediate left of", "immediately left of",
             "immediately to the left of", "directly to the left of", "just left of", "just to the left of",
             "directly left of", "to the direct left of"],
    "right": ["right of", "to the right of", "on the right of", "on the right side of", "right side of",
              "to the right side of", "on the right hand side of", "to the right hand side of",
              "right hand side of", "at the right of", "at the right side of", "on right of", "on right side of",
              "to right of", "on the right", "to the right", "on the right side", "the right", "right",
              "right side", "on right", "at the right", "right hand side", "on your right", "to your right",
              "on the right hand side", "righthand", "right hand", "to the immediate right of",
              "immediately right of", "immediately to the right of", "directly to the right of", "just right of",
              "just to the right of", "directly right of", "to the direct right of"],
    "front": ["in front of", "front of", "in the front of", "at the front of", "before", "in front",
              "in the front", "front", "at the front", "on the front of", "on the front side of",
              "directly in front of", "right in front of", "just in front of", "front side of"],
    "behind": ["behind", "in back of", "on the back of", "at the back of", "back of", "in the back",
               "at the back", "back", "on the back side of", "behind of", "at the rear of", "rear of",
               "in the rear", "rear", "at the rear", "on the rear of", "to the back of", "directly behind", "right behind", "just behind",
               "back side of", "the back of"],
    "corner": ["in the corner", "in a corner", "in the corner of", "corner of", "in corner", "corner",
               "at the corner", "at the corner of", "into the corner", "cornered", "in the far corner",
               "in the back corner"],
    "middle": ["in the middle", "in the center", "in the centre", "middle", "center", "centre",
               "the middle one", "in the middle one"],
    "top": ["at the top", "on the top", "top", "at the top of", "top of", "on the top shelf", "the top"],
    "bottom": ["at the bottom", "on the bottom", "bottom", "at the bottom of", "bottom of", "the bottom",
               "on the floor", "on the ground"],
    "across": ["across from", "across", "opposite", "opposite of", "opposite to", "opposite from",
               "across the room from", "diagonal from", "diagonally across from", "across of"],
    "facing": ["facing", "faces", "that faces", "pointed at", "pointing at", "pointing towards",
               "turned towards", "oriented towards", "looking at", "facing towards", "facing toward",
               "aimed at"],
    "back_to": ["with its back to", "with its back towards", "with its back toward", "with its back facing",
                "with its back against", "its back to", "its back towards", "its back toward", "its back facing",
                "its back is to", "its back is facing", "has its back to", "with the back facing", "back facing",
                "with their backs to", "their backs to", "backs facing", "facing away from", "turned away from",
                "pointing away from", "with its backrest to", "with its backrest facing", "backrest facing",
                "the back of it is facing", "the back of it faces", "back of it is facing", "back of it faces"],
    "with": ["with", "that has", "which has", "has", "have", "having", "that have", "featuring", "showing",
             "displaying", "with a"],
    "alone": ["by itself", "all by itself", "by themselves", "by its self", "by it self", "on its own",
              "on their own", "all on its own", "alone", "all alone", "standing alone", "stands alone", "lone",
              "solitary", "isolated", "on its lonesome", "separate from the others", "separate from the rest",
              "separated from the others", "separated from the rest", "apart from the others",
              "apart from the rest", "away from the others", "away from the rest", "far from the others",
              "farthest from the others", "furthest from the others", "set apart", "off by itself",
              "off on its own", "away from all the others", "away from everything"],
    "end_of": ["at the end of", "at the foot of", "at the head of", "at either end of", "at one end of",
               "on either end of", "at the ends of", "at the short end of", "at the short side of",
               "on the short side of", "at the narrow end of", "on the short end of", "at the shorter side of",
               "on the shorter side of", "sitting at the end of", "at the very end of"],
    "against": ["against", "up against", "pushed against", "leaning against", "touching", "in contact with",
                "flush with", "hugging", "right against", "directly against", "pushed up against", "butted against",
                "butted up against", "tight against", "flat against", "resting against", "placed against",
                "sitting against", "standing against", "backed against", "flush against", "pressed against"],
    "tucked": ["pushed into", "tucked under", "tucked into", "pushed under",
               "pulled into", "pulled under", "pulled up to", "pulled in to", "pushed in to", "slid under", "slid into",
               "tucked in to", "tucked beneath", "pushed beneath", "pulled up against"],
    "untucked": ["pulled out from", "pulled out from under", "pushed away from", "pulled away from", "pulled back from",
                 "pulled back away from", "pulled out of", "pushed out from", "pulled out away from"],
    "long_side": ["at the long side of", "on the long side of", "along the long side of", "at the longer side of",
                  "on the longer side of"],
    "contains": ["containing", "contains", "that contains", "full of", "filled with", "holding"],
    "faces_viewer": ["facing the viewer", "facing us", "facing you", "facing me", "facing toward us",
                     "facing towards us", "facing toward you", "facing towards you", "facing toward the viewer",
                     "facing towards the viewer", "faces the viewer", "faces us", "faces you", "facing the camera",
                     "faces the camera", "facing forward", "facing forwards", "faces forward", "facing front",
                     "facing out toward us", "facing out towards us", "pointed toward us", "turned toward us",
                     "turned towards us", "facing viewer", "faces viewer", "facing towards viewer",
                     "facing toward viewer"],
    # not "facing the left / right": "the door facing the right side of the desk" faces the desk
    "faces_left": ["facing left", "facing to the left", "faces left", "faces to the left", "turned to the left",
                   "turned left", "pointing left", "pointing to the left", "facing leftward", "facing leftwards"],
    "faces_right": ["facing right", "facing to the right", "faces right", "faces to the right",
                    "turned to the right", "turned right", "pointing right", "pointing to the right",
                    "facing rightward", "facing rightwards"],
    "back_to_viewer": ["facing away", "faces away", "facing away from us", "facing away from you",
                       "facing away from the viewer", "turned away", "turned away from us", "with its back to us",
                       "with its back to you", "with its back to the viewer", "its back to us", "back to us",
                       "its back facing us", "with its back facing us", "facing backwards", "facing backward"],
}

def _image_diagonal_phrases(vertical: str, side: str) -> list[str]:
    """"facing up and (to the) right", "facing right and up", "facing (to) the top right" (no plain "facing
    up": that is often about a lamp or a book)."""
    ups = ["up", "upward", "upwards"] if vertical == "up" else ["down", "downward", "downwards"]
    edge = "top" if vertical == "up" else "bottom"
    out = []
    for verb in ("facing", "faces", "pointing", "pointed", "turned"):
        for u in ups:
            out += [f"{verb} {u} and {side}", f"{verb} {u} and to the {side}", f"{verb} {side} and {u}",
                    f"{verb} to the {side} and {u}"]
        out += [f"{verb} the {edge} {side}", f"{verb} to the {edge} {side}", f"{verb} {edge} {side}"]
    return out


for _v, _s in (("up", "left"), ("up", "right"), ("down", "left"), ("down", "right")):
    _RAW[f"faces_{_v}_{_s}"] = _image_diagonal_phrases(_v, _s)
# compass directions follow no frame the scene records (docs/language.md, branch `view`): "north of the
# table", "to the southeast of the couch", "on the southern side of the table" keep their anchor as *near*
# instead of dropping the whole relation; "on the northern end of the table" is at its end
_COMPASS = ["north", "south", "east", "west", "northeast", "northwest", "southeast", "southwest", "north east",
            "north west", "south east", "south west", "northern", "southern", "eastern", "western",
            "northeastern", "northwestern", "southeastern", "southwestern"]
for _d in _COMPASS:
    _RAW["near"] += [f"{_d} of", f"to the {_d} of", f"{_d} from", f"on the {_d} side of", f"{_d} side of",
                     f"at the {_d} side of", f"on {_d} side of", f"to the {_d} side of"]
    _RAW["end_of"] += [f"on the {_d} end of", f"at the {_d} end of"]

RELATION_PHRASES: dict[tuple[str, ...], str] = {}
for _kind, _phrases in _RAW.items():
    for _ph in _phrases:
        if _ph.split()[0] in {"that", "which", "is", "the"}:
            continue  # phrases must start with their own word: "that is on the left" = that is + on the left
        RELATION_PHRASES.setdefault(_p(_ph), _kind)
# "under the" above is a convenience for "under the X" (kept below with the determiner stripped)
RELATION_PHRASES.pop(("under", "the"), None)
RELATION_PHRASES.pop(("left", "of", "the"), None)
RELATION_PHRASES.pop(("with", "a"), None)

MAX_RELATION_LEN = max(len(k) for k in RELATION_PHRASES)

# tails after "with X" / "has X" that turn it into "X is on the target"
SUPPORT_TAILS: list[tuple[str, ...]] = [
    _p(t) for t in ["on top of it", "on top of them", "on its top", "on their top", "on top", "on it",
                    "on them", "on top of that", "sitting on it", "on it's top", "on the top", "resting on it",
                    "in it", "inside it", "inside", "in them", "on", "over it"]
]
SUPPORT_TAILS.sort(key=len, reverse=True)

CONTACT_GAP = 0.3  # metres between two boxes that still touch ("against the wall"): scans leave gaps

# relation kinds whose anchor is a room structure that may be absent from the scene: near the wall
STRUCTURE_FALLBACK = {"wall": "near", "floor": "bottom", "ceiling": "top"}
