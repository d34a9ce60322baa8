"""Stage 2: tokens -> chunks (typed phrases).

A single left-to-right longest-match pass against the phrase tables (viewpoint phrases, relation
phrases, navigation verbs, multi-word superlatives) and the scene's noun index; the longest match
wins, ties go to the higher priority (SUP > NOUN > VIEW > REL > NAV). Words matched by no table are
classified one by one (ordinal, superlative, number, negation, determiner, pronoun, attribute ...);
an unknown word one edit away from exactly one scene label word is that noun ("chiar" -> chair).
The output is a new tuple of frozen :class:`Chunk` values; the token list is not changed.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass
from enum import StrEnum

from . import lexicon as lx
from .nouns import MAX_NOUN_LEN, NounIndex
from .relations import MAX_RELATION_LEN, RELATION_PHRASES
from .tokens import PUNCT
from .view_phrases import MAX_VIEW_LEN, VIEW_OPENERS, VIEW_PHRASES


class ChunkKind(StrEnum):
    NOUN = "NOUN"  # a noun known to the scene or the lexicon; value: the normalised phrase
    REL = "REL"  # a relation phrase; value: the relation kind
    VIEW = "VIEW"  # a viewpoint phrase; value: the viewpoint role
    NAV = "NAV"  # a navigation verb; value: the verb's meaning
    SUP = "SUP"  # a superlative; value: (ordering key, index)
    ORD = "ORD"  # an ordinal; value: int (-1 = last)
    NUM = "NUM"  # a number; value: int
    ATTR = "ATTR"  # a colour / size / shape / state word; value: the word
    NEG = "NEG"
    DET = "DET"
    PRON = "PRON"
    AND = "AND"
    PUNCT = "PUNCT"
    THEN = "THEN"
    FILL = "FILL"  # understood, no content
    UNK = "UNK"


K = ChunkKind


@dataclass(frozen=True)
class Chunk:
    kind: ChunkKind
    toks: tuple[str, ...]
    value: object = None
    start: int = 0  # token index

    @property
    def word(self) -> str:
        return self.toks[0]


AND_WORDS = frozenset({"and", "or", "plus", "nor"})
THEN_WORDS = frozenset({"then", "afterwards", "finally", "lastly"})
_COPULA = frozenset({"is", "are", "was", "very", "quite", "rather"})
_DEMONSTRATIVES = frozenset({"that", "this", "these", "those"})
_EXTENT_FIRST = frozenset(p[0] for p in lx.EXTENT_PHRASES)

# (priority, table, max length) of the multi-word phrase tables; the NOUN table is the scene's index
_PRIO_VIEW, _PRIO_REL, _PRIO_NAV, _PRIO_NOUN, _PRIO_SUP = 3, 2, 1, 4, 5


def _longest(toks: Sequence[str], i: int, table: Collection[tuple[str, ...]], max_len: int, min_len: int = 1) -> int:
    """Length of the longest span starting at ``i`` that is a key of ``table`` (0 when none)."""
    for ln in range(min(max_len, len(toks) - i), min_len - 1, -1):
        if tuple(toks[i:i + ln]) in table:
            return ln
    return 0


# the phrase tables in the order their offers are compared: (table, max length, min length, priority, kind)
_TABLES: tuple[tuple[dict, int, int, int, ChunkKind], ...] = (
    (VIEW_PHRASES, MAX_VIEW_LEN, 1, _PRIO_VIEW, K.VIEW),
    (RELATION_PHRASES, MAX_RELATION_LEN, 1, _PRIO_REL, K.REL),
    (lx.NAV_VERBS, 4, 1, _PRIO_NAV, K.NAV),
    (lx.SUPERLATIVE_PHRASES, lx.MAX_SUP_LEN, 2, _PRIO_SUP, K.SUP),
)
# first word -> ((table number, longest key of that table starting with the word), ...), built on first
# use (the tables are constants)
_FIRSTS: dict[str, tuple[tuple[int, int], ...]] | None = None


def _first_words() -> dict[str, tuple[tuple[int, int], ...]]:
    global _FIRSTS
    if _FIRSTS is None:
        longest: dict[str, dict[int, int]] = {}
        for n, (table, *_rest) in enumerate(_TABLES):
            for key in table:
                if key:
                    per = longest.setdefault(key[0], {})
                    per[n] = max(per.get(n, 0), len(key))
        _FIRSTS = {w: tuple(sorted(per.items())) for w, per in longest.items()}
    return _FIRSTS


def _noun_length(toks: Sequence[str], i: int, index: NounIndex) -> tuple[int, str | None]:
    """The longest noun span at ``i`` (length, normalised phrase); (0, None) when none."""
    n = len(toks)
    if not index.may_start(toks[i]):  # no known noun begins with this word
        return 0, None
    stop = min(MAX_NOUN_LEN, n - i)
    for k in range(stop):  # spans that reach a punctuation mark are never nouns
        if toks[i + k] in PUNCT:
            stop = k
            break
    for ln in range(stop, 0, -1):
        if ln == 1 and toks[i] in {"light", "dark"} and (
                i + 1 < n and (lx.is_attribute_word(toks[i + 1]) or toks[i + 1] in {"colored", "coloured"})
                or i > 0 and toks[i - 1] in _COPULA):
            return 0, None  # "light gray", "it is light in color": a colour, not a lamp
        p = index.is_noun(tuple(toks[i:i + ln]))
        if p is not None:
            return ln, p
    return 0, None


def _phrase_at(toks: Sequence[str], i: int, index: NounIndex) -> Chunk | None:
    """The best multi-word table match at token ``i`` (longest, then priority), or None."""
    best: tuple[int, int, ChunkKind, dict | None, object] | None = None
    for n, top in _first_words().get(toks[i], ()):  # only the tables with a key starting with this word
        table, max_len, min_len, prio, kind = _TABLES[n]
        ln = _longest(toks, i, table, min(max_len, top), min_len)
        if ln and (best is None or (ln, prio) > best[:2]):
            best = (ln, prio, kind, table, None)
    ln, phrase = _noun_length(toks, i, index)
    if ln and (best is None or (ln, _PRIO_NOUN) > best[:2]):
        best = (ln, _PRIO_NOUN, K.NOUN, None, phrase)
    if best is None:
        return None
    ln, _, kind, found, value = best
    span = tuple(toks[i:i + ln])
    return Chunk(kind, span, found[span] if found is not None else value, i)


def _joined_noun(toks: Sequence[str], i: int, index: NounIndex) -> Chunk | None:
    """Two words written apart that the scene spells as one ("suit case", "book shelf", "table top")."""
    if i + 1 >= len(toks) or toks[i] in PUNCT or toks[i + 1] in PUNCT:
        return None
    joined = toks[i] + toks[i + 1]
    p = index.is_noun((joined,))
    if p is None or p not in index.scene_keys:
        return None
    return Chunk(K.NOUN, (toks[i], toks[i + 1]), p, i)


def classify_word(w: str, i: int) -> list[Chunk]:
    """Chunks for one word that no phrase table matched ("without" gives two: NEG + REL with)."""
    m = lx.ORDINAL_SUFFIX_RE.match(w)
    if w in lx.SUPERLATIVES:
        return [Chunk(K.SUP, (w,), lx.SUPERLATIVES[w], i)]
    if w in lx.ORDINALS and w != "next":
        return [Chunk(K.ORD, (w,), lx.ORDINALS[w], i)]
    if m:
        return [Chunk(K.ORD, (w,), int(m.group(1)), i)]
    if w == "without":
        return [Chunk(K.NEG, (w,), None, i), Chunk(K.REL, (w,), "with", i)]
    if w in lx.NEGATIONS:
        return [Chunk(K.NEG, (w,), None, i)]
    if w in lx.NUMBER_WORDS:
        return [Chunk(K.NUM, (w,), lx.NUMBER_WORDS[w], i)]
    if w.isascii() and w.isdigit() and len(w) < 3:
        return [Chunk(K.NUM, (w,), int(w), i)]
    if w in THEN_WORDS:
        return [Chunk(K.THEN, (w,), None, i)]
    if w in AND_WORDS:
        return [Chunk(K.AND, (w,), None, i)]
    if (w in lx.ANAPHORA and w not in _DEMONSTRATIVES) or w in lx.PRONOUN_HEADS:
        return [Chunk(K.PRON, (w,), None, i)]
    if w in lx.DETERMINERS:
        return [Chunk(K.DET, (w,), None, i)]
    if lx.is_attribute_word(w) or w in lx.STATE_WORDS:
        return [Chunk(K.ATTR, (w,), w, i)]
    if w in lx.FILLER or w in VIEW_OPENERS:
        return [Chunk(K.FILL, (w,), None, i)]
    return [Chunk(K.UNK, (w,), None, i)]


_OPEN_DEGREES = frozenset({"wide", "half", "partly", "partially", "slightly"})


def chunk(toks: Sequence[str], index: NounIndex) -> tuple[Chunk, ...]:
    """Tokens -> chunks, left to right, longest match first."""
    out: list[Chunk] = []
    i, n = 0, len(toks)
    while i < n:
        w = toks[i]
        if w in PUNCT:
            out.append(Chunk(K.PUNCT, (w,), start=i))
            i += 1
            continue
        ext = _longest(toks, i, lx.EXTENT_PHRASES, lx.MAX_EXTENT_LEN, 3) if w in _EXTENT_FIRST else 0
        if not ext and tuple(toks[i:i + 2]) in lx.POWER_PHRASES:
            ext = 2
        if ext:
            out.append(Chunk(K.FILL, tuple(toks[i:i + ext]), None, i))
            i += ext
            continue
        # a scene label written in two words ("back pack", "book shelf") before the phrase tables ("the back")
        ch = _joined_noun(toks, i, index) or _phrase_at(toks, i, index)
        if ch is not None and ch.kind == K.VIEW and ch.toks == ("looking",) and out and out[-1].kind == K.ATTR:
            ch = Chunk(K.FILL, ch.toks, None, i)  # "a grey looking couch": appearance, not a viewpoint
        elif ch is not None and ch.kind == K.VIEW and ch.toks == ("looking",) and toks[i + 1:i + 2] == ["for"]:
            ch = Chunk(K.FILL, ("looking", "for"), None, i)  # "you are looking for the desk": a selection cue
            out.append(ch)
            i += len(ch.toks)
            continue
        if ch is not None and ch.kind == K.REL and len(ch.toks) >= 2 and ch.toks[-1] in {"in", "at"}:
            # "placed in the middle of the room", "set at the center of the room": the verb's "in" opens the
            # room-middle location (read by the parser as a place), not a containment relation with no anchor
            j = i + len(ch.toks) - 1
            lv = _longest(toks, j, VIEW_PHRASES, MAX_VIEW_LEN, 2)
            if lv > 1 and VIEW_PHRASES[tuple(toks[j:j + lv])] == "center":
                out.append(Chunk(K.FILL, tuple(toks[i:j]), None, i))
                i = j
                continue
        if ch is not None:
            out.append(ch)
            i += len(ch.toks)
            continue
        if w in _OPEN_DEGREES and toks[i + 1:i + 2] == ["open"]:
            out.append(Chunk(K.ATTR, (w, "open"), "open", i))  # "wide open", "half open": how open, not a width
            i += 2
            continue
        got = classify_word(w, i)
        fixed = index.correct(w) if got[0].kind == K.UNK else None
        if fixed is not None:
            got = [Chunk(K.NOUN, (w,), fixed, i)]
        out.extend(got)
        i += 1
    return tuple(out)
