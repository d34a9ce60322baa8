"""Indirect requests: "I want to make some toast", "where do the groceries go?", "my plant looks dry".

A request that names a need rather than an object is resolved to the object class that serves the
need and is present in the scene:

1. **Frame**: the request must read as a need — first person ("I want / need / have to / 'd like",
   "I'm thirsty", "my hands are dirty"), a where-question ("where do / can I …"), "somewhere /
   something to …", "it is too dark in here", "time to …". A plain description ("the chair by the
   window") is never read as a need.
2. **Cues**: the curated table ``sort3d/data/intents.json`` lists, for about eighty needs, cue
   phrases (every word of one cue must occur in the request, in any order and inflection) and the
   classes that serve the need, best first. The longest matching cue wins.
3. **Embedding fallback** (optional): for a framed request that no cue matches, the bundled
   sentence-embedding model compares it with every need's description and cues; a close enough one
   is taken (``embedder=`` argument, see ``language/embedding.py``).

The result, ``IntentMatch``, names the phrase that carried the need, the need, the serving classes
present in the scene (best first) and absent, the reason, and ``rest``: the request's remaining
relational part ("near the window" in "somewhere to work near the window"), so the caller can
ground "the desk near the window" with the ordinary compiler.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

from ..scene.labels import normalize

__all__ = ["IntentMatch", "Need", "is_need_frame", "load_needs", "resolve_intent"]

Embedder = Callable[[list[str]], np.ndarray]

#: cosine similarity a framed request needs with a need's text for the embedding fallback
EMBED_MIN_SIM = 0.45

_FRAME_RES = [re.compile(p) for p in (
    r"\b(i|we)\s*(?:'d|'m|'ve|would|wanna|want|need|needs|have|has|got|gotta|must|should|am|feel|could|"
    r"are|can't|cannot|cant|wish|like|love|plan|intend|'ll|will|just|really|desperately)\b",
    r"\bi'?m\b",
    r"^\s*(?:where|how|what)\b.*\b(?:i|we|you|go|goes|belong|belongs|put|keep|find)\b",
    r"\bmy\b",
    r"\b(?:somewhere|something|someplace|some place|anywhere|a place|a spot|place)\s+(?:to|for|i can|where)\b",
    r"\b(?:it'?s|it is|this room is|the room is|too)\s+(?:too\s+)?(?:hot|cold|stuffy|warm|chilly)\b",
    # light levels are needs when intensified or about the room ("too dark in here"); a bare "it is dark"
    # describes an object's colour ("this basket is by the back wall. it is dark.")
    r"\b(?:too|so|very|really)\s+(?:dark|bright|dim)\b",
    r"\b(?:dark|bright|dim)\s+in\s+(?:here|this room|the room)\b",
    r"\b(?:this room|the room|it in here|in here)\s+(?:is|'s|gets|looks)\s+(?:dark|bright|dim)\b",
    r"\b(?:help me|let me|let's|lets|time to|time for|can you help|is there)\b",
    r"^\s*(?:need|want|gotta|going to)\b",
    r"^\s*i\s+[a-z]+",  # "I smell smoke", "I spilled my coffee"
    r"^\s*(?:where|what|which|did|do|does|is there|are there|can|could|how|should|would)\b",  # questions
    r"^\s*(?:turn|switch)\b",  # "turn the lights off"
    r"\b(?:is|are|looks?|seems?|feels?|got|gets|went)\s+(?:so\s+|too\s+|very\s+|all\s+|really\s+)?"
    r"(?:clogged|blocked|broken|dirty|wet|dry|dusty|cold|hot|stuffy|sticky|wrinkled|empty|full|low|dead|"
    r"overflowing|freezing|messy|damp|dripping|tired|hungry|thirsty|sweaty|smelly|boiling)\b",
    r"\bthere(?:'s| is| are)\b.*\b(?:everywhere|all over|fire|smoke|spill|leak)\b",
    r"\b(?:it'?s|it is)\s+(?:so\s+|too\s+|very\s+|really\s+)?(?:freezing|boiling|hot|cold|stuffy|late)\b",
)]

_LOCATING_RE = re.compile(
    r"\b(?:it|they)(?:'s| is| are)\s+(?:placed\s+|located\s+|situated\s+|sitting\s+|right\s+|just\s+)?"
    r"(?:to the (?:left|right)|on the (?:left|right)|next to|in front of|behind|between|beside|under|above|below|"
    r"near|against|across from|opposite|by the)\b")
_FIRST_PERSON_RE = re.compile(r"\b(?:i|we|my|our|me|us)\b|\bi'")

#: words that start the relational part kept for the compiler ("somewhere to work near the window")
_RELATION_START = re.compile(
    r"\b(?:near|nearest|next to|close to|closest to|by the|beside|besides|between|on the|under|below|above|"
    r"behind|in front of|left of|right of|on the left|on the right|across from|opposite|facing|in the corner|"
    r"in the middle|that is|which is|furthest|farthest)\b"
)

_WORD_RE = re.compile(r"[a-z]+(?:'[a-z]+)?")


def _stem(word: str) -> str:
    w = word.lower().replace("'", "")
    for suf in ("ing", "ed", "es", "s"):
        if w.endswith(suf) and len(w) - len(suf) >= 3:
            w = w[: -len(suf)]
            break
    if len(w) > 3 and w[-1] == w[-2] and w[-1] not in "aeiouls":  # "chopp(ed)" -> "chop"
        w = w[:-1]
    if w.endswith("e") and len(w) > 3:
        w = w[:-1]
    if w.endswith("y") and len(w) > 3:
        w = w[:-1] + "i"
    return w


def _stems(text: str) -> list[str]:
    return [_stem(w) for w in _WORD_RE.findall(text.lower())]


@dataclass(frozen=True)
class Need:
    """One row of the table: a need, its cue phrases, and the classes that serve it (best first)."""

    need: str
    cues: tuple[str, ...]
    serve: tuple[str, ...]
    why: str
    cue_stems: tuple[tuple[str, ...], ...] = field(repr=False, default=())


@dataclass(frozen=True)
class IntentMatch:
    """A request resolved to a need. ``present`` are the serving classes found in the scene (scene
    labels, best first) and ``absent`` those that would serve but are not there."""

    phrase: str
    need: str
    why: str
    present: tuple[str, ...]
    absent: tuple[str, ...]
    rest: str
    method: str  # "cue" | "embedding"
    score: float
    cue: str = ""

    @property
    def object_class(self) -> str | None:
        return self.present[0] if self.present else None

    def referring_expression(self) -> str | None:
        """The request as an ordinary referring expression for the compiler: "the desk near the
        window" for "somewhere to work near the window"; "the table next to the bed" for "I want to
        put my drink on the table next to the bed" (the class is named in the relational part)."""
        cls = self.object_class
        if cls is None:
            return None
        if self.rest:
            norm_rest = " " + " ".join(normalize(w) for w in self.rest.split()) + " "
            if f" {normalize(cls)} " in norm_rest or f" {normalize(cls)} " in f" {normalize(self.rest)} ":
                words = self.rest.split()
                head = normalize(cls).split()[0]
                for i, w in enumerate(words):
                    if normalize(w) == head:
                        start = i - 1 if i > 0 and words[i - 1].lower() in ("the", "a", "an", "that", "this") else i
                        return " ".join(["the", *words[start + (1 if start < i else 0):]])
            return f"the {cls} {self.rest}"
        return f"the {cls}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "phrase": self.phrase,
            "need": self.need,
            "object_class": self.object_class,
            "why": self.why,
            "serving_classes_present": list(self.present),
            "would_serve": list(self.absent[:4]),
            "method": self.method,
            "score": round(float(self.score), 3),
            **({"cue": self.cue} if self.cue else {}),
        }


