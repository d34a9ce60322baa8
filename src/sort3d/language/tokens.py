"""Stage 1: text -> tokens (lower-case words and sentence punctuation).

Hyphens, slashes and underscores split words; contractions are expanded ("isn't" -> "is not",
"it's" -> "it is", a clause-initial "its" -> "it is"); possessive "'s" is dropped; a function word typed twice
("at the the end") is one.
"""

from __future__ import annotations

import re

from . import lexicon as lx

_WORD_RE = re.compile(r"[^\W_]+(?:'[^\W_]+)?|[,.;:!?()]")  # letters of any script, digits

PUNCT = frozenset({",", ".", ";", ":", "!", "?", "(", ")"})
_CLAUSE_LINKS = frozenset({"and", "but", "so", "then"})
# words after which "its" is the contraction "it is" ("its the chair on the left", "its next to the bed")
_ITS_IS_BEFORE = frozenset({"the", "a", "an", "on", "in", "to", "next", "near", "by", "under", "above", "behind",
                            "closest", "not", "located", "one", "that", "this"})


_PREPOSITIONS = frozenset({"to", "on", "in", "at", "by", "of", "from", "behind", "under", "above", "near"})
# a function word typed twice ("at the the end of the table", "next to to the desk") is one
_DOUBLED = frozenset({"the", "a", "an", "to", "of", "on", "in", "at", "is", "it"})
_VERBS_AFTER_SUBJECT = frozenset({"is", "are", "was", "were", "has", "have", "looks", "seems", "faces", "points"})


def _expand(word: str, prev: str | None, nxt: str, nxt2: str = "") -> list[str]:
    """One word -> its tokens (contractions expanded)."""
    if word.endswith("'s") and nxt == "got":
        return [word[:-2], "has"]  # "it's got a lamp on it"
    if word == "it's" and prev in _PREPOSITIONS:
        return ["its"]  # "to it's left": the possessive, misspelt
    if word == "its" and nxt not in _ITS_IS_BEFORE and nxt2 in _VERBS_AFTER_SUBJECT:
        return [word]  # "its door is closed", "and its back faces the wall": the possessive
    if word == "its" and (prev is None or prev in PUNCT or prev in _CLAUSE_LINKS or nxt in _ITS_IS_BEFORE):
        return ["it", "is"]
    if word in lx.CONTRACTIONS:
        return lx.CONTRACTIONS[word].split()
    if word.endswith("n't"):
        return [word[:-3], "not"]
    if word.endswith("'s"):
        return [word[:-2]]
    if word.endswith(("'re", "'ll", "'ve")):
        return [word[:-3]]
    return [word]


# compass words follow no frame the scene records: "the northwest-most couch" is read as "the couch"
COMPASS_WORDS = frozenset({"north", "south", "east", "west", "northeast", "northwest", "southeast", "southwest",
                           "northern", "southern", "eastern", "western"})


# ordinals misspelt as another word, read as ordinals after a determiner
_ORDINAL_TYPOS = {"forth": "fourth", "fith": "fifth", "thrid": "third"}


def tokenize(text: str) -> list[str]:
    """Lower-cased word and punctuation tokens of ``text`` (a new list; the text is not changed)."""
    t = text.lower().replace("\u2019", "'").replace("`", "'").replace("\u2018", "'")
    t = re.sub(r"[-_/]", " ", t)
    out: list[str] = []
    words = _WORD_RE.findall(t)
    for k, raw in enumerate(words):
        w = raw.strip("'")
        if not w or w in _DOUBLED and out and out[-1] == w:
            continue
        nxt = words[k + 1] if k + 1 < len(words) else ""
        nxt2 = words[k + 2] if k + 2 < len(words) else ""
        if w in COMPASS_WORDS and nxt == "most" or w == "most" and k > 0 and words[k - 1] in COMPASS_WORDS:
            continue  # "the northwest-most couch", "the southwest most one": the couch, the one
        if w in _ORDINAL_TYPOS and out and out[-1] in {"the", "a", "its"}:
            w = _ORDINAL_TYPOS[w]  # "the forth black office chair", "the fith shelf" ("back and forth" stays)
        if w == "hand" and out and out[-1] in {"left", "right"} and nxt not in {"side", "sides", "of"}:
            continue  # "on the left hand corner of the room": the left corner ("left hand side" stays a phrase)
        out.extend(_expand(w, out[-1] if out else None, nxt, nxt2))
    return out
