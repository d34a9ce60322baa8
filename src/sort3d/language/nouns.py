"""Noun phrases against a scene: which token spans name objects, and which scene objects they name.

``NounIndex`` (built once per scene, cached on it) knows every normalised n-gram that names a scene
label or a lexicon noun. ``resolve_noun`` turns a phrase into an explicit reference for the tools, in
order of preference: the phrase itself when ``match_label`` finds it (exact / plural / synonym /
broader word), a lexicon synonym present in the scene, then the scene label with the best token
overlap (noted as a fallback). Optionally a sentence-embedding model picks the most similar label.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scene import labels as L
from ..scene.model import Slot
from . import lexicon as lx

MAX_NOUN_LEN = 4
STRUCTURES = {"wall", "floor", "ceiling"}


@dataclass
class NounRef:
    ref: str | list[int]  # label phrase for the tools, or explicit ids
    rows: np.ndarray  # row indices it names (compile-time)
    how: str  # exact | synonym | overlap | embedding
    phrase: str  # the normalised phrase as written

    @property
    def n(self) -> int:
        return len(self.rows)


def _lexicon_keys() -> set[str]:
    keys: set[str] = set()
    for k, alts in lx.NOUN_SYNONYMS.items():
        keys.add(L.normalize(k))
        for a in alts:
            keys.add(L.normalize(a))
    for k, members in L.BROADER.items():
        keys.add(L.normalize(k))
        for a in members:
            keys.add(L.normalize(a))
    for k, v in L._CANONICAL.items():
        keys.add(L.normalize(k))
        keys.add(L.normalize(v))
    for w in lx.ROOM_WORDS:
        keys.add(L.normalize(w))
    for k in lx.BROAD_NOUNS:
        keys.add(L.normalize(k))
    keys.discard("")
    return keys


_LEX_KEYS: set[str] | None = None
_LEX_STARTS: set[str] | None = None
_MAX_MEMO = 50_000  # is_noun / may_start answers kept per scene (cleared when full)


def _lex_starts() -> set[str]:
    """``first_words`` of the lexicon nouns (the same for every scene)."""
    global _LEX_STARTS
    if _LEX_STARTS is None:
        _LEX_STARTS = L.first_words(_LEX_KEYS or _lexicon_keys())
    return _LEX_STARTS

_NOT_NOUNS = {"back", "front", "top", "bottom", "side", "end", "middle", "center", "left", "right", "one",
              "corner", "set", "stand", "can", "closet", "way", "area", "space", "part"}


class NounIndex:
    """Normalised noun n-grams known for one scene (scene labels + lexicon nouns)."""

    def __init__(self, scene):
        global _LEX_KEYS
        if _LEX_KEYS is None:
            _LEX_KEYS = _lexicon_keys()
        self.scene = scene
        self.norm_labels = [L.normalize(x) for x in scene.labels]
        self.scene_keys = set(self.norm_labels)
        for n in scene.nyu_labels:
            if n:
                self.scene_keys.add(L.normalize(n))
        # the head of a multi-word label names it too ("vanity" for "bathroom vanity", "machine" for
        # "washing machine"): match_label accepts a label that ends with the phrase
        suffixes = {" ".join(lab.split()[-k:]) for lab in self.scene_keys for k in (1, 2) if len(lab.split()) > k}
        self.keys = self.scene_keys | _LEX_KEYS | suffixes
        # token -> scene labels containing it (for the overlap fallback)
        self.token_labels: dict[str, set[str]] = {}
        for lab in self.scene_keys:
            for t in lab.split():
                self.token_labels.setdefault(t, set()).add(lab)
        self.label_tokens = {t for t in self.token_labels if len(t) >= 4 and t not in _NOT_NOUNS}
        self._typos: dict[str, str | None] = {}
        self.counts: dict[str, int] = {}
        for lab in self.norm_labels:
            self.counts[lab] = self.counts.get(lab, 0) + 1
        self._resolved: dict[tuple, NounRef | None] = {}
        # lower-case raw label -> ids, in scene order (the compiler's exact-label lookup)
        self.surface: dict[str, list[int]] = {}
        for i, lab in zip(scene.ids.tolist(), scene.labels, strict=True):
            self.surface.setdefault(lab.lower(), []).append(int(i))
        self._nouns: dict[tuple[str, ...], str | None] = {}  # is_noun's answers (keys never change)
        # a noun span's normalised text begins with one of these (first_words distributes over a union)
        self._starts = _lex_starts() | L.first_words(self.scene_keys | suffixes)
        self._may_start: dict[str, bool] = {}

    def is_noun(self, toks: tuple[str, ...]) -> str | None:
        """The normalised phrase if this token span names a known noun, else None (memoised per span)."""
        try:
            return self._nouns[toks]
        except KeyError:
            pass
        if len(self._nouns) >= _MAX_MEMO:
            self._nouns.clear()
        p: str | None
        if len(toks) == 1 and toks[0] in _NOT_NOUNS and L.normalize(toks[0]) not in self.scene_keys:
            p = None
        else:
            p = L.normalize_words(toks)
            p = p if p in self.keys else None
        self._nouns[toks] = p
        return p

    def may_start(self, word: str) -> bool:
        """False when no span beginning with ``word`` can be a noun here (so ``is_noun`` need not be asked)."""
        got = self._may_start.get(word)
        if got is None:
            piece = L.word_pieces(word)
            got = not piece or piece.split(" ", 1)[0] in self._starts  # a word with no letters: cannot tell
            if len(self._may_start) >= _MAX_MEMO:
                self._may_start.clear()
            self._may_start[word] = got
        return got

    def correct(self, word: str) -> str | None:
        """A misspelt scene noun ("chiar", "tabel", "dsk"): the one scene label word at edit distance 1
        (a letter added, dropped, changed or two swapped), for words known to neither the scene nor the
        lexicon. None when there is no such word or several."""
        if word in self._typos:
            return self._typos[word]
        out = None
        if len(word) >= 3 and word.isalpha() and word not in self.keys and L.normalize(word) not in self.keys:
            near = sorted(t for t in self.label_tokens if abs(len(t) - len(word)) <= 1 and _edit1(word, t))
            out = near[0] if len(near) == 1 else None
        self._typos[word] = out
        return out

    def resolve(self, phrase: str, embedder=None) -> NounRef | None:
        key = (phrase, None if embedder is None else id(embedder))
        if key in self._resolved:
            return self._resolved[key]
        r = self._resolve(phrase, embedder)
        self._resolved[key] = r
        return r

    def _rows(self, phrase: str) -> np.ndarray:
        return np.flatnonzero(L.match_label(phrase, self.scene))

    def _resolve(self, phrase: str, embedder) -> NounRef | None:
        if not phrase:
            return None
        broad = lx.BROAD_NOUNS.get(phrase)
        if broad and phrase not in self.counts:
            # "the machine": every machine of the scene (washing machine, copier, printer ...)
            rows = np.unique(np.concatenate([self._rows(phrase)] + [self._rows(alt) for alt in broad]))
            if len(rows):
                return NounRef([int(self.scene.ids[k]) for k in rows], rows, "synonym", phrase)
        rows = self._rows(phrase)
        if len(rows):
            return NounRef(phrase, rows, "exact", phrase)
        # lexicon synonyms, in order
        for key in (phrase, phrase.split()[-1]):
            for alt in _synonyms_of(key):
                rows = self._rows(alt)
                if len(rows):
                    return NounRef(alt, rows, "synonym", phrase)
        if phrase.split()[-1] in lx.ROOM_WORDS or phrase in lx.ROOM_WORDS:
            return None
        if embedder is not None:
            r = self._embed(phrase, embedder)
            if r is not None:
                return r
        # token overlap with scene labels: the head word first, then any word
        toks = phrase.split()
        for cand_toks in ([toks[-1]], toks[:-1]):
            labs: set[str] = set()
            for t in cand_toks:
                if t in self.token_labels and t not in {"of", "the", "a"}:
                    labs |= self.token_labels[t]
            labs -= STRUCTURES if phrase not in STRUCTURES else set()
            if labs:
                best = sorted(labs, key=lambda lab: (-len(set(lab.split()) & set(toks)), len(lab), lab))[0]
                rows = self._rows(best)
                if len(rows):
                    return NounRef(best, rows, "overlap", phrase)
        return None

    def _embed(self, phrase: str, embedder) -> NounRef | None:
        labs = sorted(self.scene_keys - STRUCTURES)
        if not labs:
            return None
        vecs = np.asarray(embedder([phrase] + labs), dtype=float)
        vecs /= np.maximum(np.linalg.norm(vecs, axis=1, keepdims=True), 1e-9)
        sims = vecs[1:] @ vecs[0]
        k = int(np.argmax(sims))
        if sims[k] < 0.5:
            return None
        rows = self._rows(labs[k])
        return NounRef(labs[k], rows, "embedding", phrase) if len(rows) else None


def _edit1(a: str, b: str) -> bool:
    """Are ``a`` and ``b`` one edit apart (insert, delete, substitute, or swap two adjacent letters)?"""
    if a == b:
        return False
    la, lb = len(a), len(b)
    if la == lb:
        diff = [k for k in range(la) if a[k] != b[k]]
        if len(diff) == 1:
            return True
        return len(diff) == 2 and diff[1] == diff[0] + 1 and a[diff[0]] == b[diff[1]] and a[diff[1]] == b[diff[0]]
    if abs(la - lb) != 1:
        return False
    short, long_ = (a, b) if la < lb else (b, a)
    k = 0
    while k < len(short) and short[k] == long_[k]:
        k += 1
    return short[k:] == long_[k + 1:]


_SYN_NORM: dict[str, tuple[str, ...]] | None = None


def _synonyms_of(phrase: str) -> tuple[str, ...]:
    global _SYN_NORM
    if _SYN_NORM is None:
        _SYN_NORM = {}
        for k, alts in lx.NOUN_SYNONYMS.items():
            nk = L.normalize(k)
            _SYN_NORM[nk] = tuple(dict.fromkeys(_SYN_NORM.get(nk, ()) + alts))
    return _SYN_NORM.get(phrase, ())


NOUN_INDEX: Slot[NounIndex] = Slot("language noun index")


def noun_index(scene) -> NounIndex:
    return scene.cache.slot(NOUN_INDEX, lambda: NounIndex(scene))
