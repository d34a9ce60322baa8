"""Stage 3: chunks -> ``Parse`` (target noun phrase with its relations, viewpoint clauses).

A left-to-right reading of the chunks (``chunks.py``). The target is the first noun phrase that is
not in a viewpoint clause and not the anchor of a relation. Every relation phrase takes the noun
phrase(s) after it as anchors ("between A and B" takes two) and attaches to the target; it attaches
to the previous anchor instead (nesting: "the pillow on the couch next to the window") when it
follows that anchor directly and the anchor's class has several instances in the scene. Relation
phrases before the target attach to it too ("next to the door, the chair"). Negation ("not",
"isn't", "without", "not the one by ...") marks the next constraint as an exclusion.

The chunk sequence given to the parser is never changed: a viewpoint phrase re-read as a relation
("the chair facing the desk") is replaced in the parser's own copy.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import replace

from ..scene import labels as L
from . import lexicon as lx
from .chunks import Chunk, ChunkKind, chunk
from .mentions import Mention, Mod, Parse, View
from .nouns import NounIndex
from .regions import region_key
from .relations import NO_ANCHOR_KINDS, RELATION_PHRASES, SUPPORT_TAILS
from .tokens import tokenize
from .view_phrases import CLAUSE_ONLY_ROLES, VIEW_OPENERS

__all__ = ["Chunk", "ChunkKind", "Mention", "Mod", "Parse", "View", "chunk", "parse_chunks", "parse_tokens",
           "tokenize"]

K = ChunkKind

PART_WORDS = {"headboard", "foot", "foot board", "footboard", "head", "side", "end", "edge", "top", "bottom", "front",
              "back", "part", "half", "arm", "leg", "seat", "surface", "face", "corner", "base", "rest", "backrest"}
_POSITION_ADJ: dict[str, tuple[str, int | str]] = {
    "top": ("bottom", -1), "bottom": ("bottom", 0), "left": ("left", 0), "right": ("left", -1),
    "middle": ("left", "middle"), "center": ("left", "middle"), "centre": ("left", "middle"),
    "front": ("front", 0), "back": ("front", -1), "rear": ("front", -1), "far": ("front", -1),
}
_POSITION_TOKENS = set(_POSITION_ADJ) | {"side", "hand", "most"}
_POSITION_KIND = {"top": "top", "bottom": "bottom", "left": "left", "right": "right", "middle": "middle",
                  "center": "middle", "centre": "middle", "front": "front", "back": "behind", "rear": "behind"}
# group nouns: "a roll of", "a stack of", "a pile of", "a row of", "a set of" name their members
GROUP_WORDS = {"roll", "stack", "pile", "row", "set", "bunch", "group", "pair", "collection", "cluster", "heap",
               "line", "column", "series", "bundle", "ream"}
_STYLE_WORDS = {"type", "kind", "sort", "style", "looking", "colored", "coloured", "shaped", "sized", "toned"}
GENERIC_HEADS = {"object", "item", "thing"}  # "the object is a table": a later specific noun names it
_DIRECTION_WORDS = {"left", "right", "top", "bottom", "up", "down", "away", "forward", "forwards", "outward",
                    "outwards", "inward", "inwards", "north", "south", "east", "west", "front", "back", "backward",
                    "backwards", "sideways", "upward", "upwards", "downward", "downwards", "straight", "ahead"}
_SELECT_CUES = {"choose", "select", "pick", "find", "correct", "want", "answer", "target", "locate", "identify",
                "looking"}  # "looking for" (one chunk)
_NP_START = {K.DET, K.ATTR, K.NOUN, K.PRON, K.NUM, K.SUP, K.ORD}
_BETWEEN_KINDS = {"between", "middle"}
_SIDE_WORDS = {"side", "half"}  # "on the far side", "on this half of the room"
_PRENOUN_FILLERS = {"single", "only", "same", "whole", "entire", "own", "several", "many", "few"}
_QUANTIFIERS = {"several", "many", "few", "lots", "multiple"}  # may open an anchor noun phrase (plural)
_ONTO_WORDS = {"on", "at", "along", "against", "by", "near"}  # "on the right wall": a position word before the noun
_PART_FILLERS = {"side", "part", "portion", "section", "half", "end", "corner", "edge"}
_PART_SHAPES = {"short", "long", "narrow", "wide"}  # "the short side of the table": the side's, not the table's
# parts of a footprint that are relations of their own (placement.py): "at the end of the table"
_PART_KINDS = {"end": "end_of", "ends": "end_of", "head": "end_of", "foot": "end_of", "short side": "end_of",
               "short end": "end_of", "narrow side": "end_of", "narrow end": "end_of", "long side": "long_side",
               "wide side": "long_side", "long edge": "long_side"}
_ON_PARTS = {"top", "surface", "seat"}
_ON_GROUND = {("the", "floor"), ("the", "ground")}  # the last words of "on the floor" / "on the ground"
# relations to a part of one anchor's footprint: "a table at the head of the table" names that table twice
_PART_OF_KINDS = {"end_of", "long_side", "side_of", "middle_of", "tucked", "untucked"}
_MIDDLE_WORDS = {"middle", "center", "centre"}
# parts that end their owner: "at the headboard" is at the head of the bed
_END_PARTS = {"headboard": "head", "head board": "head", "footboard": "foot", "foot board": "foot"}
# what names the side of an anchor after it: "the side of the table by / near / facing / closest to the window"
_SIDE_REF_KINDS = {"near", "closest", "facing"}
_SIDE_REF_KEPT = {"near", "closest"}  # side references that are also relations of the target
_VIEW_FACES = {"left": "viewer_left", "right": "viewer_right", "behind": "viewer_far", "front": "viewer_near"}
_VIEWER_SIDE = {"far": "viewer_far", "other": "viewer_far", "near": "viewer_near", "close": "viewer_near",
                "closer": "viewer_near", "nearer": "viewer_near"}
# part words the chunker reads as (anchorless) relations: "a black back", "a curved top"
_PART_RELS = {"back", "top", "bottom", "front", "side"}
# "sitting / resting / lying on the side of the bed": a posture verb puts it on that rim of the object, not by it
_RIM_PARTS = {"side", "edge", "corner", "end"}  # "on the top of X" is on X; "on the end / side / edge of X" is by X
# relations that describe the noun right before them ("the wall with two pictures", "the desk with a lamp on it")
_FRONTLESS_WORDS = {"table", "tables", "desk", "desks", "counter", "counters", "island"}  # nothing faces from them
_DESCRIBING_KINDS = {"with", "has_on", "supporting", "contains"}
_MULTI_ANCHOR_KINDS = {"near", "against", "closest", "farthest", "with", "on", "above", "below"}
_PLURAL_DETS = {"these", "those", "both", "all"}
_OTHER_WORDS = {"other", "another", "similar", "identical", "twin"}  # "another chair", "two other monitors", "a similar lamp"
_PLURAL_PRONOUNS = {"them", "ones", "these", "those", "their"}
_ANCHOR_LEAD = {"of", "to", "the", "from", "with", "at", "in", "on", "by"}
_DOOR_WORDS = {"door", "doorway", "entrance", "entry", "doorframe", "door frame", "exit", "gate"}
_ENTER_LEAD = {"through", "by", "from", "at", "via", "into", "in"}
_ORDINAL_GAP = {"from", "to", "on", "of", "the", "one", "in", "at", "your", "my", "counting", "starting"}
_STRUCTURES = {"wall", "floor", "ceiling"}
# a wall spans floor to ceiling: "on the wall under a picture", "on a wall over the couch" say where the
# target is on it, so a vertical relation after a structure anchor constrains the target, not the wall
_VERTICAL_KINDS = {"above", "below"}
_SIDE_OPENERS = {"keeping", "keep", "having", "put", "putting", "place", "placing"}  # "keeping the door on your left"
_SIDE_LINKS = {"is", "are", "be", "to", "'s"}  # "when the bed is to your left"
# "below it is a copier": the object named after "it is" stands in the relation to the target, so the target
# stands in the inverse relation to it
_INVERSE_KIND = {"above": "below", "below": "above", "on": "has_on", "top": "has_on", "has_on": "on",
                 "supporting": "on", "left": "right", "right": "left", "front": "behind", "behind": "front",
                 "near": "near", "against": "against", "across": "across", "inside": "contains", "contains": "inside"}
# "has a lamp placed on it", "with towels hanging below it": the relation of a possessed object to its host
_PLACED_TAIL_KINDS = {"on", "top", "inside", "above", "below", "near", "against", "left", "right", "front", "behind"}
_SUPPORT_SIDES = {"on", "top", "inside"}  # ... that the host holds it ("has_on")
_PARTICIPLES = {"hanging", "hung", "sitting", "sat", "lying", "laying", "resting", "placed", "kept", "stored",
                "standing", "stacked", "piled", "set", "mounted", "attached", "leaning", "displayed", "located",
                "positioned", "put", "left", "lined", "arranged", "seated", "perched", "draped", "scattered"}
# generic nouns that, as an anchor with a determiner or attributes, name some object of any class
_GENERIC_ANCHORS = {"item", "items", "object", "objects", "thing", "things", "stuff"}
_SIDE_OF = {"left": "left", "right": "right", "above": "above", "over": "above", "below": "below",
            "under": "below", "beneath": "below", "underneath": "below", "front": "front", "behind": "behind"}
_OPPOSITE_SIDES = [{"left", "right"}, {"above", "below"}, {"front", "behind"}]
_BOTH_SIDES = re.compile(
    r"^(?:(?:on|to|at) )?(?:the |its )?(?P<a>left|right|above|over|below|under|beneath|underneath)(?: hand)?(?: side)?"
    r" (?:and|&) (?:(?:on|to|at) )?(?:the |its )?(?P<b>left|right|above|over|below|under|beneath|underneath)"
    r"(?: hand)?(?: side)?(?: of (?:it|them)| it| them)?(?= |$)"
    r"|^(?:on|at) (?:both|either|each|the two) sides?(?: of (?:it|them))?(?= |$)")
_INDEFINITE_PRONOUNS = {"anything", "something", "nothing"}
_GENERIC_PLURALS = {"items", "objects", "things", "stuff"}
# anchorless relations of another object that need an object to hold: "there is a lamp on top" (of the target)
_IMPLICIT_TARGET_KINDS = {"on", "top", "above", "below", "inside"}
_POSTURE_WORDS = {"flat", "upright", "down", "up", "open", "sideways", "vertically", "horizontally", "loosely"}
_VERB_FORMS = {"sits", "sit", "rests", "lies", "lays", "stands", "hangs", "is", "are"}  # "the desk the lamp sits on"
_SEEN_LEAD = {"can", "could", "also", "be", "clearly", "easily"}
_FIXED_PARTICIPLES = {"mounted", "hung", "attached", "fixed", "bolted", "affixed"}
_PLACED_VERBS = {"is", "are", "sits", "sit", "stands", "stand", "hangs", "hang", "lies", "lie", "rests"}


def _int(v: object) -> int:
    return int(v)  # type: ignore[call-overload]


class _Parser:
    def __init__(self, chunks: Sequence[Chunk], index: NounIndex):
        self.c: list[Chunk] = list(chunks)  # the parser's own copy (re-read chunks are replaced here)
        self.index = index
        self.i = 0
        self.p = Parse()
        self.last_anchor: Mention | None = None
        self.last_anchor_end = -1  # chunk index just after the last anchor noun phrase
        self.view_obj: Mention | None = None
        self.pending: list[Mod] = []  # relations before the target
        self.neg = False
        self.pos = 0
        self.used: set[int] = set()  # chunk indices understood
        self._pron: Mention | None = None  # "the one ..." before the target noun
        self._said_one = False  # that pronoun was (also) "one" ("it is the one on the left")
        self._against_it: Mention | None = None  # an object described against the class-less target
        self.mentions: list[Mention] = []  # noun phrases read so far (for pronoun antecedents)
        self._anchor_before: Mention | None = None
        self._loose: Mention | None = None  # the last noun phrase that is neither target nor anchor
        self._rel_mod: tuple[int, Mod] | None = None  # the last relation read: (chunk index, its Mod)
        self._seen: tuple[int, Mention] | None = None  # "a sink can be seen ...": (chunk index after it, the phrase)
        self._seen_group: list[Mention] = []  # ... with the objects conjoined before it ("a table and a chair")
        # the subject of the current sentence when it is another object ("this table is in the corner.",
        # "there is a couch in the room."): the sentence's relations describe it, not the target
        self._subject: Mention | None = None
        # the relation an opening "on it is a lamp" was just inverted onto: (chunk index after its subject, Mod)
        self._inverted: tuple[int, Mod] | None = None
        # an "and" read as another "has" ("it has a monitor on top and a keyboard in front of it"): (index, first)
        self._possessed_and: tuple[int, Mod] | None = None
        self._target_end = -1  # chunk index after the target's own noun phrase
        self._subject_end = -1  # ... after the current sentence's other-object subject
        self._subject_group: list[Mention] = []  # that subject and the ones conjoined before it
        self._loose_end = -1  # ... after the last loose noun phrase

    # -------------------------------------------------------------- helpers
    def peek(self, k: int = 0) -> Chunk | None:
        j = self.i + k
        return self.c[j] if 0 <= j < len(self.c) else None

    def kind_at(self, j: int) -> ChunkKind | None:
        return self.c[j].kind if 0 <= j < len(self.c) else None

    def mark(self, j: int) -> None:
        self.used.add(j)

    def mark_range(self, a: int, b: int) -> None:
        self.used.update(range(a, b))

    def next_pos(self) -> int:
        p = self.pos
        self.pos += 1
        return p

    def clause_start(self) -> bool:
        j = self.i - 1
        while j >= 0 and (self.c[j].kind == K.FILL and self.c[j].word not in VIEW_OPENERS
                          or self.c[j].word in {"your", "you", "i", "we"}):
            if self.c[j].word == "they":
                return False  # "they are facing a table": the described objects' own facing, as "it is facing"
            j -= 1
        if j < 0:
            return True
        prev = self.c[j]
        if prev.kind in {K.PUNCT, K.THEN, K.VIEW}:
            return True
        if prev.kind == K.FILL and prev.word in VIEW_OPENERS:
            return True
        if prev.kind == K.AND and self.p.views:
            return True
        # directly after the object of a viewpoint clause: "standing at the door looking at the windows"
        return self.view_obj is not None and self.last_anchor is self.view_obj and j == self.last_anchor_end - 1

    def _noun_follows(self, j: int) -> bool:
        """A known noun after attributes and unknown modifiers ("the left double cabinet")."""
        while self.kind_at(j) in {K.ATTR, K.UNK}:
            j += 1
        return self.kind_at(j) == K.NOUN

    def _next_is_rel(self) -> bool:
        j = self.i
        while self.kind_at(j) == K.FILL:
            j += 1
        return self.kind_at(j) == K.REL

    def _next_is_not_np_start(self) -> bool:
        nxt = self.peek(1)
        return nxt is None or nxt.kind not in {K.NOUN, K.PRON, K.ATTR}

    def _view_follows(self) -> bool:
        j = self.i + 1
        while self.kind_at(j) in {K.FILL, K.PUNCT} and self.c[j].word not in {".", ";"}:
            j += 1
        return self.kind_at(j) == K.VIEW

    def _door_follows(self) -> bool:
        """"as you walk in the door": the next noun is a door / entrance word."""
        j = self.i
        while self.kind_at(j) in {K.DET, K.ATTR, K.UNK}:
            j += 1
        return self.kind_at(j) == K.NOUN and str(self.c[j].value).split()[-1] in _DOOR_WORDS

    def _unk_is_noun(self) -> bool:
        prev = self.c[self.i - 1] if self.i else None
        return prev is not None and prev.kind in {K.DET, K.ATTR}

    def _past_dets(self, j: int) -> int:
        """The first chunk index at or after ``j`` that is not a determiner."""
        while self.kind_at(j) == K.DET:
            j += 1
        return j

    def skip_fill(self) -> None:
        while self.i < len(self.c) and self.c[self.i].kind == K.FILL and self.c[self.i].word not in VIEW_OPENERS:
            self.mark(self.i)
            self.i += 1

    def _after_cue(self, start: int) -> bool:
        """Is the chunk at ``start`` introduced by a selection cue ("choose the", "it is the", "correct one is")?"""
        j = start - 1
        steps = 0
        while j >= 0 and steps < 4:
            ch = self.c[j]
            w = ch.word
            if ch.kind == K.PUNCT:
                return False
            if w in _SELECT_CUES:
                return True
            if w == "is" and j > 0 and (self.c[j - 1].word in {"it", "this", "that", "one"}
                                        or self.c[j - 1].toks[-1] in GENERIC_HEADS):
                # "it is the door", "the highlighted object is the office chair": a cue;
                # "below it is a copier": "it" is an anchor, the noun another object
                return not (j > 1 and self.c[j - 2].kind == K.REL)
            if ch.kind not in {K.FILL, K.DET, K.PRON}:
                return False
            j -= 1
            steps += 1
        return False

    def _names_same_class(self, short: str, full: str) -> bool:
        """"paper" for "toilet paper": the last word of the target's class naming the same objects."""
        if full.split()[-1] != short.split()[-1]:
            return False
        a, b = self.index.resolve(short), self.index.resolve(full)
        return a is not None and b is not None and set(a.rows.tolist()) == set(b.rows.tolist())

    def _class_count(self, head: str) -> int:
        r = self.index.resolve(head)
        return 0 if r is None else r.n

    # -------------------------------------------------------------- noun phrases
    def parse_np(self, allow_bare: bool = False) -> Mention | None:
        """[DET|NUM|ATTR|SUP|ORD]* (NOUN|PRON|UNK)?  — returns None when no noun phrase starts here."""
        m = self._read_np(allow_bare)
        if m is not None and m.head:
            m = self._group_member(m)
            self._region_modifier(m)
        if m is not None:
            m.other = any(w in _OTHER_WORDS for c in self.c[m.start:self.i] for w in c.toks)
        if m is not None:
            if m.bare_pronoun:
                # "it", "them": the most recent noun phrase that is not the target
                for prev in reversed(self.mentions):
                    if prev.head and not prev.unknown and prev is not self.p.target:
                        m.antecedent = prev
                        break
            else:
                self.mentions.append(m)
        return m

    def _region_modifier(self, m: Mention) -> None:
        """"the bathroom door", "the kitchen sink" when the scene has no such label: the door in (by) the
        bathroom — a region relation of the noun, read through the region's marker objects."""
        words = (m.head or "").split()
        if len(words) < 2 or region_key(words[:1]) in {None, "office"} or words[0] in _STRUCTURES:
            return  # "office chair", "office desk" name a kind of chair, not a room
        r = self.index.resolve(m.head or "")
        if r is None or r.how == "exact" or (isinstance(r.ref, str) and words[0] in r.ref.split()):
            return
        room = Mention(head=words[0], words=[words[0]], start=m.start)
        m.mods.append(Mod(kind="inside", anchors=[room], words=["in"], pos=self.next_pos()))

    def _read_np(self, allow_bare: bool) -> Mention | None:
        start = self.i
        m = Mention(start=start)
        j, seen_any = self._np_modifiers(m, start)
        head = self._np_head(m, start, j, allow_bare)
        if head is not None:
            return head
        if seen_any and j > start:
            # "the largest", "the second": a noun phrase without a noun
            m.pronoun = True
            self.mark_range(start, j)
            self.i = j
            return m
        return None

    def _np_modifiers(self, m: Mention, start: int) -> tuple[int, bool]:
        """Read the pre-noun modifiers into ``m``; returns (index after them, whether any content word was read)."""
        j = start
        seen_any = False
        while j < len(self.c):
            ch = self.c[j]
            k = ch.kind
            if k == K.DET:
                m.plural = m.plural or ch.word in _PLURAL_DETS
            elif k == K.NUM:
                m.number = _int(ch.value)
                m.plural = m.number > 1
            elif k == K.ATTR:
                m.attrs.append(str(ch.value))
                seen_any = True
            elif k == K.SUP:
                m.sup = ch.value  # type: ignore[assignment]
                seen_any = True
            elif self._is_position_adjective(ch, j, start):
                self._position_adjective(m, self._position_words(ch) or [])
                seen_any = True
            elif k == K.PRON and ch.word == "one" and self._noun_follows(j + 1):
                m.number = 1  # "on one wall"
            elif k == K.ORD:
                m.ordinal = _int(ch.value)
                seen_any = True
            elif k == K.FILL and ch.word in _PRENOUN_FILLERS and self._noun_follows(j + 1):
                m.plural = m.plural or ch.word in _QUANTIFIERS  # "the 2 single armchairs", "the only chair": no content, the noun follows
            elif k in {K.UNK, K.FILL} and seen_any and ch.word in _STYLE_WORDS and self.kind_at(j + 1) == K.PRON:
                pass  # "the large sized one": a style word between the modifiers and "one"
            elif k == K.PUNCT and ch.word == "," and j > start and self.c[j - 1].kind == K.ATTR \
                    and (self.kind_at(j + 1) == K.ATTR or self._noun_follows(j + 1)):
                pass  # "a brown, metallic jug", "the black, wheeled office chair": one noun phrase
            elif k == K.AND and ch.word == "and" and j > start and self.c[j - 1].kind == K.ATTR \
                    and self._attrs_then_head(j + 1):
                pass  # "a blue and grey item", "the black and white chair": one noun phrase
            elif self._is_style_word(j) and j > start and self.c[j - 1].kind == K.ATTR and self._noun_follows(j + 1):
                pass  # "an oval shaped gray couch", "an l shaped desk": the shape word links to the noun
            elif not self._is_partitive_of(ch, j, start):
                break
            j += 1
        return j, seen_any

    @staticmethod
    def _position_words(ch: Chunk) -> list[str] | None:
        """The position words of a relation chunk made only of them ("left", "back right", "left side")."""
        if ch.kind != K.REL or not set(ch.toks) <= _POSITION_TOKENS or not set(ch.toks) & set(_POSITION_ADJ):
            return None
        return [w for w in ch.toks if w in _POSITION_ADJ]

    def _is_position_adjective(self, ch: Chunk, j: int, start: int) -> bool:
        """"the top box", "the left window", "the back right monitor", "left cup": position words before a
        noun."""
        return (self._position_words(ch) is not None
                and (j == start or self.c[j - 1].kind in {K.DET, K.ATTR, K.NUM, K.ORD})
                and self._noun_follows(j + 1))

    @staticmethod
    def _position_adjective(m: Mention, words: list[str]) -> None:
        # the first is read as an ordering; a second one ("the upper left cabinet") is an anchorless relation
        for word in words:
            if m.sup is None:
                m.sup = _POSITION_ADJ[word]
            elif word in _POSITION_KIND:
                m.mods.append(Mod(kind=_POSITION_KIND[word], words=[word], pos=-1))

    def _is_partitive_of(self, ch: Chunk, j: int, start: int) -> bool:
        """"both of the tables", "two of the chairs"."""
        if ch.kind != K.FILL or ch.word != "of" or j <= start:
            return False
        prev = self.c[j - 1]
        return prev.kind == K.NUM or (prev.kind == K.DET and prev.word in {"both", "all", "each"})

    def _np_head(self, m: Mention, start: int, j: int, allow_bare: bool) -> Mention | None:
        if j >= len(self.c):
            return None
        ch = self.c[j]
        if ch.kind == K.NOUN:
            return self._noun_head(m, start, j)
        if ch.kind == K.PRON:
            m.pronoun = True
            m.one = ch.word == "one"
            m.plural = m.plural or ch.word in _PLURAL_PRONOUNS
            self.mark_range(start, j + 1)
            self.i = j + 1
            return m
        if ch.kind == K.UNK and (j > start or allow_bare):
            return self._unknown_head(m, start, j)
        return None

    def _noun_head(self, m: Mention, start: int, j: int) -> Mention:
        ch = self.c[j]
        m.head = str(ch.value)
        raw_last = ch.toks[-1]
        if raw_last.endswith("s") and not raw_last.endswith("ss") and m.head.split()[-1] != raw_last:
            m.plural = True
        m.words = list(ch.toks)
        self.mark_range(start, j + 1)
        self.i = j + 1
        # a compound noun split by the chunker: "the desk chair", "the toilet cover dispenser" -> the last noun;
        # a structure before another noun is a modifier ("the wall paper dispenser", "a wall white clock")
        while self.i < len(self.c) and (self.c[self.i].kind == K.NOUN or self._unknown_then_noun(self.i)
                                        or m.head in _STRUCTURES and self._attrs_then_noun(self.i)):
            if self.c[self.i].kind in {K.UNK, K.ATTR}:
                m.words += list(self.c[self.i].toks)
                self.i += 1
                continue
            if str(self.c[self.i].value) in lx.BROAD_NOUNS and m.head not in _STRUCTURES:
                m.words += list(self.c[self.i].toks)  # "the printer machine": the printer
                self.mark(self.i)
                self.i += 1
                continue
            if m.head not in _STRUCTURES:
                m.alt_heads.insert(0, m.head)
            m.head = str(self.c[self.i].value)
            m.words += list(self.c[self.i].toks)
            self.mark(self.i)
            self.i += 1
        return m

    def _attrs_then_head(self, j: int) -> bool:
        """Attribute words at ``j`` (at least one) and then a singular noun or a "one" / "item" head (a plural may
        be two groups: "between the brown and white chairs")."""
        if self.kind_at(j) != K.ATTR:
            return False
        while self.kind_at(j) == K.ATTR:
            j += 1
        if self.kind_at(j) == K.PRON:
            return self.c[j].word in {"item", "object", "thing", "one"}
        if self.kind_at(j) != K.NOUN:
            return False
        raw, head = self.c[j].toks[-1], str(self.c[j].value).split()[-1]
        return not (raw.endswith("s") and not raw.endswith("ss") and raw != head)

    def _attrs_then_noun(self, j: int) -> bool:
        """Attribute words at ``j`` directly followed by a known noun that is no structure ("paper dispenser")."""
        if self.kind_at(j) != K.ATTR:
            return False
        while self.kind_at(j) == K.ATTR:
            j += 1
        return self.kind_at(j) == K.NOUN and str(self.c[j].value) not in _STRUCTURES

    def _unknown_then_noun(self, j: int) -> bool:
        """Unknown words at ``j`` directly followed by a known noun ("toilet *cover* dispenser")."""
        if self.kind_at(j) != K.UNK:
            return False
        while self.kind_at(j) == K.UNK:
            j += 1
        return self.kind_at(j) == K.NOUN

    def _unknown_head(self, m: Mention, start: int, j: int) -> Mention:
        """A run of unknown words: "the double monitors" (unknown modifiers, known head), "a standard white
        toilet", "the oddly shaped table" (attributes and numbers inside the run belong to the phrase), or an
        unknown noun ("the piano")."""
        k = j
        words: list[str] = []
        last_noun = None
        while k < len(self.c) and (self.c[k].kind in {K.UNK, K.NOUN} or self._bridges_to_noun(k)):
            ch = self.c[k]
            words.extend(ch.toks)
            if ch.kind == K.NOUN:
                last_noun = str(ch.value)
            elif ch.kind == K.ATTR:
                m.attrs.append(str(ch.value))
            k += 1
        m.words = words
        if last_noun is not None:
            m.head = last_noun
            for q in range(start, k):
                if self.c[q].kind != K.UNK:
                    self.mark(q)
        elif words in (["others"], ["rest"], ["other"]):
            # "than the others", "in the middle of the rest": the target's own class, no noun of its own
            m.pronoun = m.plural = True
            self.mark_range(start, k)
        else:
            m.head = L.normalize(" ".join(words))
            m.unknown = True
            self.mark_range(start, j)
        self.i = k
        return m

    def _bridges_to_noun(self, k: int) -> bool:
        """An attribute / number inside a run of unknown words that a known noun ends ("standard white toilet")."""
        if not (self.kind_at(k) in {K.ATTR, K.NUM} or self._is_style_word(k)):
            return False
        while self.kind_at(k) in {K.ATTR, K.NUM, K.UNK} or self._is_style_word(k):
            k += 1
        return self.kind_at(k) == K.NOUN

    def _is_style_word(self, k: int) -> bool:
        """"a standard type tan couch", "a grey looking couch": words that only link modifiers to the noun."""
        return self.kind_at(k) == K.FILL and self.c[k].word in _STYLE_WORDS

    def _group_member(self, m: Mention) -> Mention:
        """"a roll of toilet paper", "a stack of books", "the row of chairs": the members name the object."""
        last = (m.words or [""])[-1]
        nxt = self.peek()
        if L.singular(last) not in GROUP_WORDS or nxt is None or nxt.kind != K.FILL or nxt.word != "of":
            return m
        save = self.i
        self.mark(self.i)
        self.i += 1
        inner = self._read_np(allow_bare=True)
        if inner is None or not inner.head or inner.unknown:
            self.i = save
            return m
        inner.attrs = m.attrs + inner.attrs
        inner.start = m.start
        inner.plural = True
        return inner

    # -------------------------------------------------------------- anchors and relations
    def parse_anchor(self) -> Mention | None:
        save = self.i
        while (nxt := self.peek()) is not None and nxt.kind == K.FILL and nxt.word in _ANCHOR_LEAD:
            self.mark(self.i)
            self.i += 1
        nxt = self.peek()
        if nxt is None or nxt.kind not in _NP_START | {K.UNK} and not (
                nxt.kind == K.FILL and nxt.word in _QUANTIFIERS and self._noun_follows(self.i + 1)):
            # ("has several appliances on top", "near many chairs": a quantifier opens the anchor)
            self.i = save
            return None
        j = self._past_dets(self.i)
        if self.kind_at(j) == K.PRON and self.c[j].word in {"one", "ones"} and not self._noun_follows(j + 1):
            self.i = save
            return None  # "the middle one": not an anchor ("on one wall" is)
        part = self._filler_part_of(j)
        if part is not None:
            return part
        m = self.parse_np(allow_bare=True)
        if m is None:
            self.i = save
            return None
        self._generic_anchor(m)
        return self._part_of(m)

    def _generic_anchor(self, m: Mention) -> None:
        """"has a pink item on it", "it has objects on it", "with some stuff on it": a generic noun (item,
        object, thing, stuff) with a determiner, attributes or a plural names *some* object, not an earlier
        one: any object of the scene that its attributes fit (``classless``), not a pronoun's antecedent."""
        last = self.c[self.i - 1] if self.i else None
        if m.unknown and m.words and m.words[-1] in _INDEFINITE_PRONOUNS and len(m.words) == 1:
            # "with nothing on it", "does not have anything on it", "has something on it": some object
            m.head, m.unknown, m.classless, m.antecedent = None, False, True, None
            m.pronoun = False
            self.mark(self.i - 1)
            return
        if not m.bare_pronoun or m.one or last is None or last.kind != K.PRON or last.word not in _GENERIC_ANCHORS:
            return
        if not (self.i - 1 > m.start or last.word in _GENERIC_PLURALS):
            return  # a bare "it" / "this" stays a pronoun
        m.pronoun, m.classless, m.antecedent = False, True, None
        m.plural = m.plural or last.word in _GENERIC_PLURALS
        m.words = [c.word for c in self.c[m.start:self.i] if c.kind in {K.ATTR, K.PRON}]

    def _filler_part_of(self, j: int) -> Mention | None:
        """"on the side of the tub", "the short side of the desk": a part word the chunker reads as a filler,
        then "of" and the object it is a part of (the anchor, with the part recorded)."""
        k = j
        shape = None
        if self.kind_at(k) == K.ATTR and self.c[k].word in _PART_SHAPES:
            shape = self.c[k].word
            k += 1
        if self.kind_at(k) != K.FILL or self.c[k].word not in _PART_FILLERS or self.kind_at(k + 1) != K.FILL \
                or self.c[k + 1].word != "of":
            return None
        save = self.i
        self.mark_range(self.i, k + 2)
        self.i = k + 2
        m = self.parse_np(allow_bare=True)
        if m is None or not m.head or m.unknown:
            self.i = save
            return None
        m.part = f"{shape} {self.c[k].word}" if shape else self.c[k].word
        return m

    def _part_of(self, m: Mention) -> Mention:
        """"the headboard of the bed", "the foot of the bed", "the southern side of the table", "the short side
        of the desk": the object named after "of"."""
        j = self.i
        while self.kind_at(j) == K.FILL and self.c[j].word in _PART_FILLERS:
            j += 1
        is_part = m.unknown or (m.head or "") in PART_WORDS or j > self.i and (m.bare_pronoun or m.unknown)
        if not is_part or self.kind_at(j) != K.FILL or self.c[j].word != "of":
            return m
        save = self.i
        self.mark_range(self.i, j + 1)
        self.i = j + 1
        m2 = self.parse_np(allow_bare=True)
        if m2 is not None and m2.head and not m2.unknown:
            m2.attrs = [a for a in m.attrs if a not in _PART_SHAPES] + m2.attrs
            m2.part = self.c[j - 1].word if j > save else (m.words or [""])[-1]
            shape = next((a for a in m.attrs if a in _PART_SHAPES), None)
            if shape is not None:
                m2.part = f"{shape} {m2.part}"  # "the short side of the table"
            return m2
        self.i = save
        return m

    def parse_rel(self, ordinal: int | None = None) -> None:
        ch = self.c[self.i]
        kind = str(ch.value)
        rel_idx = self.i
        self.mark(self.i)
        prev_is_anchor = self.last_anchor is not None and self.last_anchor_end == self.i
        self.i += 1
        mod = Mod(kind=kind, neg=self.neg, ordinal=ordinal, words=list(ch.toks), pos=self.next_pos())
        self.neg = False
        anchors: list[Mention] = []
        if kind == "on" and not (len(ch.toks) > 1 and ch.toks[0] != "on") and self._on_a_side(mod):
            # (a posture verb, "resting on the side of the tub", puts it on that rim: read below)
            return
        if kind in {"closest", "farthest"} and self._to_the_corner(mod):
            return
        side_words = self._side_of_next_noun(ch)
        a = None if kind in NO_ANCHOR_KINDS else self.parse_anchor()
        if side_words and a is not None and a.head is not None and a.sup is None:
            # "on the right wall", "on the left side table": the wall on the right, not right of the wall
            mod.kind = "on" if ch.toks[0] == "on" else "near"
            self._position_adjective(a, side_words)
        if kind in {"with", "contains"} and a is not None and a.head is None and a.attrs \
                and (nxt := self.peek()) is not None and nxt.kind == K.REL and len(nxt.toks) == 1 \
                and nxt.word in _PART_RELS and self.kind_at(self.i + 1) not in {K.NOUN, K.ATTR}:
            self.mark(self.i)
            self.i += 1
            t = self.p.target
            if t is not None:  # "the table with a black top": its colour is the object's
                t.attrs.extend(x for x in a.attrs if x not in t.attrs)
            return  # "a chair with a black back": a part of the object, which describes it
        t = self.p.target
        if kind in {"with", "contains"} and a is not None and t is not None and a.head and a.head == t.head \
                and a.attrs and not (a.number or a.plural or a.other or a.mods or a.sup or a.ordinal) \
                and a.words and t.words and a.words[-1] != t.words[-1] and a.words[-1] not in t.words:
            # "the monitor with a pink screen", "it has a black screen": a word for the target's own class said
            # after with / has is its face, not another member; its colour is the object's
            t.attrs.extend(x for x in a.attrs if x not in t.attrs)
            return
        if kind == "facing" and a is None and self._skip_direction():
            return  # "it is facing the top left", "facing away": the object's own orientation, not a place
        if a is not None and a.classless and a.words == ["nothing"]:
            mod.neg = not mod.neg  # "with nothing on it": not with anything on it
        if a is not None and (a.head is not None or a.pronoun or a.classless):
            anchors.append(a)
            if kind in _BETWEEN_KINDS:
                self._second_between_anchor(anchors)
            elif kind in _MULTI_ANCHOR_KINDS:
                self._conjoined_anchors(anchors)
            if kind in {"with", "contains"} and anchors[0].head and self._both_sides_tail():
                # "it has a white pillow to the right and left", "the bed with nightstands on both sides": the
                # host is between them (of its own class: the middle one)
                mod.kind = "between"
                anchors[0].plural = True
            side = None if mod.kind == "between" else self._own_side_tail() if kind in {"with", "contains"} and anchors[0].head \
                and self.index.resolve(anchors[0].head) is not None else None  # (not a part: "the knob on the right")
            if side is None and kind in {"with", "contains"} and anchors[0].head and mod.kind != "between" \
                    and self.index.resolve(anchors[0].head) is not None:
                side = self._participle_then(self._own_side_tail)  # "a pillow laying flat on its left"
            if side is None and kind in {"with", "contains"} and mod.kind != "between":
                side = self._placed_tail()  # "has towels hanging below it", "with a lamp sitting on it"
            if mod.kind == "between":
                pass
            elif side in _SUPPORT_SIDES or side is None and kind in {"with", "contains"} and self._support_tail():
                mod.kind = "has_on"
            elif side is not None:
                # "it has a table on its left", "with a desk to its front": beside it (the target's own
                # frame); another of its own class there ranks the target to the other side ("it has another
                # chair on its right": the target is left of it)
                t = self.p.target
                if side in {"above", "below"} or (t is not None and anchors[0].head == t.head and side in _INVERSE_KIND):
                    # ("the table with a box under it": the target is above the box)
                    mod.kind = _INVERSE_KIND[side]
                else:
                    mod.kind = "near"
            if kind in {"with", "contains"} and mod.kind != kind:
                if anchors[0].classless:
                    self._anchor_exception(anchors[0])  # "without anything on it besides pillows"
                self._next_possessed(mod)
            if kind in {"with", "contains"} and mod.kind == kind and anchors[0].classless:
                self.neg = False
                return  # "the desk with nothing", "with some stuff": no relation to read
        elif kind in {"with", "contains"}:
            self.i = rel_idx + 1
            return  # a bare "with": nothing to use
        self._room_side_anchor(mod, anchors)
        self._end_part_anchor(anchors)
        mod.anchors = anchors
        if kind == "on" and anchors and anchors[0].part and anchors[0].part not in _ON_PARTS \
                and not (len(ch.toks) > 1 and anchors[0].part in _RIM_PARTS):
            mod.kind = "near"  # "on the end of the table", "at the foot of the bed": by that part of it
        if mod.kind == "near" and anchors and anchors[0].part in _PART_KINDS:
            mod.kind = _PART_KINDS[anchors[0].part]  # "on the end of the table", "at the long side of the desk"
        if kind == "corner":
            prev = self._rel_mod
            bare_on = prev is not None and prev[1].kind == "on" and not prev[1].anchors \
                and all(self.c[q].kind == K.DET for q in range(prev[0] + 1, rel_idx))
            if ch.toks[-1] == "of" and anchors and anchors[0].head and not self._room_mention(anchors[0]) \
                    and anchors[0].head not in _STRUCTURES:
                mod.kind = "near"  # "at the corner of the table": by that part of the table, not a room corner
                if bare_on:
                    mod.kind = "on"  # "on the corner of the desk": on the desk
            elif ch.toks[-1] == "of" and anchors and anchors[0].head in _STRUCTURES:
                anchors.clear()  # "on the corner of the wall": a corner of the room
            if bare_on and prev is not None:
                # the "on" of "on the corner (of the room / desk)" is part of the phrase, no "on top" ordering
                for mods in (self.p.target.mods if self.p.target is not None else [], self.pending):
                    if prev[1] in mods:
                        mods.remove(prev[1])
        if kind == "between" and len(anchors) == 1 and not anchors[0].plural:
            # "in the middle of the table": by the middle of its long axis (placement.middle_order); "in between
            # the table" -> near it
            mod.kind = "middle_of" if _MIDDLE_WORDS & set(ch.toks) else "near"
        self._named_side(mod, ch, anchors)
        if kind == "middle" and len(anchors) == 1 and not anchors[0].plural:
            mod.kind = "middle_of"
        if anchors and (self._seen_relation(mod, rel_idx) or self._existential_demonstrative(mod)):
            return
        if not anchors and self._object_gap_clause(mod, rel_idx):
            return
        if self._against_it is not None and len(anchors) == 1 and anchors[0].bare_pronoun \
                and self.p.target is not None and mod.kind in _INVERSE_KIND:
            # (see _described_against_it) the target stands in the inverse relation to that object
            self.p.target.mods.append(Mod(kind=_INVERSE_KIND[mod.kind], anchors=[self._against_it], neg=mod.neg,
                                          words=list(mod.words), pos=mod.pos))
            self._against_it = None
            return
        if anchors:
            self.last_anchor = anchors[-1]
            self.last_anchor_end = self.i
        self._rel_mod = (rel_idx, mod)
        if self._possessed_and is not None and self._possessed_and[0] == rel_idx:
            # (see _next_possessed) the host of the first possessed object has this one too
            first = self._possessed_and[1]
            self._possessed_and = None
            host = next((x for x in [self.p.target, *self.mentions] if x is not None and first in x.mods), None)
            if host is not None:
                host.mods.append(mod)
                return
        self.attach(mod, prev_is_anchor)

    def _to_the_corner(self, mod: Mod) -> bool:
        """"the one closest to the corner", "further from the corner (of the room)": ranked by the distance to
        the nearest room corner (a ``corner`` relation; "farther" reads it from its far end)."""
        j = self._past_dets(self.i)
        if self.kind_at(j) != K.REL or self.c[j].value != "corner" or j == self.i:
            return False
        k = j + 1
        if self.c[j].toks[-1] == "of":  # "the corner of the room" (a corner of an object is no room corner)
            k = self._past_dets(k)
            if self.kind_at(k) != K.NOUN or self.c[k].word.split()[-1] not in lx.ROOM_WORDS:
                return False
            k += 1
        self.mark_range(self.i, k)
        self.i = k
        if mod.kind == "farthest" and not mod.ordinal:
            mod.ordinal = -1  # the far end of the corner ranking
        mod.kind = "corner"
        self._rel_mod = (j, mod)
        self.attach(mod, False)
        return True

    def _on_a_side(self, mod: Mod) -> bool:
        """"on the far side", "on this side", "on one side of the window", "on the middle left": "on" names no
        support here. "On <det> side of X" is by X; with a position word ("on the far side", "on the middle
        left") or nothing after "side", the "on" is dropped and the rest is read as it stands. Returns True
        when the relation was handled."""
        j = self.i
        plain = True
        while self.kind_at(j) in {K.DET, K.PRON, K.FILL, K.REL, K.SUP} and self.c[j].word not in _SIDE_WORDS:
            if self.kind_at(j) in {K.REL, K.SUP}:
                plain = False  # "on the far side", "on the near side of the table"
            elif self.kind_at(j) == K.FILL and self.c[j].word not in {"either", "each", "other"}:
                return False
            elif self.kind_at(j) == K.PRON and self.c[j].word != "one":
                return False
            j += 1
        if not plain and j > self.i and self.kind_at(j) not in {K.NOUN, K.ATTR, K.UNK, K.NUM, K.PRON}:
            return True  # "on the middle left", "on the far right.": position words only, read as they stand
        if j >= len(self.c) or self.c[j].word not in _SIDE_WORDS or len(self.c[j].toks) != 1:
            return False
        if plain and self.kind_at(j + 1) == K.FILL and self.c[j + 1].word == "of":
            # "on one side of the window", "on this side of the table": by it
            self.mark_range(self.i, j + 2)
            self.i = j + 2
            a = self.parse_anchor()
            if a is None or (a.head is None and not a.pronoun):
                self.i = j + 2
                return True
            mod.kind, mod.anchors = "near", [a]
            self._named_side(mod, self.c[j], [a], sided=True)  # "on the same side of the table as the podium"
            self.last_anchor, self.last_anchor_end = a, self.i
            self._rel_mod = (self.i, mod)
            self.attach(mod, False)
            return True
        if plain:
            self.mark_range(self.i, j + 1)
            self.i = j + 1  # "on this side", "on either side": no constraint we can read
        return True

    def _named_side(self, mod: Mod, ch: Chunk, anchors: list[Mention], sided: bool = False) -> None:
        """"on the side of the table by the window", "on the same side of the table as the podium", "the side of
        the desk facing the door", "on the far / near side of the table (from the door)": a side of the anchor
        named by another object or the viewer (kind ``side_of``, placement.side_order), not plain nearness
        (nor, for "the far side of", distance from the anchor)."""
        if len(anchors) != 1 or not anchors[0].head or anchors[0].pronoun or self._room_mention(anchors[0]) \
                or anchors[0].head in _STRUCTURES or mod.kind not in {"near", "farthest", "far"} | set(_VIEW_FACES):
            return
        toks = list(ch.toks)
        if not (sided or anchors[0].part == "side" or ("side" in toks and toks[-1] == "of")):
            return
        k = toks.index("side") if "side" in toks else 0
        if mod.kind in _VIEW_FACES:
            # "on the left side of the table", "the back side of the desk": the anchor's face on the viewer's
            # left / away from the viewer ("the far left side of the table" is an ordering at the table)
            if "side" not in toks or k + 1 != len(toks) - 1 or "far" in toks or "most" in toks:
                return
            mod.kind, mod.side_face, mod.side_kind = "side_of", _VIEW_FACES[mod.kind], mod.kind
            return
        face = _VIEWER_SIDE.get(toks[k - 1]) if k > 0 else None  # "the far side of", "on the near side of"
        if face == "viewer_far" and mod.kind == "near" or face == "viewer_near" and mod.kind != "near":
            return
        nxt = self.peek()
        ref = None
        if nxt is not None and len(nxt.toks) == 1 and nxt.kind == K.FILL and nxt.word in {"as", "from"} \
                or nxt is not None and (nxt.kind == K.REL and str(nxt.value) in _SIDE_REF_KINDS
                                        or nxt.kind == K.VIEW and tuple(nxt.toks) == ("from",)
                                        or nxt.kind == K.VIEW and str(nxt.value) == "facing" and nxt.toks[0] == "facing"):
            save = self.i
            self.mark(self.i)
            self.i += 1
            ref = self.parse_anchor()
            if ref is None or not ref.head or ref.pronoun or ref.head in {"floor", "ceiling"} \
                    or self._room_mention(ref) and ref.head not in _STRUCTURES:  # (a wall names a side)
                self.i, ref = save, None
            elif nxt.kind == K.REL and str(nxt.value) in _SIDE_REF_KEPT:
                self.i = save  # "by / closest to the window" also places the target itself: read it again
        across = k > 0 and toks[k - 1] == "opposite"  # "on the opposite side of the table from the door"
        if ref is None and (face is None or across):
            return
        mod.kind, mod.side_kind = "side_of", mod.kind
        mod.side_ref = ref
        mod.side_face = face if ref is None else "opposite" if face == "viewer_far" or across else "same"

    def _end_part_anchor(self, anchors: list[Mention]) -> None:
        """"at the headboard", "near the footboard": a part that ends its owner (a bed's head or foot), which the
        scene does not hold as an object, is that end of the owner ("at the head of the bed")."""
        if len(anchors) != 1 or anchors[0].head not in _END_PARTS or anchors[0].part \
                or self.index.resolve(anchors[0].head) is not None:
            return
        part = _END_PARTS[anchors[0].head]
        owner = next((o for o in lx.PART_OWNERS.get(anchors[0].head, ()) if self.index.resolve(o) is not None), None)
        if owner is not None:
            anchors[0].head, anchors[0].part = owner, part

    def _room_side_anchor(self, mod: Mod, anchors: list[Mention]) -> None:
        """"on the opposite side of the room from the whiteboard", "on the same side of the room as the bed":
        the object after "from" / "as" is the anchor, not the room."""
        nxt = self.peek()
        if len(anchors) != 1 or not self._room_mention(anchors[0]) or nxt is None or len(nxt.toks) != 1 \
                or nxt.word not in {"from", "as"}:
            return
        save = self.i
        self.mark(self.i)
        self.i += 1
        a = self.parse_anchor()
        if a is None or not a.head or self._room_mention(a):
            self.i = save
            return
        anchors[0] = a
        if mod.kind not in {"farthest", "far", "across"}:
            mod.kind = "near"  # "the same side of the room as X", "the part of the room with X"

    def _side_of_next_noun(self, ch: Chunk) -> list[str] | None:
        """The position words of a side phrase that ends in them and runs straight into a noun, with no
        determiner between ("on the right wall", "along the left side wall", "at the back table"): they say
        which of those nouns, not where from it."""
        if str(ch.value) not in {"left", "right", "front", "behind"} or ch.toks[0] not in _ONTO_WORDS \
                or ch.toks[-1] not in _POSITION_TOKENS:
            return None
        if self.kind_at(self.i) != K.NOUN:
            return None
        words = [w for w in ch.toks[1:] if w in _POSITION_ADJ]
        return words or None

    def _existential_negated(self, t: Mention) -> bool | None:
        """Was the target introduced by "there is / are (no / some)" at a sentence start? None when not;
        True when negated ("there is no sofa ...")."""
        j = t.start - 1
        neg = False
        while j >= 0 and (self.c[j].kind in {K.DET, K.NUM} or self.c[j].word in {"no", "some"}):
            neg = neg or self.c[j].word == "no"
            j -= 1
        if j < 1 or self.c[j].word not in {"is", "are"} or self.c[j - 1].word != "there":
            return None
        k = j - 2
        if k >= 0 and self.c[k].kind != K.PUNCT:
            return None
        return neg

    def _existential_demonstrative(self, mod: Mod) -> bool:
        """"There are some plants next to this cabinet", "there is no dispenser above this trash can": the
        object pointed at with "this" is the target; the existential's object is its anchor, in the inverse
        relation (negated with "no")."""
        t = self.p.target
        a = mod.anchors[0]
        if t is None or t.unknown or not t.head or a.unknown or not a.head or a.head == t.head \
                or mod.kind not in _INVERSE_KIND or len(mod.anchors) != 1:
            return False
        if self.c[a.start].word not in {"this", "these"} or a.head.split()[-1] in lx.ROOM_WORDS \
                or a.head in _STRUCTURES:  # "there is a tv on this wall": the tv
            return False
        neg = self._existential_negated(t)
        if neg is None:
            return False
        if neg:
            for x in t.mods:
                x.neg = False  # "there is no sofa along the wall behind this desk": the "no" is the existential's
        a.mods.append(Mod(kind=_INVERSE_KIND[mod.kind], anchors=[t], neg=neg or mod.neg, words=list(mod.words),
                          pos=mod.pos))
        self.p.ignored = [w for w in self.p.ignored if w not in a.words]
        self.p.target = a
        self.p.notes.append(f"target {a.head!r}: pointed at with 'this' after 'there is {t.head}'")
        self.last_anchor, self.last_anchor_end = t, self.i
        return True

    @staticmethod
    def _room_mention(m: Mention) -> bool:
        """"the room", "the kitchen area", "the wall": a part of the room, not an object."""
        words = (m.head or "").split()
        return bool(words) and (words[-1] in lx.ROOM_WORDS or words[-1] in _STRUCTURES)

    def _skip_direction(self) -> bool:
        """After "facing" with no object: consume a bare direction ("left", "the top left", "away", "down")."""
        j = self.i
        while self.kind_at(j) == K.DET or (self.kind_at(j) in {K.REL, K.UNK, K.FILL, K.SUP}
                                           and self.c[j].word in _DIRECTION_WORDS and len(self.c[j].toks) == 1):
            j += 1
        if j == self.i or all(self.c[q].kind == K.DET for q in range(self.i, j)):
            return False
        self.mark_range(self.i, j)
        self.i = j
        return True

    def _second_between_anchor(self, anchors: list[Mention]) -> None:
        """"between A and B", "between A, B" (not after a plural: "between the beds, the bed on the right")."""
        nxt = self.peek()
        if nxt is not None and nxt.kind in {K.AND, K.PUNCT} and nxt.word in {"and", ",", "&"} \
                and not (nxt.word == "," and (anchors[0].plural or anchors[0].number)):
            save = self.i
            self.i += 1
            b = self.parse_anchor()
            if b is not None and b.head is not None:
                self.mark(save)
                anchors.append(b)
            else:
                self.i = save

    def _conjoined_anchors(self, anchors: list[Mention]) -> None:
        """"near the desk and the window": more anchors of the same relation."""
        while True:
            nxt, nxt2 = self.peek(), self.peek(1)
            if nxt is None or nxt.kind != K.AND or nxt2 is None or nxt2.kind not in {K.DET, K.NOUN, K.ATTR}:
                return
            if anchors[-1].bare_pronoun and nxt2.word in {"a", "an"}:
                return  # "there is a monitor on it and a keyboard in front of ...": a new subject, not an anchor
            save = self.i
            self.i += 1
            b = self.parse_anchor()
            if b is None or b.head is None or b.unknown:
                self.i = save
                return
            self.mark(save)
            anchors.append(b)

    def _on_its_side(self) -> bool:
        """"the door is on its left", "it is by the bed, on its right": a side of the object "its" names
        (the pronoun's antecedent; in a sentence about another object, the target)."""
        ch = self.c[self.i]
        j = self.i + 1
        if ch.toks not in {("on",), ("to",), ("at",)} or self.kind_at(j) != K.PRON \
                or self.c[j].word not in {"its", "it's"} or self.kind_at(j + 1) != K.REL \
                or self.c[j + 1].value not in {"left", "right", "front", "behind"} or len(self.c[j + 1].toks) != 1:
            return False
        rel_idx = self.i
        before = self.last_anchor if self.last_anchor_end == rel_idx else None
        self.mark(self.i)
        self.i = j
        a = self.parse_np()
        if a is None or not a.bare_pronoun or self.i != j + 1:
            self.i = rel_idx
            return False
        side = self.c[j + 1]
        self.mark(j + 1)
        self.i = j + 2
        if self.kind_at(self.i) == K.FILL and self.c[self.i].word in {"side", "hand"}:
            self.mark(self.i)
            self.i += 1
        mod = Mod(kind=str(side.value), anchors=[a], neg=self.neg, words=[ch.word, "its", side.word],
                  pos=self.next_pos())
        self.neg = False
        self._rel_mod = (rel_idx, mod)
        self.last_anchor, self.last_anchor_end = a, self.i
        subj, t = self._subject, self.p.target
        if t is not None and before is not None and before is not t and a.antecedent is before \
                and before.head and not before.unknown and self._possessed(before):
            # "it's got a table to its left": the object it has is on the target's side (a thing is not on its
            # own left): beside the target, as for "with X on its left" ("it is by the bed, to its right" is
            # the bed's right)
            mod.kind = _INVERSE_KIND[mod.kind] if before.head == t.head else "near"
            mod.anchors = [before]
            t.mods.append(mod)
            return True
        if subj is not None and subj is not t and (subj.unknown or not subj.head):
            return True  # "... and a closet is on its right" (an unknown noun): about it, beside the target
        self.attach(mod, False)
        return True

    def _possessed(self, m: Mention) -> bool:
        """Is ``m`` the object of "got" / "has" / "have" ("it's got a table")?"""
        j = m.start - 1
        while j >= 0 and self.c[j].kind in {K.DET, K.ATTR, K.NUM}:
            j -= 1
        return j >= 0 and self.c[j].word in {"got", "has", "have", "having"}

    def _own_side_tail(self) -> str | None:
        """"on its left", "to its right", "to it's front": the side word (consumed), else None."""
        j = self.i
        ch = self.c[j] if j < len(self.c) else None
        if ch is not None and ch.kind == K.REL and (
                (ch.value in {"left", "right", "front", "behind"} and ch.toks[0] in {"to", "on"} and len(ch.toks) > 2)
                or (ch.value == "front" and ch.toks == ("in", "front", "of"))
                or (ch.value == "behind" and ch.toks == ("behind",))
                or (ch.value in {"above", "below", "near"} and self.kind_at(j + 1) == K.PRON)):
            # "with a desk to the left of it", "has a pillow to the right", "with a chair in front of it", "with a
            # plant behind it", "with a box under it", "with a lamp next to it" (all but the first two only with
            # "it": "in front of the desk" names another anchor)
            if ch.toks[-1] in {"of", "behind"} or ch.value in {"above", "below", "near"}:
                if self.kind_at(j + 1) != K.PRON or self.c[j + 1].word not in {"it", "its"}:
                    return None
                j += 1
            elif self.kind_at(j + 1) in _NP_START | {K.UNK}:
                return None
            self.mark_range(self.i, j + 1)
            self.i = j + 1
            return str(ch.value)
        if self.kind_at(j) in {K.REL, K.FILL} and self.c[j].toks in {("on",), ("to",), ("at",)}:
            j += 1
        if self.kind_at(j) != K.PRON or self.c[j].word not in {"its", "it's"}:
            return None
        j += 1
        if self.kind_at(j) != K.REL or self.c[j].value not in {"left", "right", "front", "behind"} \
                or len(self.c[j].toks) != 1:
            return None
        side = str(self.c[j].value)
        j += 1
        if self.kind_at(j) == K.FILL and self.c[j].word in {"side", "hand"}:
            j += 1
        self.mark_range(self.i, j)
        self.i = j
        return side

    def _object_gap_clause(self, mod: Mod, rel_idx: int) -> bool:
        """"the desk (that) the monitor is on", "the table the lamp sits on", "the chair that the backpack is
        lying on": a relative clause whose subject is another object and whose stranded relation's object is
        the target; the target stands in the inverse relation to that object."""
        t, m = self.p.target, self._loose
        if t is None or m is None or not m.head or m.unknown or m.head == t.head or mod.kind not in _INVERSE_KIND \
                or mod.kind in _DIRECTIONAL or self.kind_at(self.i) not in {None, K.PUNCT, K.AND, K.THEN}:
            return False
        j = m.start - 1
        while j >= 0 and self.c[j].kind == K.FILL and self.c[j].word in {"that", "which", "where"}:
            j -= 1
        if j + 1 != self._target_end or m is self.last_anchor and self.last_anchor_end != self._loose_end:
            return False
        verbs = self.c[self._loose_end:rel_idx]
        lead = self.c[rel_idx].toks[0]
        if not (verbs or lead in _PLACED_VERBS or lead in _VERB_FORMS or _is_participle(lead)) or not all(c.kind in {K.FILL, K.UNK} and (c.word in _PLACED_VERBS or _is_participle(c.word))
                                for c in verbs):
            return False
        self.mark_range(self._loose_end, rel_idx)
        t.mods.append(Mod(kind=_INVERSE_KIND[mod.kind], anchors=[m], neg=mod.neg, words=list(mod.words),
                          pos=mod.pos))
        for w in m.words:  # (listed as ignored when it was read as a loose noun phrase)
            if w in self.p.ignored:
                self.p.ignored.remove(w)
        return True

    def _skip_participles(self, j: int, limit: int = 3) -> int:
        """The index after placement participles at ``j`` ("hanging", "laying flat", "sitting upright")."""
        k = j
        while k < j + limit and self.kind_at(k) in {K.UNK, K.FILL} and len(self.c[k].toks) == 1 \
                and _is_participle(self.c[k].word):
            k += 1
            while k < j + limit and self.kind_at(k) in {K.ATTR, K.UNK} and self.c[k].word in _POSTURE_WORDS:
                k += 1
        return k

    def _participle_then(self, tail: Callable[[], str | None]) -> str | None:
        """``tail`` read after placement participles (consumed with it), else None (nothing consumed)."""
        k = self._skip_participles(self.i)
        if k == self.i:
            return None
        save = self.i
        self.i = k
        got = tail()
        if got is None:
            self.i = save
        else:
            self.mark_range(save, k)
        return got

    def _both_sides_tail(self) -> bool:
        """"to the right and left (of it)", "to its left and right", "above and below it", "on both sides",
        "on either side of it": the possessed objects stand on two opposite sides of the host (consumed)."""
        words: list[str] = []
        ends: list[int] = []  # the word count at the end of each chunk
        j = self.i
        while j < len(self.c) and j < self.i + 8 and self.c[j].kind != K.PUNCT:
            words.extend(self.c[j].toks)
            ends.append(len(words))
            j += 1
        text = " ".join(words)
        got = _BOTH_SIDES.match(text)
        if got is None:
            return False
        a, b = got.group("a"), got.group("b")
        if a is not None and b is not None and {_SIDE_OF[a], _SIDE_OF[b]} not in _OPPOSITE_SIDES:
            return False
        n = len(got.group(0).split())
        if n not in ends:
            return False
        k = self.i + ends.index(n) + 1
        self.mark_range(self.i, k)
        self.i = k
        return True

    def _anchor_exception(self, a: Mention) -> None:
        """"without anything on it besides pillows", "with nothing on it except a cup", "other than the lamp":
        the classes a generic anchor leaves out (consumed)."""
        j = self.i
        ch = self.c[j] if j < len(self.c) else None
        if ch is None:
            return
        if ch.toks in {("besides",), ("except",)} or ch.word in {"except", "besides"}:
            j += 1
            if self.kind_at(j) == K.FILL and self.c[j].word == "for":
                j += 1
        elif ch.word == "other" and self.kind_at(j + 1) == K.FILL and self.c[j + 1].word == "than":
            j += 2
        else:
            return
        save = self.i
        self.i = j
        m = self.parse_anchor()
        if m is None or not m.head or m.unknown:
            self.i = save
            return
        self.mark_range(save, j)
        a.but.append(m.head)

    def _next_possessed(self, first: Mod) -> None:
        """"it has a monitor on top and a keyboard in front of it": after a possessed object and its relation
        to the host, "and" + another object + its own relation back to the host ("it" / "its", or "on top") is
        a second possessed object: the "and" is read as another "has"."""
        j = self.i
        if self.kind_at(j) == K.PUNCT and self.c[j].word == "," and self.kind_at(j + 1) == K.AND:
            j += 1  # "has two chairs at it, and three blue chairs behind it"
        if self.kind_at(j) != K.AND or self.c[j].word != "and":
            return
        k = j + 1
        while self.kind_at(k) in {K.DET, K.ATTR, K.NUM}:
            k += 1
        if self.kind_at(k) != K.NOUN:
            return
        k = self._skip_participles(k + 1)
        if self.kind_at(k) not in {K.REL, K.VIEW}:
            return
        tail = [w for c in self.c[k:k + 3] for w in c.toks]
        if not (tuple(tail[:2]) == ("on", "top") or any(w in {"it", "its", "them"} for w in tail[:6])):
            return
        self.c[j] = replace(self.c[j], kind=K.REL, value="with")
        self._possessed_and = (j, first)

    def _placed_tail(self) -> str | None:
        """"has towels hanging below it", "with a lamp sitting on top of it", "has a microwave placed on it": a
        placement participle (its own word, or the start of the relation phrase) between the possessed object
        and a relation back to the host ("it" / "them"). Returns the relation's kind (consumed), else None: the
        object stands in that relation to the host, so the host stands in the inverse one."""
        j = self._skip_participles(self.i)
        ch = self.c[j] if j < len(self.c) else None
        if ch is None or self.kind_at(j + 1) != K.PRON or self.c[j + 1].word not in {"it", "them"}:
            return None
        if ch.kind == K.VIEW:
            ch = self._view_as_relation(ch, str(ch.value)) or ch
        if ch.kind != K.REL or ch.value not in _PLACED_TAIL_KINDS:
            return None
        if j == self.i and not _is_participle(ch.toks[0]):
            return None  # no participle: the plain tails are read by _own_side_tail / _support_tail
        nxt = self.kind_at(j + 2)
        if nxt is not None and nxt in _NP_START | {K.UNK, K.REL}:
            return None
        self.mark_range(self.i, j + 2)
        self.i = j + 2
        return str(ch.value)

    def _support_tail(self) -> bool:
        """"with a lamp on top of it": the anchor is on the target. Consumes the tail when present."""
        for tail in SUPPORT_TAILS:
            ln = len(tail)
            flat: list[str] = []
            k = self.i
            while k < len(self.c) and len(flat) < ln:
                flat.extend(self.c[k].toks)
                k += 1
            if tuple(flat[:ln]) == tail and len(flat) == ln:
                self.mark_range(self.i, k)
                self.i = k
                return True
        return False

    def attach(self, mod: Mod, prev_is_anchor: bool) -> None:
        t = self.p.target
        if t is None:
            self.pending.append(mod)
            return
        host = t
        subj = self._subject
        if subj is not None and subj is not t and subj.head and not subj.unknown:
            # a sentence about another object ("there is a couch in this room.", "this table is in the
            # corner."): its relations describe that object; one to the target ("there is a lamp on it",
            # "there is a pc under the desk") puts the target in the inverse relation to it. (An unknown
            # subject may be the target itself or a part of it: "the doorknob is on the right".)
            if not mod.anchors and mod.kind in _BARE_SIDES and subj.head == t.head and subj.number \
                    and subj.start > t.start:
                # "... . there are two chairs to the right (, and one chair to the left)": other members on that
                # side of the target; the target is on the other side of them
                subj.other = True
                mod.kind, mod.anchors = _INVERSE_KIND[mod.kind], [subj]
                t.mods.append(mod)
                return
            if mod.anchors and all(self._refers_to_target(a) for a in mod.anchors) and mod.kind in _INVERSE_KIND \
                    and (mod.kind not in {"left", "right"} or subj.head == t.head):
                # ("there is a table in front of it", "a bed behind the chair": in the target's own frame, so
                # only nearness is read; left / right of another class is dropped, other members of the target's
                # class are ranked: "there is another chair to the left of it")
                frame = mod.kind in _DIRECTIONAL and subj.head != t.head
                group = list(self._subject_group) if subj in self._subject_group else [subj]
                mod.kind, mod.anchors = "near" if frame else _INVERSE_KIND[mod.kind], group
                t.mods.append(mod)
                return
            if not mod.anchors and mod.kind in _IMPLICIT_TARGET_KINDS and subj.head != t.head and not mod.neg:
                # "... . there is a monitor on top.", "a chair is underneath.": on top of / under the target
                # (the sentence's other object needs something to be on; the target is what is described)
                mod.kind, mod.anchors = _INVERSE_KIND[mod.kind], [subj]
                if not any(x.kind == mod.kind and x.anchors == [subj] for x in t.mods):  # ("sits on" + "top")
                    t.mods.append(mod)
                return
            subj.mods.append(mod)
            self._describe_earlier_anchor(subj, mod)
            return
        if prev_is_anchor and not mod.anchors and self._anchor_before is not None \
                and self._anchor_before is self._loose and self._anchor_before is not t \
                and not self._anchor_before.unknown and self.c[self._anchor_before.start].kind in {K.DET, K.NUM}:
            host = self._loose  # "there is a nightstand on the right side": about the nightstand
        elif prev_is_anchor and not mod.anchors and mod.kind == "bottom" and tuple(mod.words[-2:]) in _ON_GROUND \
                and self._anchor_before is not None and self._anchor_before is not t and self._anchor_before.head \
                and not self._anchor_before.unknown and self._anchor_before.view_index is None:
            host = self._anchor_before  # "it is right next to a cabinet on the floor": where the cabinet stands
        elif prev_is_anchor and mod.anchors:
            # the anchor right before this relation; nest when its class is ambiguous in the scene, or when
            # the relation describes it ("facing the wall with two pictures on it")
            prev = self._anchor_before
            if mod.kind not in _DESCRIBING_KINDS and (
                    any(a.other and a.head == t.head for a in mod.anchors)
                    or mod.kind in _PART_OF_KINDS and prev is not None and prev.head
                    and all(a.head == prev.head and not a.other and not a.number for a in mod.anchors)):
                # "a monitor on the desk to the right of another monitor": the other one is the target's;
                # "a chair pulled under a table at the head of the table": "the table" is that table again, so
                # the relation is the target's, not the table's to itself
                pass
            elif prev is not None and prev.head and prev is not t and not (
                    # "a chair on the right side of a table facing another chair": tables have no front to face
                    # with, the facing is the target's
                    mod.kind in {"facing", "back_to"} and prev.head.split()[-1] in _FRONTLESS_WORDS
                    and (t.head or "").split()[-1:] != prev.head.split()[-1:]) and (
                    mod.kind in _DESCRIBING_KINDS or prev is self._loose
                    or prev.view_index is None and self._class_count(prev.head) > 1
                    and not (prev.head in _STRUCTURES and mod.kind in _VERTICAL_KINDS)):
                host = prev
        host.mods.append(mod)

    def _describe_earlier_anchor(self, subj: Mention, mod: Mod) -> None:
        """"a chair at a table. there is a lamp on the table.", "... . a box is kept on the table.": a later
        sentence about another object, related to an anchor named before ("the table"), says something about
        that anchor too: it stands in the inverse relation to the subject (it has the lamp on it)."""
        t = self.p.target
        if t is None or len(mod.anchors) != 1 or mod.kind not in _INVERSE_KIND or mod.kind in {"left", "right"} \
                or mod.neg:
            return
        a = mod.anchors[0]
        if not a.head or a.unknown or a.plural or a.number or a.head == t.head or a.head == subj.head \
                or a.head in _STRUCTURES or self.c[a.start].word not in {"the", "that", "this"}:
            return
        earlier = next((e for e in reversed(self.mentions) if e.head == a.head and e is not a and e is not t
                        and e.start < subj.start and not e.plural and e.view_index is None), None)
        if earlier is None:
            return
        kind = "near" if mod.kind in _DIRECTIONAL else _INVERSE_KIND[mod.kind]
        earlier.mods.append(Mod(kind=kind, anchors=[subj], words=list(mod.words), pos=mod.pos))
        for w in subj.words:  # (listed as ignored when it was read as a loose noun phrase)
            if w in self.p.ignored:
                self.p.ignored.remove(w)

    def _adjectival_superlative(self) -> bool:
        """"the furthest door from the bed", "the closest chair to the window": superlative before the noun."""
        ch = self.c[self.i]
        if len(ch.toks) != 1 or ch.value not in {"closest", "farthest"}:
            return False
        j = self.i + 1
        while self.kind_at(j) == K.ATTR:
            j += 1
        if self.kind_at(j) not in {K.NOUN, K.PRON}:
            return False
        nxt = self.c[j + 1] if j + 1 < len(self.c) else None
        if nxt is None or nxt.word not in {"from", "to"}:
            return False
        if nxt.kind == K.REL:
            # "the closest towel to the left of the toilet": the relation that follows ranks the noun
            self.mark(self.i)
            self.i += 1
            m = self.parse_np()
            if m is not None:
                self.take_np(m)
            return True
        after = self.c[j + 2] if j + 2 < len(self.c) else None
        if len(nxt.toks) == 1 and (after is None or after.kind not in {K.DET, K.NOUN, K.ATTR, K.UNK}):
            return False  # "closest towel to the left of the toilet": not "closest ... to X"
        self.mark(self.i)
        kind = str(ch.value)
        self.i += 1
        m = self.parse_np()
        if m is None:
            return False
        self.take_np(m)
        self.mark(self.i)
        frm = self.c[self.i]
        self.i += 1  # "from" / "to"
        a = self._anchor_in_view_chunk(frm) if len(frm.toks) > 1 else self.parse_anchor()
        if a is None:
            return True
        mod = Mod(kind=kind, anchors=[a], words=[ch.word, nxt.word], pos=self.next_pos())
        self.last_anchor, self.last_anchor_end = a, self.i
        self.attach(mod, False)
        return True

    def _anchor_in_view_chunk(self, frm: Chunk) -> Mention | None:
        """The chunker read "from the door" as one viewpoint phrase: its noun is the anchor."""
        rest = tuple(t for t in frm.toks[1:] if t not in lx.DETERMINERS)
        head = self.index.is_noun(rest) if rest else None
        return Mention(head=head, words=list(rest)) if head is not None else None

    def _ordinal_relation(self) -> bool:
        """"second from the left", "third closest to": an ordinal that belongs to the next relation."""
        ch = self.c[self.i]
        j = self.i + 1
        while j < len(self.c) and (self.c[j].kind in {K.FILL, K.DET, K.VIEW, K.PRON}
                                   and self.c[j].word in _ORDINAL_GAP
                                   or self.c[j].toks in {("along",), ("over",), ("in",)}):
            j += 1
        if self.kind_at(j) == K.REL:
            self.mark_range(self.i, j)
            self.i = j
            self._anchor_before = None
            self.parse_rel(ordinal=_int(ch.value))
            return True
        if self.kind_at(j) == K.PRON and self.p.target is not None:
            self.p.target.ordinal = _int(ch.value)
            self.mark_range(self.i, j + 1)
            self.i = j + 1
            return True
        return False

    # -------------------------------------------------------------- viewpoints
    def parse_view(self, role: str) -> None:
        self.mark(self.i)
        self.i += 1
        v = View(role)
        if role in {"facing", "standing_at", "back_to", "front_of"}:
            if not self._view_object(v) and role == "standing_at":
                return  # "from the left" etc.: not a viewpoint
        elif role == "enter":
            self._enter_through(v)
        elif role == "sit_side":
            v.role = "front_of"
            v.obj = self.view_obj
        self.p.views.append(v)

    def _view_object(self, v: View) -> bool:
        """The object of a facing / standing clause; False when there is no noun phrase at all."""
        obj = self.parse_anchor()
        if obj is None:
            return False
        if obj.head or obj.pronoun:
            obj.view_index = len(self.p.views)
            v.obj = obj
            self.view_obj = obj
            self.last_anchor = obj
            self.last_anchor_end = self.i
            # "facing the cabinets from the side you sit on them"
            nxt = self.peek()
            if nxt is not None and nxt.kind == K.VIEW and nxt.value == "sit_side":
                self.mark(self.i)
                self.i += 1
                v.role = "front_of"
        return True

    def _enter_through(self, v: View) -> None:
        """"as you enter through the white door": stand at that door."""
        nxt = self.peek()
        if nxt is None:
            return
        if not (nxt.kind in {K.FILL, K.REL, K.UNK} and nxt.word in _ENTER_LEAD
                or nxt.kind == K.DET and self._door_follows()):
            return
        save = self.i
        if nxt.kind != K.DET:
            self.mark(self.i)
            self.i += 1
        obj = self.parse_anchor()
        if obj is not None and obj.head:
            v.role, v.obj = "standing_at", obj
            obj.view_index = len(self.p.views)
        else:
            self.i = save

    def _on_view(self, ch: Chunk) -> None:
        role = str(ch.value)
        if ch.toks[0] == "from" and self._ordinal_from(ch):
            return
        if role == "center" and ch.word in {"in", "at"} and not self._view_follows():
            # "the chair in the middle of the room" (a location, not where the observer stands); plain "in
            # the room" says nothing
            after = self.last_anchor if self.last_anchor is not None and self.last_anchor_end == self.i else None
            self.mark(self.i)
            self.i += 1
            if set(ch.toks) & {"middle", "center", "centre"}:
                mod = Mod(kind="middle", words=list(ch.toks), pos=self.next_pos())
                if after is not None and after is not self.p.target and after.head and after.view_index is None:
                    # "the chair around the table in the middle of the room": the room's middle locates the
                    # table (the chairs stand around it); with one table it says nothing more
                    after.mods.append(mod)
                else:
                    self.attach(mod, False)
            return
        if role == "back_to" and ch.word == "facing" and not self.clause_start():
            self.c[self.i] = replace(ch, kind=K.REL, value="back_to")  # "the chair facing away from the desk"
            return
        if role in CLAUSE_ONLY_ROLES and ch.word not in VIEW_OPENERS and not self.clause_start():
            as_rel = self._view_as_relation(ch, role)
            if as_rel is not None:
                self.c[self.i] = as_rel  # read again as a relation on the next turn
            else:
                self.mark(self.i)
                self.i += 1
            return
        self.parse_view(role)

    def _ordinal_from(self, ch: Chunk) -> bool:
        """"the 2nd desk from the window", "the third chair from the door": an ordinal noun phrase followed by
        "from" and an object counts from that object — the Nth closest to it — not a viewpoint standing at it."""
        j = self.i - 1
        while self.kind_at(j) in {K.NOUN, K.PRON, K.ATTR, K.UNK}:
            j -= 1
        if self.kind_at(j) != K.ORD or j == self.i - 1:
            return False  # ("the second from the window" has no noun: "from" reads as before)
        host = next((m for m in reversed(self.mentions) if m.ordinal and m.start <= j < self.i), None)
        t = self.p.target
        if host is None and t is not None and t.ordinal:
            host = t
        if host is None:
            return False
        save = self.i
        self.mark(self.i)
        self.i += 1
        if len(ch.toks) > 1:
            head = ch.toks[-1]  # "from the door": the object is inside the phrase
            a = Mention(head=head, words=[head], start=save) if self.index.resolve(head) is not None else None
        else:
            a = self.parse_anchor()
        if a is None or a.head is None or a.head in _STRUCTURES:
            self.i = save
            return False
        host.mods.append(Mod(kind="closest", anchors=[a], words=["from"] + list(a.words), pos=self.next_pos()))
        return True

    @staticmethod
    def _view_as_relation(ch: Chunk, role: str) -> Chunk | None:
        """Outside a viewpoint clause: "the chair facing the desk" (facing), "the lamp sitting on the desk" (on)."""
        if role == "facing" or ch.word == "looking":
            return replace(ch, kind=K.REL, value="facing" if role == "facing" else "near")
        for q in range(len(ch.toks)):
            if ch.toks[q:] in RELATION_PHRASES:
                return replace(ch, kind=K.REL, value=RELATION_PHRASES[ch.toks[q:]])
        return None

    # -------------------------------------------------------------- negation, superlatives
    def _on_neg(self) -> None:
        self.mark(self.i)
        self.i += 1
        self.neg = True
        self.skip_fill()
        nxt = self.peek()
        t = self.p.target
        if nxt is None or nxt.kind not in {K.DET, K.NOUN, K.ATTR} or t is None:
            return
        save = self.i
        m = self.parse_np()
        if m is not None and m.head and t.head and m.head != t.head and self._names_same_class(m.head, t.head):
            m.head = t.head  # "the toilet paper ..., not the paper behind the toilet": the target's class
        if m is not None and m.head and m.head != t.head:
            # "on the windowsill, not the table": the previous relation, negated
            kind = t.mods[-1].kind if t.mods else "near"
            t.mods.append(Mod(kind=kind, anchors=[m], neg=True, pos=self.next_pos()))
            self.neg = False
        elif m is not None and (m.head == t.head or m.bare_pronoun) and m.attrs and not self._next_is_rel():
            t.neg_attrs.extend(m.attrs)  # "the brown door, not the white one"
            self.neg = False
        elif m is not None and (m.head == t.head or m.pronoun):
            pass  # "not the chair by X" -> the negation applies to the next relation
        else:
            self.i = save

    def _partitive_count(self) -> bool:
        """"the right one of the two (on the wall)", "one of three": a bare count after "of" is the size of
        the target's group (``Mention.number``), read by the compiler as a counted group."""
        t = self.p.target
        j = self.i - 1
        while j >= 0 and self.c[j].kind == K.DET:
            if self.c[j].word in {"other", "another"}:
                return False  # "in the middle of the other two": the others' count, not the group's
            j -= 1
        if t is None or j < 0 or self.c[j].toks[-1] != "of" or self._noun_follows(self.i + 1):
            return False
        if self.c[j].kind == K.REL and not (t.mods and not t.mods[-1].anchors):
            return False  # ("in the middle of the three": the relation took no noun phrase, the count is the group)
        n = _int(self.c[self.i].value)
        if n < 2:
            return False
        if not t.number:
            t.number = n
        self.mark(self.i)
        self.i += 1
        return True

    def _on_trailing_sup(self, ch: Chunk) -> None:
        """"the one that is tallest": a superlative after the target noun."""
        self.mark(self.i)
        t = self.p.target
        if t is not None and t.sup is None:
            t.sup = ch.value  # type: ignore[assignment]
            t.sup_pos = self.next_pos()
        self.i += 1
        if t is not None and isinstance(ch.value, tuple) and ch.value[0] in {"left", "front"}:
            self._sup_side_of(t)

    def _sup_side_of(self, t: Mention) -> None:
        """"on the far left side of the table", "to the far right of the desk": the ordering is among the objects
        at that anchor, so the anchor is a "near" relation of the target too."""
        j = self.i
        while self.kind_at(j) == K.FILL and self.c[j].word in _PART_FILLERS:
            j += 1
        if self.kind_at(j) != K.FILL or self.c[j].word != "of":
            return
        save = self.i
        self.mark_range(self.i, j + 1)
        self.i = j + 1
        a = self.parse_anchor()
        if a is None or not a.head or a.unknown or self._room_mention(a):
            self.i = save
            return
        words = [c.word for c in self.c[save:j + 1]]
        t.mods.append(Mod(kind="near", anchors=[a], words=words, pos=self.next_pos()))
        self.last_anchor, self.last_anchor_end = a, self.i

    # -------------------------------------------------------------- the target
    def take_np(self, m: Mention) -> None:
        if m.head and m.head.split()[-1] in lx.ROOM_WORDS and not self.index.resolve(m.head):
            return  # "the room", "the kitchen area": not an object
        if self._seen_phrase(m) or self._structure_participle(m):
            return
        t = self.p.target
        if t is None:
            self._first_np(m)
            return
        if t.unknown and m.head and not m.unknown and m.head not in _STRUCTURES \
                and self.index.resolve(m.head) is not None:
            # the first noun phrase had no known noun ("it is a two slice, white toaster"): a later known
            # noun that is not an anchor names the target
            self.p.ignored.extend(t.words)
            t.head, t.words, t.alt_heads, t.unknown = m.head, list(m.words), list(m.alt_heads), False
            t.attrs.extend(a for a in m.attrs if a not in t.attrs)
            self.p.notes.append(f"target {t.head!r}: the first noun phrase had no known noun")
            return
        if t.head in GENERIC_HEADS and m.head and m.head not in GENERIC_HEADS and not m.unknown \
                and self._predicative(m.start):
            # "the object is a table", "the highlighted object is the shelf ...": the specific noun
            t.head, t.words, t.alt_heads, t.unknown = m.head, list(m.words), list(m.alt_heads), False
            t.plural = t.plural or m.plural
        if m.head is not None and not m.bare_pronoun and m.start > t.start \
                and (self._names_others(m) or self._indefinite(m)) \
                and (m.head == t.head or self._target_again(m, t, plural_ok=True)) and self._inverted_relation(m):
            # "above it is another white pillow", "on top of the pillow is a yellow pillow", "to the right of the
            # black chair is a yellow office chair": the target is below / left of that other member of its class
            return
        if m.head is not None and not m.bare_pronoun and self._others_of_the_class(m, t):
            # "... . there are two chairs to the right", "there's other chairs to the left": other members of
            # the target's class, placed relative to it; not the target
            self.p.ignored.extend(m.words)
            self._loose = self._subject = m
            self.last_anchor, self.last_anchor_end = m, self.i
            return
        subj = self._subject
        if m.head is None and m.attrs and subj is not None and subj is not t and subj.head and not subj.unknown \
                and self._predicative(m.start) and all(c.kind == K.ATTR for c in self.c[m.start:self.i]):
            _merge_into(subj, m)  # "... . the table is white": the subject's colour, not the target's
            return
        unit = m.unknown and bool(m.head) and L.singular((m.head or "").split()[-1]) in GROUP_WORDS \
            and self._predicative(m.start)  # "it is the highest roll (in the pile)": a unit of the target's class
        if unit:
            self.mark_range(m.start, self.i)
        if m.head is None or m.head == t.head or m.bare_pronoun or unit or self._target_again(m, t) \
                or self._predicate_of_target(m, t):
            _merge_into(t, m)  # predicative or appositive: "it is a white chair", "the one on the left"
            if self._opens_sentence(m.start):
                self._subject = None  # "... . the chair is next to ...", "... . it is ...": the target again
            if m.number and not t.number:
                t.number = m.number
            return
        if self._inverted_relation(m) or self._more_inverted_subjects(m):
            return
        # a loose noun phrase that is neither target nor anchor. After a selection cue in a later clause
        # ("There is a bookshelf between two doors. It is the door on the left") it is the real target.
        if not m.unknown and self.c[m.start].kind != K.NOUN and self._after_cue(m.start) and m.start > t.start:
            self.p.ignored.extend(t.words)
            self.p.target = m
            self.p.notes.append(f"target switched to {m.head!r} after a selection cue")
            return
        # another object of the description ("there is a nightstand on the right side"): relations right
        # after it are about it, not the target
        self.p.ignored.extend(m.words)
        self._loose, self._loose_end = m, self.i
        self.last_anchor, self.last_anchor_end = m, self.i
        if self._opens_sentence(m.start) or self._subject is not None and self._subject is not t:
            prev, prev_end = self._subject, self._subject_end
            self._subject, self._subject_end = m, self.i  # (also "there is a pc under the desk and a chair ...": the newest of them)
            between = self.c[prev_end:m.start] if prev is not None and prev is not t and prev_end >= 0 else []
            if between and all(c.kind in {K.AND, K.DET} or c.kind == K.PUNCT and c.word == "," for c in between) \
                    and prev in self._subject_group:
                self._subject_group = [*self._subject_group, m]  # "a monitor and a keyboard are on it"
            else:
                self._subject_group = [m]
            if self._opens_sentence(m.start) and m.head and not m.unknown and not (m.plural or m.number):
                # "a chair at a table. the table is in the corner.": the anchor named again; the sentence
                # constrains that anchor
                det = self.c[m.start]
                earlier = next((a for a in reversed(self.mentions[:-1]) if a.head == m.head and a is not t
                                and a is not m and a.start < m.start), None)
                if earlier is not None and not (det.kind == K.DET and det.word in {"a", "an", "another", "other"}):
                    self._subject = earlier

    def _seen_phrase(self, m: Mention) -> bool:
        """"a sink can be seen in front of it", "a table can also be seen ...": what "can be seen" is said of is
        something seen from the target, never the target itself."""
        j = with_at = self.i
        if self.kind_at(j) == K.REL and self.c[j].toks == ("with",):
            # "a table with chairs can be seen in front of the bed": the seen object's own "with" phrase
            j += 1
            while self.kind_at(j) in {K.DET, K.ATTR, K.NUM}:
                j += 1
            j += 1 if self.kind_at(j) == K.NOUN else len(self.c)
        start = j
        while self.kind_at(j) == K.FILL and self.c[j].word in _SEEN_LEAD:
            j += 1
        lead = {self.c[q].word for q in range(start, j)}
        if not lead & {"can", "could"} or j >= len(self.c) or self.c[j].word != "seen" or not m.head or m.unknown:
            return False  # "can (also) be seen"; "the bathtub is seen from the top" is said of the target
        if start > with_at:
            self.mark(with_at)
            self.i = with_at + 1
            a = self.parse_anchor()
            if a is not None and a.head:
                m.mods.append(Mod(kind="with", anchors=[a], words=["with", *a.words], pos=self.next_pos()))
        self.mark_range(self.i, j + 1)
        self.i = j + 1
        self.p.ignored.extend(m.words)
        if self._relation_to_it_before(m):
            # "under it a sink can be seen": the sink is under the target; the target is above it
            rel_idx, mod = self._rel_mod or (0, Mod(kind=""))
            mod.kind = _INVERSE_KIND[mod.kind]
            mod.anchors = [m]
            self._loose = m
            self.last_anchor, self.last_anchor_end = m, self.i
            return True
        prev, t = self._loose, self.p.target
        between = self.c[self._loose_end:m.start] if prev is not None and self._loose_end >= 0 else []
        self._seen_group = [m]
        if prev is not None and prev is not t and prev.head and between \
                and all(c.kind in {K.AND, K.DET} or c.kind == K.PUNCT and c.word == "," for c in between):
            self._seen_group = [prev, m]  # "a round table and chair can be seen beside this chair"
        self._seen = (self.i, m)
        self._loose = m
        self.last_anchor, self.last_anchor_end = m, self.i
        return True

    def _seen_relation(self, mod: Mod, rel_idx: int) -> bool:
        """The relation right after "X can be seen": the target stands in the inverse relation to X ("a sink
        can be seen in front of it": the target is behind the sink; "a table can be seen in front of the door"
        with no target yet: the door, behind the table)."""
        if self._seen is None or self._seen[0] != rel_idx or len(mod.anchors) != 1 or mod.kind not in _INVERSE_KIND:
            return False
        seen = self._seen[1]
        self._seen = None
        a, t = mod.anchors[0], self.p.target
        inv = Mod(kind=_INVERSE_KIND[mod.kind], anchors=[seen], neg=mod.neg, words=list(mod.words), pos=mod.pos)
        if a.bare_pronoun or (t is not None and a.head == t.head):
            # one relation per object seen there ("a table and a chair can be seen beside it")
            invs = [Mod(kind=inv.kind, anchors=[x], neg=inv.neg, words=list(inv.words), pos=inv.pos)
                    for x in self._seen_group if x is not seen] + [inv]
            if t is None:
                self.pending.extend(invs)
            else:
                t.mods.extend(invs)
            return True
        if t is None and a.head and not a.unknown and a.head not in _STRUCTURES \
                and a.head.split()[-1] not in lx.ROOM_WORDS:
            a.mods.append(inv)
            self.p.target = a
            a.mods.extend(self.pending)
            self.pending = []
            self.p.notes.append(f"target {a.head!r}: what the {seen.head} is seen {' '.join(mod.words)}")
            self.last_anchor, self.last_anchor_end = seen, self.i
            return True
        return False

    def _relation_to_it_before(self, m: Mention) -> bool:
        """Is ``m`` straight after a sentence-opening relation to "it" ("under it a sink ...", "next to it a
        lamp ...")? That relation is said of ``m``, not of the target."""
        j = m.start - 1
        while j >= 0 and self.c[j].kind == K.DET:
            j -= 1
        if self.kind_at(j) != K.PRON or self.c[j].word != "it" or self._rel_mod is None:
            return False
        rel_idx, mod = self._rel_mod
        if rel_idx != j - 1 or (rel_idx > 0 and self.c[rel_idx - 1].kind != K.PUNCT) or mod.kind not in _INVERSE_KIND:
            return False
        t = self.p.target
        return mod in (t.mods if t is not None else self.pending) and len(mod.anchors) == 1 \
            and mod.anchors[0].bare_pronoun

    def _structure_participle(self, m: Mention) -> bool:
        """"it is wall mounted", "microwave is wall mounted": a wall / ceiling / floor before a participle
        with no noun after it is where the object is fixed (on it), never the object described."""
        ch = self.peek()
        if m.head not in _STRUCTURES or m.attrs or m.mods or ch is None or ch.word not in _FIXED_PARTICIPLES \
                or self.kind_at(self.i + 1) in {K.NOUN, K.ATTR, K.UNK}:
            return False
        self.mark(self.i)
        self.i += 1
        self.attach(Mod(kind="on", anchors=[m], words=[*m.words, ch.word], pos=self.next_pos()), False)
        self.last_anchor, self.last_anchor_end = m, self.i
        return True

    def _inverted_relation(self, m: Mention) -> bool:
        """"below it is a copier", "to the left of it are two chairs", "on top of it sits a lamp", "directly in
        front of the desk is a chair" (the desk the target), "in front of the bench a chair is also there": a
        sentence that opens with a relation to the target ("it" or the target's own noun) and then names
        another object: the target stands in the inverse relation to that object."""
        if self._rel_mod is None:
            return False
        rel_idx, mod = self._rel_mod
        t = self.p.target
        if t is None or mod not in t.mods or mod.kind not in _INVERSE_KIND or len(mod.anchors) > 1 \
                or (rel_idx > 0 and self.c[rel_idx - 1].kind not in {K.PUNCT, K.AND}):
            return False
        about: Mention | None = None  # the earlier anchor the sentence is about ("... . on the table is a lamp")
        if mod.anchors:
            a = mod.anchors[0]
            if a is not self.last_anchor:
                return False
            if not self._refers_to_target(a) and not (m.head == t.head and self._names_target_again(a)):
                if not (a.head and not a.unknown and m.head and not m.unknown and rel_idx > 0
                        and self.c[rel_idx - 1].word in _SENTENCE_END):
                    return False
                about = next((e for e in reversed(self.mentions) if e.head == a.head and e is not a and e is not t
                              and e.start < rel_idx), a)
            gap = [c.word for c in self.c[self.last_anchor_end:m.start] if c.kind != K.DET and c.word != ","]
        else:
            # "... . in front, there is a black chair", "to the left is a lamp": the relation is to the target
            gap = [c.word for c in self.c[rel_idx + 1:m.start] if c.kind != K.DET and c.word != ","]
            if not gap:
                return False
        after = self.c[self.i].word if self.i < len(self.c) else ""
        if gap:
            if gap[0] == "there":
                gap = gap[1:]
            if not gap or not all(w in _PLACED_VERBS for w in gap):
                return False
        elif after not in _PLACED_VERBS:
            return False
        frame = about is None and mod.kind in {"front", "behind"} and m.head != t.head
        mod.kind = "near" if frame else _INVERSE_KIND[mod.kind]  # "behind it is a bed": the target's own frame
        mod.anchors = [m]
        self.last_anchor, self.last_anchor_end = m, self.i
        self._inverted = (self.i, mod)
        if about is None and mod.kind in {"left", "right"} and m.head != t.head:
            t.mods.remove(mod)  # "to the left of it is a table": as across sentences, another class's side is not read
        if about is not None:
            # "the chair is next to the table. on the table is a lamp.": a fact about the table, not the chair
            t.mods.remove(mod)
            if about is not a:
                about.mods.append(mod)
        return True

    def _more_inverted_subjects(self, m: Mention) -> bool:
        """"on it is a monitor and a keyboard", "on it, there is one monitor, one keyboard and one mouse": the
        subjects conjoined to the one an opening relation was inverted onto are anchors of that relation too."""
        if self._inverted is None or not m.head or m.unknown:
            return False
        end, mod = self._inverted
        between = self.c[end:m.start]
        if not between or not all(c.kind in {K.AND, K.DET} or c.kind == K.PUNCT and c.word == "," for c in between) \
                or not any(c.kind in {K.AND, K.PUNCT} for c in between):
            return False
        t = self.p.target
        if t is None or m.head == t.head or mod.kind not in _MULTI_ANCHOR_KINDS | {"has_on"}:
            return False
        mod.anchors.append(m)
        self._inverted = (self.i, mod)
        self.last_anchor, self.last_anchor_end = m, self.i
        return True

    def _opens_sentence(self, start: int) -> bool:
        """Does the noun phrase at ``start`` open a sentence after the first ("... . this table is ...",
        "... . there is a couch ...")?"""
        j = start - 1
        while j >= 0 and (self.c[j].kind == K.DET or self.c[j].kind == K.FILL and self.c[j].word in _SUBJECT_LEAD):
            j -= 1
        return j >= 0 and self.c[j].kind == K.PUNCT and self.c[j].word in _SENTENCE_END

    def _others_of_the_class(self, m: Mention, t: Mention) -> bool:
        """A later sentence opening with other members of the target's class followed by a relation ("there
        is another sink to the left", "there are two other monitors to the right of it"). A plain count ("there
        are two monitors on the desk, this is the one on the left") stays the target's group."""
        if m.start <= t.start or m.head != t.head and not self._target_again(m, t, plural_ok=True) \
                or not self._next_is_rel():
            return False
        listed = self._subject is not None and self._subject is not t and self._subject.head == m.head \
            and self.kind_at(m.start - 1) == K.AND  # "there are two chairs to the right, and one chair to the left"
        if not (self._opens_sentence(m.start) or listed):
            return False
        if self._names_others(m):
            return True
        if m.number and self._bare_side_follows():
            # "... . there are two chairs to the right": a count placed on a side of the target (no anchor after
            # the side) is other members, unlike "there are two monitors on the desk" (the target's group)
            return True
        # "... . there is a chair to the immediate left of it": a chair related to "it" is another one
        j = self.i
        while self.kind_at(j) == K.FILL:
            j += 1
        det = self.c[m.start]
        return (det.kind == K.DET and det.word in {"a", "an"} or bool(m.number)) and self.kind_at(j) == K.REL \
            and self.c[j].toks[-1] in {"of", "to", "from"} and self.kind_at(j + 1) == K.PRON \
            and self.c[j + 1].word == "it"

    def _bare_side_follows(self) -> bool:
        """The next relation is a side with no noun phrase after it ("to the right", "on the left.")."""
        j = self.i
        while self.kind_at(j) == K.FILL:
            j += 1
        if self.kind_at(j) != K.REL or self.c[j].value not in _BARE_SIDES or self.c[j].toks[-1] in {"of", "from"}:
            return False
        return self.kind_at(j + 1) in {None, K.PUNCT, K.AND}

    def _names_others(self, m: Mention) -> bool:
        """"another lamp", "two other chairs": not the target."""
        return any(w in {"other", "another", "others"} for c in self.c[m.start:self.i] for w in c.toks)

    def _target_again(self, m: Mention, t: Mention, plural_ok: bool = False) -> bool:
        """"the small office chair. the chair is under the table": a later sentence whose subject is the
        target's head word (or the target's class for a head-word variant) with a definite determiner names
        the target again, not another object ("there is a chair to the left" does not)."""
        if not (m.head and t.head) or m.unknown or t.unknown or (m.plural or m.number) and not plural_ok \
                or not self._opens_sentence(m.start):
            return False
        det = self.c[m.start]
        if det.kind == K.DET and det.word not in {"the", "this", "that"} and not plural_ok:
            return False
        mw, tw = m.head.split(), t.head.split()
        if mw[-1] == tw[-1] or m.head in t.alt_heads or tw[-1].endswith(mw[-1]):  # "armchair" ... "the chair"
            return True
        a, b = self.index.resolve(m.head), self.index.resolve(t.head)
        return a is not None and b is not None and bool(set(b.rows.tolist()) & set(a.rows.tolist()))

    def _predicate_of_target(self, m: Mention, t: Mention) -> bool:
        """"this is a black office chair. it is ... the center chair on that side": the complement of "it is" /
        "this is" named by the target's head word (or the head word of one of its label variants) says more
        about the target; it is no new object for a selection cue to switch to."""
        if not (m.head and t.head) or m.unknown or t.unknown or m.plural or m.number or self._names_others(m):
            return False
        j = m.start - 1
        if not (j >= 1 and self.c[j].word in {"is", "was"} and self.c[j - 1].kind in {K.PRON, K.DET, K.FILL}
                and self.c[j - 1].word in {"it", "this"}):
            return False
        mw, tw = m.head.split(), t.head.split()
        return mw[-1] == tw[-1] or m.head in t.alt_heads or tw[-1].endswith(mw[-1])

    def _indefinite(self, m: Mention) -> bool:
        """"a yellow pillow", "two chairs": an indefinite noun phrase (a new object, not one named before)."""
        det = self.c[m.start]
        return det.kind == K.DET and det.word in {"a", "an"} or bool(m.number)

    def _names_target_again(self, a: Mention) -> bool:
        """"the black chair" after "the black, wheeled office chair": a definite singular anchor named by the
        target's head word (or a variant the scene gives the same objects) with no other mention of that class
        in between: the target again."""
        t = self.p.target
        if t is None or not (a.head and t.head) or a.unknown or a.plural or a.number \
                or self.c[a.start].word not in {"the", "this", "that"}:
            return False
        if a.head.split()[-1] != t.head.split()[-1] and a.head not in t.alt_heads:
            return False
        return not any(e.head == a.head and e is not t and e is not a for e in self.mentions)

    def _refers_to_target(self, a: Mention) -> bool:
        """"it", "this", "the desk" (the target's own noun) as an anchor."""
        t = self.p.target
        if t is None:
            return False
        if a.bare_pronoun:
            return not a.one and not a.plural
        return bool(a.head) and a.head == t.head and not a.plural and not a.number

    def _predicative(self, start: int) -> bool:
        """Is the noun phrase at ``start`` the complement of "is" / "are" ("the object is a table")?"""
        return start > 0 and self.c[start - 1].word in {"is", "are", "was", "be"}

    def _first_np(self, m: Mention) -> None:
        if m.bare_pronoun:
            # "the one ...", "it is the chair": wait for a noun; keep its modifiers
            self._said_one = self._said_one or m.one
            if self._pron is None:
                self._pron = m
            else:
                _merge_into(self._pron, m)
            return
        pron = self._pron
        if pron is not None and self._described_against_it(pron, m):
            # "this is rectangular and in front of the couch. there is a pitcher on top of it": the pitcher is
            # another object, described against the target ("it"), which no noun names
            self._classless_target(pron)
            self._loose = m
            self._against_it = m
            self.last_anchor, self.last_anchor_end = m, self.i
            return
        self.p.target = m
        self._target_end = self.i
        if pron is not None:
            m.attrs = pron.attrs + m.attrs
            m.sup = m.sup or pron.sup
            m.ordinal = m.ordinal or pron.ordinal
        m.mods.extend(self.pending)
        self.pending = []

    def _fallback_target(self, plural_only: bool = False) -> None:
        """No non-anchor noun: a plural mention names the group the target is in ("facing the radiators, the
        correct one is on the right"); else the first anchor's / viewpoint object's class. At the end of a
        sentence with "the one" still waiting for its noun (``plural_only``), only the plural mention: a
        later sentence describes other objects ("... the correct one is on the right. There is a person
        by it")."""
        pron = self._pron
        anchors = [a for mod in self.pending for a in mod.anchors]
        views = [v.obj for v in self.p.views if v.obj is not None]

        def ok(a: Mention) -> bool:
            return bool(a.head) and not a.unknown and a.head not in _STRUCTURES \
                and (a.head or "").split()[-1] not in lx.ROOM_WORDS

        cand = None
        if pron is not None:
            cand = next((a for a in views + anchors if ok(a) and (a.plural or a.number)), None)
        if cand is None and plural_only:
            return
        if cand is None and pron is not None and not self._said_one and not views:
            # "it is wall mounted. under it a sink can be seen", "this item is tall and narrow": a pronoun
            # subject that no noun names and no viewpoint introduces; its anchors are other objects
            self._classless_target(pron)
            return
        if cand is None:
            # without "the one": "look at the picture above the seat" -> what one looks at
            cand = next((a for a in (anchors + views if pron is not None else views + anchors) if ok(a)), None)
        if cand is None:
            return
        t = Mention(head=cand.head, words=list(cand.words), attrs=list(cand.attrs), sup=cand.sup,
                    ordinal=cand.ordinal, mods=list(cand.mods), plural=cand.plural)
        if pron is not None:
            t.number = cand.number  # "the side with two monitors, the bigger one": one of those two
            t.attrs = t.attrs + [a for a in pron.attrs if a not in t.attrs]
            t.sup = pron.sup or t.sup
            t.ordinal = pron.ordinal or t.ordinal
        t.mods += [m for m in self.pending if cand not in m.anchors]
        self.p.target = t
        self.p.notes.append(f"no target noun; guessed {cand.head!r} from the anchors")
        self.pending = []

    def _described_against_it(self, pron: Mention, m: Mention) -> bool:
        """A pronoun subject with a description of its own in an earlier sentence, then a noun phrase followed
        by a relation to "it" ("... there is a pitcher sitting on top of it", "the couch is left of it")."""
        if not (pron.attrs or self.pending) or m.unknown or not m.head or m.head in lx.PART_OWNERS \
                or m.head in PART_WORDS or not any(self.c[q].word in _SENTENCE_END for q in range(pron.start, m.start)):
            return False
        j = self.i
        while self.kind_at(j) in {K.FILL, K.UNK} and j < self.i + 3:
            j += 1
        if self.kind_at(j) != K.REL or self.c[j].value not in _INVERSE_KIND:
            return False
        return self.kind_at(j + 1) == K.PRON and self.c[j + 1].word == "it"

    def _classless_target(self, pron: Mention) -> None:
        """The target is an object of any class, read from the description's relations and attributes."""
        if not (pron.attrs or pron.sup or pron.ordinal or self.pending):
            return
        t = Mention(attrs=list(pron.attrs), sup=pron.sup, ordinal=pron.ordinal, mods=list(self.pending),
                    pronoun=True, classless=True, words=list(pron.words), start=pron.start)
        self.p.target = t
        self.p.notes.append("no target noun: any object the description fits")
        self.pending = []

    def finish(self) -> Parse:
        if self.p.target is None:
            self._fallback_target()
        t = self.p.target
        if t is not None and t.head in GENERIC_HEADS and not t.alt_heads:
            # "the white oval shaped object on the wall": no class named (not the scene's catch-all "object")
            t.head, t.classless = None, True
        for j, ch in enumerate(self.c):
            if j not in self.used and ch.kind in {K.UNK, K.ATTR, K.NOUN, K.SUP, K.ORD, K.NUM}:
                self.p.ignored.extend(ch.toks)
        return self.p

    # -------------------------------------------------------------- main loop
    def _side_view(self) -> bool:
        """"with the closet on your right", "when the bed is on your left", "keeping the door to your left":
        a viewpoint given by the side an object is on."""
        ch = self.c[self.i]
        if not (ch.kind in {K.FILL, K.UNK} and (ch.word in VIEW_OPENERS or ch.word in _SIDE_OPENERS)
                or ch.kind == K.REL and ch.toks == ("with",)):
            return False
        j = self.i + 1
        while self.kind_at(j) in {K.DET, K.ATTR, K.NUM, K.NOUN, K.UNK, K.FILL} and j < self.i + 8:
            if self.kind_at(j) == K.FILL and self.c[j].word not in _SIDE_LINKS:
                return False
            j += 1
        rel = self.c[j] if j < len(self.c) else None
        if rel is None or rel.kind != K.REL or rel.value not in {"left", "right"} or "your" not in rel.toks:
            return False
        save, n_mentions = self.i, len(self.mentions)
        self.mark(self.i)
        self.i += 1
        m = self.parse_np()
        if m is None or not m.head or m.unknown:
            self.i = save
            del self.mentions[n_mentions:]
            return False
        while self.i < j and self.kind_at(self.i) == K.FILL:
            self.mark(self.i)
            self.i += 1
        if self.i != j:
            self.i = save
            del self.mentions[n_mentions:]
            return False
        self.mark(j)
        self.i = j + 1
        m.view_index = len(self.p.views)
        self.p.views.append(View(role=f"side_{rel.value}", obj=m))
        self.view_obj = self.last_anchor = m
        self.last_anchor_end = self.i
        return True

    def step(self) -> None:
        """Read the chunk at ``self.i`` (and whatever it governs)."""
        ch = self.c[self.i]
        k = ch.kind
        if k in {K.FILL, K.REL, K.UNK} and self._side_view():
            return
        if k in {K.FILL, K.REL} and self._on_its_side():
            return
        if k == K.VIEW:
            self._on_view(ch)
        elif k == K.REL and self._is_position_adjective(ch, self.i, self.i):
            m = self.parse_np()  # "facing the sink, left cup"
            if m is None:
                self.i += 1
            else:
                self.take_np(m)
        elif k == K.REL and self._part_noun_phrase():
            pass
        elif k == K.REL:
            if not self._adjectival_superlative():
                self._anchor_before = self.last_anchor if self.last_anchor_end == self.i else None
                self.parse_rel()
        elif k == K.NEG:
            self._on_neg()
        elif k == K.NUM and self._partitive_count():
            pass
        elif k == K.ORD and self._ordinal_relation():
            pass
        elif k == K.SUP and self.p.target is not None and self._next_is_not_np_start():
            self._on_trailing_sup(ch)
        elif k in _NP_START or (k == K.UNK and self.p.target is None and self._unk_is_noun()):
            m = self.parse_np(allow_bare=k == K.UNK)
            if m is None:
                self.i += 1
            else:
                self.take_np(m)
        else:
            if k == K.PUNCT and ch.word in {".", "?", "!"} and self.p.target is None and self._pron is not None:
                self._fallback_target(plural_only=True)
            if k in {K.NAV, K.FILL, K.DET, K.AND, K.PUNCT, K.THEN}:
                self.mark(self.i)
            if k == K.PUNCT and ch.word in _SENTENCE_END:
                self._subject = self._inverted = None
                self.neg = False  # a negation never reaches into the next sentence ("a chair with no arms. closest to ...")
            self.i += 1

    def _part_noun_phrase(self) -> bool:
        """"a chair with a black back", "has four legs and a bent back", "the couch with no back": a part word
        the chunker reads as a relation ("back", "top") after an adjective or after "with (no)" is a part of
        the object, which describes it; it is no anchorless relation ("in the back")."""
        ch = self.c[self.i]
        if len(ch.toks) != 1 or ch.word not in _PART_RELS:
            return False
        nxt = self.kind_at(self.i + 1)
        if nxt in {K.NOUN, K.ATTR} or (nxt == K.FILL and self.c[self.i + 1].word == "of"):
            return False  # "the back wall", "the top of the shelf"
        j = self.i - 1
        while j >= 0 and self.c[j].kind in {K.ATTR, K.UNK}:
            j -= 1
        prev = self.c[j] if j >= 0 else None
        after_adjective = j < self.i - 1 and prev is not None and prev.kind in {K.DET, K.NUM}
        after_with = prev is not None and (prev.kind == K.NEG and prev.word == "no" and j > 0
                                           and self.c[j - 1].kind == K.REL and self.c[j - 1].value == "with")
        if not (after_adjective or after_with):
            return False
        if after_with:
            self.neg = False  # "with no back": the negation was about the part
        self.mark_range(max(j, 0), self.i + 1)
        self.i += 1
        return True

    def run(self) -> Parse:
        while self.i < len(self.c):
            self.step()
        return self.finish()


