"""From English to a small semantic structure: a target noun phrase with constraints, a viewpoint.

Two stages, both deterministic:

1. ``chunk``: longest-match over the token list against the phrase tables (viewpoint phrases,
   relation phrases, navigation verbs, superlatives) and the scene's noun index (multi-word labels,
   plurals, synonyms). Each chunk has a kind: NOUN REL VIEW NAV SUP ORD NUM ATTR NEG DET PRON AND
   PUNCT THEN FILL UNK.
2. ``parse``: a left-to-right reading of the chunks. The target is the first noun phrase that is not
   in a viewpoint clause and not the anchor of a relation. Every relation phrase takes the noun
   phrase(s) after it as anchors ("between A and B" takes two) and attaches to the target; it attaches
   to the previous anchor instead (nesting: "the pillow on the couch next to the window") when it
   follows that anchor directly and the anchor's class has several instances in the scene. Relation
   phrases before the target attach to it too ("next to the door, the chair"). Negation ("not",
   "isn't", "without", "not the one by ...") marks the next constraint as an exclusion.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from ..scene import labels as L
from . import lexicon as lx
from .nouns import MAX_NOUN_LEN, NounIndex
from .relations import MAX_RELATION_LEN, NO_ANCHOR_KINDS, RELATION_PHRASES, SUPPORT_TAILS
from .viewpoint import CLAUSE_ONLY_ROLES, MAX_VIEW_LEN, VIEW_OPENERS, VIEW_PHRASES

_WORD_RE = re.compile(r"[^\W_]+(?:'[^\W_]+)?|[,.;:!?()]")  # letters of any script, digits


@dataclass
class Chunk:
    kind: str
    toks: tuple[str, ...]
    value: object = None
    start: int = 0


@dataclass
class Mention:
    head: str | None = None  # normalised noun phrase
    attrs: list[str] = field(default_factory=list)
    sup: tuple[str, int] | None = None  # superlative (key, index)
    ordinal: int | None = None
    number: int | None = None  # "two chairs"
    plural: bool = False
    pronoun: bool = False  # "it", "them", "this one"
    mods: list[Mod] = field(default_factory=list)
    words: list[str] = field(default_factory=list)
    view_index: int | None = None  # set when this mention is the object of a viewpoint clause
    alt_heads: list[str] = field(default_factory=list)  # other nouns of a compound ("sofa table")
    unknown: bool = False  # the head is not a known noun
    neg_attrs: list[str] = field(default_factory=list)  # "the brown door, not the white one"
    start: int = 0  # chunk index where the phrase starts
    antecedent: Mention | None = None  # what a pronoun refers to
    sup_pos: int = -1  # sentence position of a superlative stated after the noun ("the one that is tallest")

    def __repr__(self) -> str:  # compact, for debugging and docs
        bits = [self.head or ("<pron>" if self.pronoun else "<none>")]
        if self.attrs:
            bits.append(f"attrs={self.attrs}")
        if self.sup:
            bits.append(f"sup={self.sup}")
        if self.ordinal:
            bits.append(f"ord={self.ordinal}")
        if self.mods:
            bits.append(f"mods={self.mods}")
        return "NP(" + ", ".join(bits) + ")"


@dataclass
class Mod:
    kind: str
    anchors: list[Mention] = field(default_factory=list)
    neg: bool = False
    ordinal: int | None = None  # "second closest", "third from the left"
    words: list[str] = field(default_factory=list)
    pos: int = 0  # order in the sentence

    def __repr__(self) -> str:
        return f"{'NOT ' if self.neg else ''}{self.kind}{self.anchors}{f'#{self.ordinal}' if self.ordinal else ''}"


@dataclass
class View:
    role: str  # facing | standing_at | back_to | front_of | enter | sit_side
    obj: Mention | None = None


@dataclass
class Parse:
    target: Mention | None = None
    views: list[View] = field(default_factory=list)
    ignored: list[str] = field(default_factory=list)
    nav: list[Parse] = field(default_factory=list)  # navigation commands, in order
    nav_between: tuple[Mention, Mention] | None = None  # a "go between A and B" command
    notes: list[str] = field(default_factory=list)


# ------------------------------------------------------------------ tokenisation
def tokenize(text: str) -> list[str]:
    t = text.lower().replace("\u2019", "'").replace("`", "'").replace("\u2018", "'")
    t = re.sub(r"[-_/]", " ", t)
    out: list[str] = []
    words = _WORD_RE.findall(t)
    for k, w in enumerate(words):
        w = w.strip("'")
        nxt = words[k + 1] if k + 1 < len(words) else ""
        if not w:
            continue
        if w == "its" and (not out or out[-1] in _PUNCT or out[-1] in {"and", "but", "so", "then"}
                           or nxt in {"the", "a", "an", "on", "in", "to", "next", "near", "by", "under", "above",
                                      "behind", "closest", "not", "located", "one", "that", "this"}):
            out.extend(["it", "is"])  # "its the chair on the left" (a clause start): it's
        elif w in lx.CONTRACTIONS:
            out.extend(lx.CONTRACTIONS[w].split())
        elif w.endswith("n't"):
            out.extend([w[:-3], "not"])
        elif w.endswith("'s"):
            out.extend([w[:-2]])
        elif w.endswith("'re") or w.endswith("'ll") or w.endswith("'ve"):
            out.append(w[:-3])
        else:
            out.append(w)
    return out


_PUNCT = {",", ".", ";", ":", "!", "?", "(", ")"}
_AND = {"and", "or", "plus", "nor"}
_THEN = {"then", "afterwards", "finally", "lastly"}


def chunk(toks: list[str], index: NounIndex) -> list[Chunk]:
    out: list[Chunk] = []
    i, n = 0, len(toks)
    while i < n:
        w = toks[i]
        if w in _PUNCT:
            out.append(Chunk("PUNCT", (w,), start=i))
            i += 1
            continue
        best: tuple[int, int, Chunk] | None = None  # (length, priority, chunk)

        def offer(length: int, prio: int, ch: Chunk) -> None:
            nonlocal best
            if best is None or (length, prio) > (best[0], best[1]):
                best = (length, prio, ch)

        for ln in range(min(MAX_VIEW_LEN, n - i), 0, -1):
            span = tuple(toks[i:i + ln])
            if span in VIEW_PHRASES:
                offer(ln, 3, Chunk("VIEW", span, VIEW_PHRASES[span], i))
                break
        for ln in range(min(MAX_RELATION_LEN, n - i), 0, -1):
            span = tuple(toks[i:i + ln])
            if span in RELATION_PHRASES:
                offer(ln, 2, Chunk("REL", span, RELATION_PHRASES[span], i))
                break
        for ln in range(min(4, n - i), 0, -1):
            span = tuple(toks[i:i + ln])
            if span in lx.NAV_VERBS:
                offer(ln, 1, Chunk("NAV", span, lx.NAV_VERBS[span], i))
                break
        for ln in range(min(lx.MAX_SUP_LEN, n - i), 1, -1):
            span = tuple(toks[i:i + ln])
            if span in lx.SUPERLATIVE_PHRASES:
                offer(ln, 5, Chunk("SUP", span, lx.SUPERLATIVE_PHRASES[span], i))
                break
        for ln in range(min(MAX_NOUN_LEN, n - i), 0, -1):
            span = tuple(toks[i:i + ln])
            if any(t in _PUNCT for t in span):
                continue
            if ln == 1 and w == "light" and i + 1 < n and (lx.is_attribute_word(toks[i + 1])
                                                          or toks[i + 1] in {"colored", "coloured"}):
                break
            p = index.is_noun(span)
            if p is not None:
                offer(ln, 4, Chunk("NOUN", span, p, i))
                break
        if best is not None:
            ch = best[2]
            out.append(ch)
            i += len(ch.toks)
            continue
        m = lx.ORDINAL_SUFFIX_RE.match(w)
        if w in lx.SUPERLATIVES:
            out.append(Chunk("SUP", (w,), lx.SUPERLATIVES[w], i))
        elif w in lx.ORDINALS and w != "next":
            out.append(Chunk("ORD", (w,), lx.ORDINALS[w], i))
        elif m:
            out.append(Chunk("ORD", (w,), int(m.group(1)), i))
        elif w == "without":
            out.append(Chunk("NEG", (w,), None, i))
            out.append(Chunk("REL", (w,), "with", i))
        elif w in lx.NEGATIONS:
            out.append(Chunk("NEG", (w,), None, i))
        elif w in lx.NUMBER_WORDS:
            out.append(Chunk("NUM", (w,), lx.NUMBER_WORDS[w], i))
        elif w.isascii() and w.isdigit() and len(w) < 3:
            out.append(Chunk("NUM", (w,), int(w), i))
        elif w in _THEN:
            out.append(Chunk("THEN", (w,), None, i))
        elif w in _AND:
            out.append(Chunk("AND", (w,), None, i))
        elif w in lx.ANAPHORA and w not in {"that", "this", "these", "those"} or w in lx.PRONOUN_HEADS:
            out.append(Chunk("PRON", (w,), None, i))
        elif w in lx.DETERMINERS:
            out.append(Chunk("DET", (w,), None, i))
        elif lx.is_attribute_word(w):
            out.append(Chunk("ATTR", (w,), w, i))
        elif w in lx.STATE_WORDS:
            out.append(Chunk("ATTR", (w,), w, i))
        elif w in lx.FILLER or w in VIEW_OPENERS:
            out.append(Chunk("FILL", (w,), None, i))
        else:
            out.append(Chunk("UNK", (w,), None, i))
        i += 1
    return out


# ------------------------------------------------------------------ parsing
PART_WORDS = {"headboard", "foot", "foot board", "footboard", "head", "side", "end", "edge", "top", "bottom", "front",
              "back", "part", "half", "arm", "leg", "seat", "surface", "face", "corner", "base", "rest", "backrest"}
_POSITION_ADJ: dict[str, tuple[str, int | str]] = {
    "top": ("bottom", -1), "bottom": ("bottom", 0), "left": ("left", 0), "right": ("left", -1),
    "middle": ("left", "middle"), "center": ("left", "middle"), "centre": ("left", "middle"),
    "front": ("front", 0), "back": ("front", -1), "far": ("front", -1),
}
_POSITION_KIND = {"top": "top", "bottom": "bottom", "left": "left", "right": "right", "middle": "middle",
                  "center": "middle", "centre": "middle", "front": "front", "back": "behind"}
_SELECT_CUES = {"choose", "select", "pick", "find", "correct", "want", "answer", "target", "locate", "identify"}
_NP_START = {"DET", "ATTR", "NOUN", "PRON", "NUM", "SUP", "ORD"}
_BETWEEN_KINDS = {"between", "middle"}


class _Parser:
    def __init__(self, chunks: list[Chunk], index: NounIndex):
        self.c = chunks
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
        self.mentions: list[Mention] = []  # noun phrases read so far (for pronoun antecedents)
        self._anchor_before: Mention | None = None

    # -------------------------------------------------------------- helpers
    def peek(self, k: int = 0) -> Chunk | None:
        j = self.i + k
        return self.c[j] if 0 <= j < len(self.c) else None

    def mark(self, j: int) -> None:
        self.used.add(j)

    def clause_start(self) -> bool:
        j = self.i - 1
        while j >= 0 and (self.c[j].kind == "FILL" and self.c[j].toks[0] not in VIEW_OPENERS
                          or self.c[j].toks[0] in {"your", "you", "i", "we"}):
            j -= 1
        if j < 0:
            return True
        prev = self.c[j]
        if prev.kind in {"PUNCT", "THEN", "VIEW"}:
            return True
        if prev.kind == "FILL" and prev.toks[0] in VIEW_OPENERS:
            return True
        if prev.kind == "AND" and self.p.views:
            return True
        # directly after the object of a viewpoint clause: "standing at the door looking at the windows"
        return self.view_obj is not None and self.last_anchor is self.view_obj and j == self.last_anchor_end - 1

    def parse_np(self, allow_bare: bool = False) -> Mention | None:
        """[DET|NUM|ATTR|SUP|ORD]* (NOUN|PRON|UNK)?  — returns None when no noun phrase starts here."""
        m = self._parse_np(allow_bare)
        if m is not None:
            if m.pronoun and not m.head:
                # "it", "them": the most recent noun phrase that is not the target
                for prev in reversed(self.mentions):
                    if prev.head and not prev.unknown and prev is not self.p.target:
                        m.antecedent = prev
                        break
            else:
                self.mentions.append(m)
        return m

    def _parse_np(self, allow_bare: bool = False) -> Mention | None:
        start = self.i
        m = Mention(start=start)
        j = self.i
        seen_any = False
        while j < len(self.c):
            ch = self.c[j]
            if ch.kind == "DET":
                if ch.toks[0] in {"these", "those", "both", "all"}:
                    m.plural = True
                j += 1
            elif ch.kind == "NUM":
                m.number = int(ch.value)  # type: ignore[arg-type]
                m.plural = m.number > 1
                j += 1
            elif ch.kind == "ATTR":
                m.attrs.append(str(ch.value))
                j += 1
                seen_any = True
            elif ch.kind == "SUP":
                m.sup = ch.value  # type: ignore[assignment]
                j += 1
                seen_any = True
            elif ch.kind == "REL" and len(ch.toks) == 1 and ch.toks[0] in _POSITION_ADJ and j > start \
                    and self.c[j - 1].kind in {"DET", "ATTR", "NUM", "ORD"} and self._noun_follows(j + 1):
                # "the top box", "the left window", "the middle chair": a position read as an ordering;
                # a second one ("the upper left cabinet") is an anchorless relation
                if m.sup is None:
                    m.sup = _POSITION_ADJ[ch.toks[0]]
                elif ch.toks[0] in _POSITION_KIND:
                    m.mods.append(Mod(kind=_POSITION_KIND[ch.toks[0]], words=[ch.toks[0]], pos=-1))
                j += 1
                seen_any = True
            elif ch.kind == "PRON" and ch.toks[0] == "one" and self._noun_follows(j + 1):
                m.number = 1  # "on one wall"
                j += 1
            elif ch.kind == "ORD":
                m.ordinal = int(ch.value)  # type: ignore[arg-type]
                j += 1
                seen_any = True
            elif ch.kind == "FILL" and ch.toks[0] in {"of"} and j > start and self.c[j - 1].kind in {"DET", "NUM"} \
                    and (self.c[j - 1].toks[0] in {"both", "all", "each"} or self.c[j - 1].kind == "NUM"):
                j += 1  # "both of the tables"
            else:
                break
        if j < len(self.c):
            ch = self.c[j]
            if ch.kind == "NOUN":
                m.head = str(ch.value)
                raw_last = ch.toks[-1]
                if raw_last.endswith("s") and not raw_last.endswith("ss") and m.head.split()[-1] != raw_last:
                    m.plural = True
                m.words = list(ch.toks)
                for k in range(start, j + 1):
                    self.mark(k)
                self.i = j + 1
                # a compound noun split by the chunker: "the desk chair" -> take the last noun
                while self.i < len(self.c) and self.c[self.i].kind == "NOUN":
                    m.alt_heads.insert(0, m.head)
                    m.head = str(self.c[self.i].value)
                    m.words += list(self.c[self.i].toks)
                    self.mark(self.i)
                    self.i += 1
                return m
            if ch.kind == "PRON":
                m.pronoun = True
                m.plural = m.plural or ch.toks[0] in {"them", "ones", "these", "those", "their"}
                for k in range(start, j + 1):
                    self.mark(k)
                self.i = j + 1
                return m
            if ch.kind == "UNK" and (j > start or allow_bare):
                # unknown noun: a run of unknown words
                k = j
                words = []
                last_noun = None
                while k < len(self.c) and self.c[k].kind in {"UNK", "NOUN"}:
                    words.extend(self.c[k].toks)
                    if self.c[k].kind == "NOUN":
                        last_noun = str(self.c[k].value)
                    k += 1
                m.words = words
                if last_noun is not None:
                    m.head = last_noun  # "the double monitors": unknown modifiers (listed as ignored), known head
                    for q in range(start, k):
                        if self.c[q].kind != "UNK":
                            self.mark(q)
                else:
                    m.head = L.normalize(" ".join(words))
                    m.unknown = True
                    for q in range(start, j):
                        self.mark(q)
                self.i = k
                return m
        if seen_any and j > start:
            # "the largest", "the second": a noun phrase without a noun
            m.pronoun = True
            for k in range(start, j):
                self.mark(k)
            self.i = j
            return m
        return None

    def _door_follows(self) -> bool:
        """"as you walk in the door": the next noun is a door / entrance word."""
        j = self.i
        while j < len(self.c) and self.c[j].kind in {"DET", "ATTR", "UNK"}:
            j += 1
        return j < len(self.c) and self.c[j].kind == "NOUN" and str(self.c[j].value).split()[-1] in {
            "door", "doorway", "entrance", "entry", "doorframe", "door frame", "exit", "gate"}

    def _view_follows(self) -> bool:
        j = self.i + 1
        while j < len(self.c) and self.c[j].kind in {"FILL", "PUNCT"} and self.c[j].toks[0] not in {".", ";"}:
            j += 1
        return j < len(self.c) and self.c[j].kind == "VIEW"

    def _noun_follows(self, j: int) -> bool:
        while j < len(self.c) and self.c[j].kind == "ATTR":
            j += 1
        return j < len(self.c) and self.c[j].kind == "NOUN"

    def skip_fill(self) -> None:
        while self.i < len(self.c) and self.c[self.i].kind == "FILL" and self.c[self.i].toks[0] not in VIEW_OPENERS:
            self.mark(self.i)
            self.i += 1

    # -------------------------------------------------------------- relations
    def parse_anchor(self) -> Mention | None:
        save = self.i
        while self.peek() is not None and self.peek().kind == "FILL" and self.peek().toks[0] in {  # type: ignore
                "of", "to", "the", "from", "with", "at", "in", "on", "by"}:
            self.mark(self.i)
            self.i += 1
        nxt = self.peek()
        if nxt is None or nxt.kind not in _NP_START | {"UNK"}:
            self.i = save
            return None
        j = self.i
        while j < len(self.c) and self.c[j].kind == "DET":
            j += 1
        if j < len(self.c) and self.c[j].kind == "PRON" and self.c[j].toks[0] in {"one", "ones"}:
            self.i = save
            return None  # "the middle one": not an anchor
        m = self.parse_np(allow_bare=True)
        if m is None:
            self.i = save
            return None
        # "the headboard of the bed", "the foot of the bed", "the side of the desk": the object named after "of"
        nxt = self.peek()
        if (m.unknown or (m.head or "") in PART_WORDS) and nxt is not None and nxt.kind == "FILL" \
                and nxt.toks[0] == "of":
            save2 = self.i
            self.mark(self.i)
            self.i += 1
            m2 = self.parse_np(allow_bare=True)
            if m2 is not None and m2.head and not m2.unknown:
                m2.attrs = m.attrs + m2.attrs
                return m2
            self.i = save2
        return m

    def parse_rel(self, ordinal: int | None = None) -> None:
        ch = self.c[self.i]
        kind = str(ch.value)
        rel_idx = self.i
        self.mark(self.i)
        prev_is_anchor = self.last_anchor is not None and self.last_anchor_end == self.i
        self.i += 1
        mod = Mod(kind=kind, neg=self.neg, ordinal=ordinal, words=list(ch.toks), pos=self.pos)
        self.pos += 1
        self.neg = False
        anchors: list[Mention] = []
        a = None if kind in NO_ANCHOR_KINDS else self.parse_anchor()
        if a is not None and (a.head is not None or a.pronoun):
            anchors.append(a)
            if kind in _BETWEEN_KINDS:
                # "between A and B", "between A, B"
                nxt = self.peek()
                if nxt is not None and nxt.kind in {"AND", "PUNCT"} and nxt.toks[0] in {"and", ",", "&"}:
                    save = self.i
                    self.i += 1
                    b = self.parse_anchor()
                    if b is not None and b.head is not None:
                        self.mark(save)
                        anchors.append(b)
                    else:
                        self.i = save
            elif kind in {"near", "closest", "farthest", "with", "on", "above", "below"}:
                # "near the desk and the window": more anchors of the same relation
                while True:
                    nxt = self.peek()
                    nxt2 = self.peek(1)
                    if nxt is None or nxt.kind != "AND" or nxt2 is None or nxt2.kind not in {"DET", "NOUN", "ATTR"}:
                        break
                    save = self.i
                    self.i += 1
                    b = self.parse_anchor()
                    if b is None or b.head is None or b.unknown:
                        self.i = save
                        break
                    self.mark(save)
                    anchors.append(b)
            if kind in {"with", "contains"}:
                # "with a lamp on top of it" -> the lamp is on the target
                for tail in SUPPORT_TAILS:
                    ln = len(tail)
                    flat: list[str] = []
                    k = self.i
                    while k < len(self.c) and len(flat) < ln:
                        flat.extend(self.c[k].toks)
                        k += 1
                    if tuple(flat[:ln]) == tail and len(flat) == ln:
                        for q in range(self.i, k):
                            self.mark(q)
                        self.i = k
                        mod.kind = "has_on"
                        break
        elif kind in {"with", "contains"}:
            self.i = rel_idx + 1
            return  # a bare "with": nothing to use
        mod.anchors = anchors
        if kind == "between" and len(anchors) == 1 and not anchors[0].plural:
            mod.kind = "near"  # "in the middle of the table" -> near it (on it, roughly)
        if kind == "middle" and len(anchors) == 1 and not anchors[0].plural:
            mod.kind = "middle_of"
        for an in anchors:
            self.last_anchor = an
        self.last_anchor_end = self.i if anchors else self.last_anchor_end
        self.attach(mod, prev_is_anchor)

    def attach(self, mod: Mod, prev_is_anchor: bool) -> None:
        t = self.p.target
        if t is None:
            self.pending.append(mod)
            return
        host = t
        if prev_is_anchor and mod.anchors:
            # the anchor right before this relation; nest when its class is ambiguous in the scene
            prev = self._anchor_before
            if prev is not None and prev.head and prev is not t and prev.view_index is None:
                cnt = self._class_count(prev.head)
                if cnt > 1:
                    host = prev
        host.mods.append(mod)

    def _class_count(self, head: str) -> int:
        r = self.index.resolve(head)
        return 0 if r is None else r.n

    # -------------------------------------------------------------- main loop
    def run(self) -> Parse:
        while self.i < len(self.c):
            ch = self.c[self.i]
            k = ch.kind
            if k == "VIEW":
                role = str(ch.value)
                if role == "center" and ch.toks[0] in {"in", "at"} and not self._view_follows():
                    # "the chair in the middle of the room" (a location, not where the observer stands)
                    self.mark(self.i)
                    self.i += 1
                    self.attach(Mod(kind="middle", words=list(ch.toks), pos=self.pos), False)
                    self.pos += 1
                    continue
                if role in CLAUSE_ONLY_ROLES and ch.toks[0] not in VIEW_OPENERS and not self.clause_start():
                    if role == "facing" or ch.toks[0] == "looking":
                        ch.kind, ch.value = "REL", ("facing" if role == "facing" else "near")
                        continue
                    # "the lamp sitting on the desk", "the chair standing next to the bed": the relation part
                    for q in range(len(ch.toks)):
                        if ch.toks[q:] in RELATION_PHRASES:
                            ch.kind, ch.value = "REL", RELATION_PHRASES[ch.toks[q:]]
                            break
                    if ch.kind == "REL":
                        continue
                    self.mark(self.i)
                    self.i += 1
                    continue
                self.parse_view(role)
            elif k == "REL" and self._adjectival_superlative():
                pass
            elif k == "REL":
                self._anchor_before = self.last_anchor if self.last_anchor_end == self.i else None
                self.parse_rel()
            elif k == "NEG":
                self.mark(self.i)
                self.i += 1
                self.neg = True
                self.skip_fill()
                nxt = self.peek()
                if nxt is not None and nxt.kind in {"DET", "NOUN", "ATTR"} and self.p.target is not None:
                    save = self.i
                    m = self.parse_np()
                    if m is not None and m.head and m.head != self.p.target.head:
                        # "on the windowsill, not the table": the previous relation, negated
                        prev_mods = self.p.target.mods
                        kind = prev_mods[-1].kind if prev_mods else "near"
                        self.p.target.mods.append(Mod(kind=kind, anchors=[m], neg=True, pos=self.pos))
                        self.pos += 1
                        self.neg = False
                    elif m is not None and (m.head == self.p.target.head or (m.pronoun and not m.head)) \
                            and m.attrs and not self._next_is_rel():
                        self.p.target.neg_attrs.extend(m.attrs)  # "the brown door, not the white one"
                        self.neg = False
                    elif m is not None and (m.head == self.p.target.head or m.pronoun):
                        pass  # "not the chair by X" -> the negation applies to the next relation
                    else:
                        self.i = save
            elif k == "ORD" and self._ordinal_relation():
                pass
            elif k == "SUP" and self.p.target is not None and self._next_is_not_np_start():
                self.mark(self.i)
                t = self.p.target
                if t.sup is None:
                    t.sup = ch.value  # type: ignore[assignment]
                    t.sup_pos = self.pos
                    self.pos += 1
                self.i += 1
            elif k in _NP_START or (k == "UNK" and self.p.target is None and self._unk_is_noun()):
                m = self.parse_np(allow_bare=k == "UNK")
                if m is None:
                    self.i += 1
                    continue
                self.take_np(m)
            elif k == "NAV":
                self.mark(self.i)
                self.i += 1
            else:
                if k in {"FILL", "DET", "AND", "PUNCT", "THEN"}:
                    self.mark(self.i)
                self.i += 1
        return self.finish()

    def _adjectival_superlative(self) -> bool:
        """"the furthest door from the bed", "the closest chair to the window": superlative before the noun."""
        ch = self.c[self.i]
        if len(ch.toks) != 1 or ch.value not in {"closest", "farthest"}:
            return False
        j = self.i + 1
        while j < len(self.c) and self.c[j].kind == "ATTR":
            j += 1
        if j >= len(self.c) or self.c[j].kind not in {"NOUN", "PRON"}:
            return False
        nxt = self.c[j + 1] if j + 1 < len(self.c) else None
        if nxt is None or nxt.toks[0] not in {"from", "to"}:
            return False
        after = self.c[j + 2] if j + 2 < len(self.c) else None
        if len(nxt.toks) == 1 and (after is None or after.kind not in {"DET", "NOUN", "ATTR", "UNK"}):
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
        a = None
        if len(frm.toks) > 1:
            # the chunker read "from the door" as one viewpoint phrase: its noun is the anchor
            rest = tuple(t for t in frm.toks[1:] if t not in lx.DETERMINERS)
            head = self.index.is_noun(rest) if rest else None
            if head is not None:
                a = Mention(head=head, words=list(rest))
        else:
            a = self.parse_anchor()
        if a is None:
            return True
        mod = Mod(kind=kind, anchors=[a], words=[ch.toks[0], nxt.toks[0]], pos=self.pos)
        self.pos += 1
        self.last_anchor, self.last_anchor_end = a, self.i
        self.attach(mod, False)
        return True

    def _next_is_rel(self) -> bool:
        j = self.i
        while j < len(self.c) and self.c[j].kind == "FILL":
            j += 1
        return j < len(self.c) and self.c[j].kind == "REL"

    def _after_cue(self, start: int) -> bool:
        """Is the chunk at ``start`` introduced by a selection cue ("choose the", "it is the", "correct one is")?"""
        j = start - 1
        steps = 0
        while j >= 0 and steps < 4:
            ch = self.c[j]
            w = ch.toks[0]
            if ch.kind == "PUNCT":
                return False
            if w in _SELECT_CUES:
                return True
            if w == "is" and j > 0 and self.c[j - 1].toks[0] in {"it", "this", "that", "one"}:
                return True
            if ch.kind not in {"FILL", "DET", "PRON"}:
                return False
            j -= 1
            steps += 1
        return False

    def _unk_is_noun(self) -> bool:
        prev = self.c[self.i - 1] if self.i else None
        return prev is not None and prev.kind in {"DET", "ATTR"}

    def _next_is_not_np_start(self) -> bool:
        nxt = self.peek(1)
        return nxt is None or nxt.kind not in {"NOUN", "PRON", "ATTR"}

    def _ordinal_relation(self) -> bool:
        ch = self.c[self.i]
        j = self.i + 1
        while j < len(self.c) and (self.c[j].kind in {"FILL", "DET", "VIEW", "PRON"} and self.c[j].toks[0] in {
                "from", "to", "on", "of", "the", "one", "in", "at", "your", "my", "counting", "starting"}
                or self.c[j].toks in {("along",), ("over",), ("in",)}):
            j += 1
        if j < len(self.c) and self.c[j].kind == "REL":
            for q in range(self.i, j):
                self.mark(q)
            self.i = j
            self._anchor_before = None
            self.parse_rel(ordinal=int(ch.value))  # type: ignore[arg-type]
            return True
        if j < len(self.c) and self.c[j].kind == "PRON" and self.p.target is not None:
            self.p.target.ordinal = int(ch.value)  # type: ignore[arg-type]
            for q in range(self.i, j + 1):
                self.mark(q)
            self.i = j + 1
            return True
        return False

    def parse_view(self, role: str) -> None:
        self.mark(self.i)
        self.i += 1
        v = View(role)
        if role in {"facing", "standing_at", "back_to", "front_of"}:
            obj = self.parse_anchor()
            if obj is not None and (obj.head or obj.pronoun):
                obj.view_index = len(self.p.views)
                v.obj = obj
                self.view_obj = obj
                self.last_anchor = obj
                self.last_anchor_end = self.i
                # "facing the cabinets from the side you sit on them"
                nxt = self.peek()
                if nxt is not None and nxt.kind == "VIEW" and nxt.value == "sit_side":
                    self.mark(self.i)
                    self.i += 1
                    v.role = "front_of"
            elif role == "standing_at" and obj is None:
                return  # "from the left" etc.: not a viewpoint
        elif role == "enter":
            # "as you enter through the white door"
            nxt = self.peek()
            if nxt is not None and (nxt.kind in {"FILL", "REL", "UNK"} and nxt.toks[0] in {"through", "by", "from", "at",
                                                                                    "via", "into", "in"}
                                    or nxt.kind == "DET" and self._door_follows()):
                save = self.i
                if nxt.kind != "DET":
                    self.mark(self.i)
                    self.i += 1
                obj = self.parse_anchor()
                if obj is not None and obj.head:
                    v.role, v.obj = "standing_at", obj
                    obj.view_index = len(self.p.views)
                else:
                    self.i = save
        elif role == "sit_side":
            v.role = "front_of"
            v.obj = self.view_obj
        self.p.views.append(v)

    def take_np(self, m: Mention) -> None:
        if m.head and m.head.split()[-1] in lx.ROOM_WORDS and not self.index.resolve(m.head):
            return  # "the room", "the kitchen area": not an object
        t = self.p.target
        if t is None:
            if m.pronoun and not m.head:
                # "the one ...", "it is the chair": wait for a noun; keep its modifiers
                prev = self._pron
                if prev is None:
                    self._pron = m
                else:
                    prev.attrs += [a for a in m.attrs if a not in prev.attrs]
                    prev.sup = prev.sup or m.sup
                    prev.ordinal = prev.ordinal or m.ordinal
                return
            self.p.target = m
            pron = self._pron
            if pron is not None:
                m.attrs = pron.attrs + m.attrs
                m.sup = m.sup or pron.sup
                m.ordinal = m.ordinal or pron.ordinal
            for mod in self.pending:
                m.mods.append(mod)
            self.pending = []
            return
        if m.head is None or m.head == t.head or (m.pronoun and not m.head):
            # predicative or appositive mention of the target: "it is a white chair", "the one on the left"
            for a in m.attrs:
                if a not in t.attrs:
                    t.attrs.append(a)
            t.sup = t.sup or m.sup
            t.ordinal = t.ordinal or m.ordinal
            if m.number and not t.number:
                t.number = m.number
            return
        # a loose noun phrase that is neither target nor anchor. After a selection cue in a later clause
        # ("There is a bookshelf between two doors. It is the door on the left") it is the real target.
        if not m.unknown and self._after_cue(m.start) and self.p.target is not None and m.start > self.p.target.start:
            self.p.ignored.extend(self.p.target.words)
            self.p.target = m
            self.p.notes.append(f"target switched to {m.head!r} after a selection cue")
            return
        self.p.ignored.extend(m.words)

    def finish(self) -> Parse:
        p = self.p
        if p.target is None:
            pron = self._pron
            # no non-anchor noun: fall back to the first anchor's class ("the one closest to the door" has no
            # class; the engine reports what it did)
            # no non-anchor noun ("facing the radiators, the correct one is on the right", "on the wall with two
            # pictures, it is the one on the right"): a plural mention names the group the target is in; else
            # the first anchor's class
            anchors = [a for mod in self.pending for a in mod.anchors]
            views = [v.obj for v in p.views if v.obj is not None]
            def ok(a: Mention) -> bool:
                return bool(a.head) and not a.unknown and a.head not in {"wall", "floor", "ceiling"} \
                    and a.head.split()[-1] not in lx.ROOM_WORDS
            cand = None
            if pron is not None:
                for a in views + anchors:
                    if ok(a) and (a.plural or a.number):
                        cand = a
                        break
            if cand is None:
                # without "the one": "look at the picture above the seat" -> what one looks at
                for a in (anchors + views if pron is not None else views + anchors):
                    if ok(a):
                        cand = a
                        break
            if cand is not None:
                t = Mention(head=cand.head, words=list(cand.words), attrs=list(cand.attrs), sup=cand.sup,
                            ordinal=cand.ordinal, mods=list(cand.mods), plural=cand.plural)
                if pron is not None:
                    t.attrs = t.attrs + [a for a in pron.attrs if a not in t.attrs]
                    t.sup = pron.sup or t.sup
                    t.ordinal = pron.ordinal or t.ordinal
                t.mods += [m for m in self.pending if cand not in m.anchors]
                p.target = t
                p.notes.append(f"no target noun; guessed {cand.head!r} from the anchors")
                self.pending = []
        for j, ch in enumerate(self.c):
            if j not in self.used and ch.kind in {"UNK", "ATTR", "NOUN", "SUP", "ORD", "NUM"}:
                p.ignored.extend(ch.toks)
        return p


def parse_tokens(toks: list[str], index: NounIndex) -> Parse:
    chunks = chunk(toks, index)
    return parse_chunks(chunks, index)


def parse_chunks(chunks: list[Chunk], index: NounIndex) -> Parse:
    # navigation: split into commands at navigation verbs / "then"
    if any(c.kind == "NAV" for c in chunks) and _starts_with_nav(chunks):
        return _parse_navigation(chunks, index)
    return _Parser(chunks, index).run()


def _starts_with_nav(chunks: list[Chunk]) -> bool:
    for c in chunks:
        if c.kind in {"FILL", "PUNCT"} and c.toks[0] in {"please", "now", "first", "can", "you", ",", "could",
                                                          "would", "robot", "i", "want", "need", "to"}:
            continue
        return c.kind == "NAV"
    return False


def _parse_navigation(chunks: list[Chunk], index: NounIndex) -> Parse:
    segments: list[list[Chunk]] = [[]]
    for c in chunks:
        if c.kind in {"NAV", "THEN"} or (c.kind == "PUNCT" and c.toks[0] in {";", "."}):
            if segments[-1]:
                segments.append([])
            if c.kind == "NAV" and c.toks[-1] == "between":
                segments[-1].append(Chunk("REL", ("between",), "between", c.start))
            continue
        segments[-1].append(c)
    top = Parse()
    for seg in segments:
        # drop trailing "and" / "," linking the commands
        while seg and seg[-1].kind in {"AND", "PUNCT"}:
            seg = seg[:-1]
        while seg and seg[0].kind in {"AND", "PUNCT", "FILL"} and seg[0].toks[0] in {"and", ",", "to", "the",
                                                                                      "over", "near", "next"}:
            seg = seg[1:]
        if not seg:
            continue
        if seg[0].kind == "REL" and seg[0].value in _BETWEEN_KINDS:
            sub = _Parser(seg, index)
            sub.parse_rel()
            mods = sub.pending
            if mods and len(mods[0].anchors) == 2:
                cmd = Parse(nav_between=(mods[0].anchors[0], mods[0].anchors[1]))
                top.nav.append(cmd)
                continue
            if mods and len(mods[0].anchors) == 1 and mods[0].anchors[0].plural:
                a = mods[0].anchors[0]
                cmd = Parse(nav_between=(a, a))
                top.nav.append(cmd)
                continue
        if seg[0].kind == "REL" and seg[0].value in {"near", "closest"}:
            seg = seg[1:]  # "go next to the table"
        cmd = _Parser(seg, index).run()
        if cmd.target is not None:
            top.nav.append(cmd)
        top.ignored.extend(cmd.ignored)
    return top
