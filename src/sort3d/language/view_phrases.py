"""Viewpoint *phrases* of English (the language side; the scene-side observer geometry is elsewhere).

A viewpoint clause ("facing the bed", "as you walk in", "with your back to the wall", "standing at
the door", "looking at the front of the desk", "from the side you sit on it") sets the ``facing`` /
``standing_at`` / ``frame`` arguments of the view-dependent tools (left / right / front / behind and
the left-to-right / front-to-back orderings).

Each phrase maps to a role:
- ``facing``: the noun phrase that follows is what the observer faces;
- ``standing_at``: the noun phrase that follows is where the observer stands;
- ``back_to``: the observer stands at the following noun phrase, facing away from it (standing_at);
- ``front_of``: "looking at the front of X": the intrinsic frame of X (Sr3D convention);
- ``enter``: "as you walk in": the observer stands at the door (no noun phrase needed);
- ``sit_side``: "from the side you sit on it": the intrinsic frame of the seat.
"""

from __future__ import annotations


def _p(text: str) -> tuple[str, ...]:
    return tuple(text.split())


_RAW: dict[str, list[str]] = {
    "front_of": ["looking at the front of", "facing the front of", "look at the front of", "looking the front of",
                 "viewing the front of", "in front of and facing", "standing in front of and facing",
                 "looking at the front side of", "facing the front side of", "looking directly at the front of",
                 "facing the front face of", "looking at front of", "facing front of", "facing the fronts of",
                 "looking at the fronts of", "facing the front parts of", "looking at the front parts of",
                 "facing the front part of", "looking at the front part of", "facing the front sides of"],
    "facing": ["facing", "face", "looking", "facing towards", "facing toward", "looking at", "looking towards",
               "looking toward", "look at", "look towards", "look toward", "if you face", "when you face",
               "while facing", "when facing", "if facing", "as you face", "you are facing", "you're facing",
               "if you are facing", "when you are facing", "if you were facing", "facing the direction of",
               "looking in the direction of", "when looking at", "if looking at", "while looking at",
               "if you look at", "when you look at", "as you look at", "you are looking at",
               "if you are looking at", "when you are looking at", "looking straight at", "staring at",
               "turned towards", "turned toward", "with your face towards", "viewing", "looking from the front at",
               "if you stand facing", "standing facing", "stand facing", "standing and facing",
               # standing in front of X is looking at X from its front / from the room (not standing at X)
               "standing in front of", "stand in front of", "if you stand in front of", "when standing in front of",
               "if standing in front of", "if you are standing in front of", "when you are standing in front of",
               "you are standing in front of", "standing right in front of"],
    "standing_at": ["standing at", "standing by", "standing next to", "standing near",                     "standing beside", "stand at", "stand by", "stand next to",
                    "if you stand at", "if you stand by", "when you stand at",
                    "when standing at", "when standing by", "if standing at",
                    "if standing by", "from", "looking from", "viewed from",
                    "as seen from", "seen from", "coming from", "coming directly from", "coming straight from",
                    "coming in from", "walking in from", "walking from", "entering from", "coming out of",
                    "when coming from", "if coming from", "as you come from", "when you come from", "sitting at", "sitting on", "if you sit on",
                    "if you sit at", "sitting in", "while sitting on", "when sitting on", "from the perspective of",
                    "from the view of", "from the point of view of", "from the position of",
                    "if you are standing at", "if you are standing by",                     "when you are standing at", "you are standing at", "standing", "if you stand",
                    "when standing", "stand",
                    # body positions: where the speaker lies or sits
                    "lying in", "lying on", "laying in", "laying on", "if you lie in", "if you lie on",
                    "lying down on", "lying down in", "if you are lying in", "if you are lying on",
                    "if you were lying in", "if you were lying on", "seated at", "seated on", "seated in",
                    "if you are sitting on", "if you are sitting at", "if you are sitting in",
                    "if you were sitting on", "if you were sitting at", "if you were sitting in",
                    "when sitting at", "while sitting at", "sitting down at", "sitting down on",
                    "you are sitting on", "you are sitting at", "when you sit on", "when you sit at",
                    "if you sat on", "if you sat at"],
    "back_to": ["with your back to", "with your back against", "with your back facing", "back to",
                "with back to", "your back to", "your back is to", "your back against", "with your back towards",
                "with your back toward", "backs to", "facing away from", "with the back to"],
    "enter": ["as you walk in", "as you enter", "when you enter", "when you walk in", "upon entering",
              "on entering", "when entering", "as you come in", "when you come in", "entering the room",
              "walking in", "walking into the room", "walk in", "enter the room", "when you walk into the room",
              "as you walk into the room", "as you enter the room", "when you enter the room",
              "upon entering the room", "coming into the room", "coming in", "when you first walk in",
              "as you first walk in", "walking through the door", "as you walk through the door",
              "if you walk in", "if you enter", "if you enter the room", "if you walk into the room",
              "from the entrance", "from the door", "from the doorway", "at the entrance", "at the door",
              "from the entry", "entering", "through the door", "through the doorway", "through the entrance",
              "through the front door", "coming through the door", "going through the door"],
    "center": ["standing in the middle of the room", "standing in the center of the room", "in the middle of the room",
               "standing in the centre of the room", "from the middle of the room", "from the center of the room",
               "from the centre of the room", "in the center of the room", "standing in the room",
               "standing in the middle", "from the middle", "standing inside the room", "in the room",
               "if you stand in the middle of the room", "when standing in the middle of the room",
               "stand in the middle of the room", "if you are in the middle of the room",
               "if you are standing in the middle of the room", "you are in the middle of the room",
               "standing in the middle of room", "in middle of the room", "from the center", "at the center of the room"],
    "sit_side": ["from the side you sit on it", "from the side you sit on them", "from the side you sit on",
                 "from the side where you sit", "from the sitting side", "from the side you would sit on it",
                 "from the side you sit in it", "the side you sit on it"],
}

VIEW_PHRASES: dict[tuple[str, ...], str] = {}
for _role, _phrases in _RAW.items():
    for _ph in _phrases:
        VIEW_PHRASES.setdefault(_p(_ph), _role)

MAX_VIEW_LEN = max(len(k) for k in VIEW_PHRASES)

# words that open a viewpoint clause when followed by a view phrase ("when", "if", ...): understood fillers
VIEW_OPENERS = {"when", "if", "while", "as", "assuming", "suppose", "supposing", "imagine", "say", "once"}

# roles that only mark a viewpoint when they open a clause (sentence start, after a comma or an opener);
# elsewhere the same words are relations ("the chair facing the tv", "the lamp from the desk")
CLAUSE_ONLY_ROLES = {"facing", "standing_at"}

# the labels an "enter" viewpoint stands at, in order of preference
ENTRANCE_LABELS = ("door", "doorframe", "door frame", "doorway", "entrance", "entry")