_SENTENCE_END = {".", ";", "!", "?"}
_DIRECTIONAL = {"left", "right", "front", "behind"}  # across sentences: in the frame of the other object
_BARE_SIDES = {"left", "right", "front", "behind", "above", "below"}  # "there are two chairs to the right"
_SUBJECT_LEAD = {"there", "is", "are", "'s", "also", "and", "then"}


def _is_participle(word: str) -> bool:
    """A placement participle ("hanging", "placed", "sitting") linking a possessed object to its relation."""
    return word in _PARTICIPLES


def _merge_into(t: Mention, m: Mention) -> None:
    """Another mention of ``t`` ("it is a white chair"): its attributes, superlative and ordinal."""
    t.attrs.extend(a for a in m.attrs if a not in t.attrs)
    t.sup = t.sup or m.sup
    t.ordinal = t.ordinal or m.ordinal


def parse_tokens(toks: Sequence[str], index: NounIndex) -> Parse:
    return parse_chunks(chunk(toks, index), index)


def parse_chunks(chunks: Sequence[Chunk], index: NounIndex) -> Parse:
    """Chunks -> Parse; a sentence that starts with a navigation verb is split into commands."""
    if any(c.kind == K.NAV for c in chunks) and _starts_with_nav(chunks):
        return _parse_navigation(chunks, index)
    return _Parser(chunks, index).run()