@lru_cache(maxsize=1)
def load_needs() -> tuple[Need, ...]:
    """The curated table (validated once)."""
    text = resources.files("sort3d").joinpath("data/intents.json").read_text(encoding="utf-8")
    data = json.loads(text)
    out = []
    for k, row in enumerate(data["needs"]):
        for f in ("need", "cues", "serve", "why"):
            if f not in row:
                raise ValueError(f"intents.json: needs[{k}] lacks '{f}'")
        cues = tuple(str(c) for c in row["cues"])
        out.append(Need(
            need=str(row["need"]), cues=cues, serve=tuple(str(s) for s in row["serve"]), why=str(row["why"]),
            cue_stems=tuple(tuple(_stems(c)) for c in cues),
        ))
    return tuple(out)


def is_need_frame(utterance: str) -> bool:
    """Does the request read as a need (first person, a where-question, "somewhere to …")? A description
    that locates its object ("… it is to the left of the trash can") is a referring expression, unless it
    speaks in the first person."""
    t = " " + utterance.lower().replace("’", "'") + " "
    if not any(r.search(t) for r in _FRAME_RES):
        return False
    return not (_LOCATING_RE.search(t) and not _FIRST_PERSON_RE.search(t))


def _present_classes(need: Need, labels: Sequence[str]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(scene labels serving the need, best first; serving classes absent from the scene)."""
    norm_scene: dict[str, str] = {}
    for lab in labels:
        norm_scene.setdefault(normalize(lab), lab)
    present: list[str] = []
    absent: list[str] = []
    for cls in need.serve:
        found = norm_scene.get(normalize(cls))
        if found is not None:
            if found not in present:
                present.append(found)
        else:
            absent.append(cls)
    return tuple(present), tuple(absent)


def _cue_match(stems: list[str]) -> tuple[Need, str, int] | None:
    have = set(stems)
    best: tuple[Need, str, int] | None = None
    for need in load_needs():
        for cue, cs in zip(need.cues, need.cue_stems, strict=True):
            if cs and all(c in have for c in cs):
                if best is None or len(cs) > best[2]:
                    best = (need, cue, len(cs))
    return best


def _rest(utterance: str) -> str:
    """The relational tail of a request ("near the window"), or ""."""
    m = _RELATION_START.search(utterance.lower())
    return utterance[m.start():].strip(" .?!") if m else ""


def _need_texts() -> tuple[list[str], list[int]]:
    texts, owner = [], []
    for k, need in enumerate(load_needs()):
        for t in (need.need, *need.cues):
            texts.append(f"I want to {t}" if len(t.split()) <= 3 else t)
            owner.append(k)
    return texts, owner


def resolve_intent(
    utterance: str,
    labels: Sequence[str],
    *,
    embedder: Embedder | None = None,
    require_frame: bool = True,
) -> IntentMatch | None:
    """Resolve a need-style request against the scene's labels; None when it is not one.

    A request whose words name a serving class present in the scene ("I want to sit on the sofa")
    keeps that class first. ``require_frame=False`` also reads bare need phrases ("make toast").
    """
    if not isinstance(utterance, str) or not utterance.strip():
        return None
    if require_frame and not is_need_frame(utterance):
        return None
    stems = _stems(utterance)
    hit = _cue_match(stems)
    method, score, cue = "cue", 1.0, ""
    need: Need | None = None
    if hit is not None:
        need, cue, n = hit
        score = float(n)
    elif embedder is not None:
        texts, owner = _need_texts()
        vecs = embedder([utterance, *texts])
        q, m = vecs[0], vecs[1:]
        sims = m @ q / (np.linalg.norm(m, axis=1) * np.linalg.norm(q) + 1e-12)
        k = int(np.argmax(sims))
        if float(sims[k]) >= EMBED_MIN_SIM:
            need, method, score, cue = load_needs()[owner[k]], "embedding", float(sims[k]), texts[k]
    if need is None:
        return None
    present, absent = _present_classes(need, labels)
    # a serving class the request names itself goes first ("somewhere to sit, the sofa")
    toks = _WORD_RE.findall(utterance.lower())
    said = f" {normalize(utterance)} "
    said_tokens = " " + " ".join(normalize(t) for t in toks) + " "
    named = [lab for lab in present if f" {normalize(lab)} " in said or f" {normalize(lab)} " in said_tokens]
    if named:
        present = tuple(named + [p for p in present if p not in named])
    rest = _rest(utterance)
    phrase = utterance[: len(utterance) - len(rest)].strip(" ,.?!") if rest else utterance.strip(" .?!")
    return IntentMatch(phrase=phrase, need=need.need, why=need.why, present=present, absent=absent, rest=rest,
                       method=method, score=score, cue=cue)