_NAV_PREAMBLE = {"please", "now", "first", "can", "you", ",", "could", "would", "robot", "i", "want", "need", "to"}
_NAV_LEAD = {"and", ",", "to", "the", "over", "near", "next"}


def _starts_with_nav(chunks: Sequence[Chunk]) -> bool:
    for c in chunks:
        if c.kind in {K.FILL, K.PUNCT} and c.word in _NAV_PREAMBLE:
            continue
        return c.kind == K.NAV
    return False


def split_commands(chunks: Sequence[Chunk]) -> list[list[Chunk]]:
    """Navigation: one chunk list per command, split at navigation verbs, "then" and "." / ";"."""
    segments: list[list[Chunk]] = [[]]
    for c in chunks:
        if c.kind in {K.NAV, K.THEN} or (c.kind == K.PUNCT and c.word in {";", "."}):
            if segments[-1]:
                segments.append([])
            if c.kind == K.NAV and c.toks[-1] == "between":
                segments[-1].append(Chunk(K.REL, ("between",), "between", c.start))
            continue
        segments[-1].append(c)
    out = []
    for seg in segments:
        # drop the "and" / "," linking the commands
        while seg and seg[-1].kind in {K.AND, K.PUNCT}:
            seg = seg[:-1]
        while seg and seg[0].kind in {K.AND, K.PUNCT, K.FILL} and seg[0].word in _NAV_LEAD:
            seg = seg[1:]
        if seg:
            out.append(seg)
    return out


def _go_between(seg: list[Chunk], index: NounIndex) -> Parse | None:
    """"go between A and B", "go between the couches"."""
    sub = _Parser(seg, index)
    sub.parse_rel()
    mods = sub.pending
    if mods and len(mods[0].anchors) == 2:
        return Parse(nav_between=(mods[0].anchors[0], mods[0].anchors[1]))
    if mods and len(mods[0].anchors) == 1 and mods[0].anchors[0].plural:
        a = mods[0].anchors[0]
        return Parse(nav_between=(a, a))
    return None


def _parse_navigation(chunks: Sequence[Chunk], index: NounIndex) -> Parse:
    top = Parse()
    for seg in split_commands(chunks):
        if seg[0].kind == K.REL and seg[0].value in _BETWEEN_KINDS:
            between = _go_between(seg, index)
            if between is not None:
                top.nav.append(between)
                continue
        if seg[0].kind == K.REL and seg[0].value in {"near", "closest"}:
            seg = seg[1:]  # "go next to the table"
        cmd = _Parser(seg, index).run()
        if cmd.target is not None:
            top.nav.append(cmd)
        top.ignored.extend(cmd.ignored)
    return top
