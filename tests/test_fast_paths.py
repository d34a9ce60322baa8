"""The latency work (issue 7) replaced slow paths by faster ones that must give exactly the same values.

Each test states the slow, obvious rule and checks the fast code against it on generated inputs:
JSON conversion, trace entries, label normalisation, the chunker's table lookup, the noun-start
filter, the per-row attribute words and the evidence columns of a ranking.
"""

from __future__ import annotations

import math
from enum import StrEnum
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import box, scene_of
from sort3d.language import chunks as ch
from sort3d.language import lexicon as lx
from sort3d.language.nouns import MAX_NOUN_LEN, NounIndex
from sort3d.language.relations import MAX_RELATION_LEN, RELATION_PHRASES
from sort3d.language.tokens import PUNCT, tokenize
from sort3d.language.view_phrases import MAX_VIEW_LEN, VIEW_PHRASES
from sort3d.program.trace import StepTrace, json_safe
from sort3d.scene.attributes import object_attributes, summary_words
from sort3d.scene.io import load_demo_scene
from sort3d.scene.labels import first_words, normalize, normalize_words, word_pieces
from sort3d.toolbox.relations._common import _column, _plain


class Colour(StrEnum):
    RED = "red"


def reference_json(v: Any) -> Any:
    """The conversion rule, spelled out: models dumped, containers recursed, numpy to Python, floats
    rounded to 4 decimals, non-finite floats None, anything else its text."""
    if hasattr(v, "model_dump"):
        return reference_json(v.model_dump(mode="json"))
    if isinstance(v, dict):
        return {str(k): reference_json(x) for k, x in v.items()}
    if isinstance(v, list | tuple | set):
        return [reference_json(x) for x in v]
    if isinstance(v, np.ndarray):
        return reference_json(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, bool | int | str) or v is None:
        return v
    if isinstance(v, float):
        return round(v, 4) if math.isfinite(v) else None
    return str(v)


scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.text(max_size=5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e6, 1e6).map(np.float64), st.floats(-1e3, 1e3, width=32).map(np.float32),
    st.integers(-1000, 1000).map(np.int64), st.booleans().map(np.bool_), st.just(Colour.RED),
    st.just(complex(1, 2)),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.lists(inner, max_size=3).map(tuple),
        st.dictionaries(st.one_of(st.text(max_size=4), st.integers(0, 9)), inner, max_size=4),
        st.lists(st.floats(-100, 100), max_size=4).map(np.array),
    ),
    max_leaves=20,
)


@settings(max_examples=300, deadline=None)
@given(values)
def test_json_safe_follows_the_conversion_rule(v):
    assert json_safe(v) == reference_json(v)


@settings(max_examples=200, deadline=None)
@given(values)
def test_json_safe_is_idempotent(v):
    once = json_safe(v)
    assert json_safe(once) == once


def test_json_safe_handles_models_and_sets():
    from sort3d.program.ir import var

    assert json_safe({"ref": var("s1", 2), 3: {1.23456}}) == {"ref": {"var": "s1", "take": 2}, "3": [1.2346]}


@settings(max_examples=150, deadline=None)
@given(args=values, resolved=values, evidence=st.lists(values, max_size=3),
       scores=st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
       holds=st.one_of(st.none(), st.integers(0, 5).map(np.int64)),
       notes=st.lists(st.one_of(st.text(max_size=4), st.integers()), max_size=2))
def test_trace_entries_are_plain_json(args, resolved, evidence, scores, holds, notes):
    """GroundResult.to_dict() no longer passes the trace through json_safe a second time: that is the
    same only because every StepTrace.to_dict() is already a fixed point of json_safe."""
    t = StepTrace(index=np.int64(1), op="call", tool="find_near", out="s1", args={"a": args},
                  resolved_args={"r": resolved}, ids=[np.int64(3)], n_ids=np.int64(1), scores=scores,
                  evidence=evidence, holds=holds, elapsed_ms=np.float64(1.23456), notes=notes)
    d = t.to_dict()
    assert json_safe(d) == d
    assert d["scores"] == [round(s, 4) if math.isfinite(s) else None for s in scores]


label_words = st.sampled_from(["tv", "t", "v", "trashcan", "shelves", "Book-Shelf", "night_stand", "couches",
                               "glass", "boxes", "chair", "is", "tv-monitor", "é", "2", "o'clock", "", "-"])


@given(st.lists(st.one_of(label_words, st.text(max_size=6)), max_size=5))
def test_normalize_words_is_normalize_of_the_joined_words(words):
    assert normalize_words(words) == normalize(" ".join(words))


@given(st.sets(st.sampled_from(["television", "sofa", "trash can", "chair", "book shelf", "x"]), max_size=4),
       st.lists(label_words, min_size=1, max_size=4))
def test_first_words_bound_every_phrase_normalize_can_reach(phrases, words):
    """normalize_words(span) in phrases  =>  the span's first word piece is in first_words(phrases)."""
    if normalize_words(words) in phrases:
        pieces = [p for p in map(word_pieces, words) if p]
        assert pieces and pieces[0].split()[0] in first_words(phrases)


@pytest.fixture(scope="module")
def demo():
    return load_demo_scene()


@pytest.fixture(scope="module")
def demo_nouns(demo):
    return NounIndex(demo)


def _words(scene):
    words = {w for lab in scene.labels for w in tokenize(lab)}
    return sorted(words | {"the", "tv", "light", "dark", "shelves", "a", "of", ",", "left", "closest", "go", "to"})


@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_may_start_never_hides_a_noun(demo, demo_nouns, data):
    span = tuple(data.draw(st.lists(st.sampled_from(_words(demo)), min_size=1, max_size=MAX_NOUN_LEN)))
    if not demo_nouns.may_start(span[0]):
        assert demo_nouns.is_noun(span) is None


def reference_phrase_at(toks, i, index):
    """The chunker's rule at one position, the slow way: every table tried at every length, the
    longest match wins, ties go to the higher priority."""
    offers = []
    tables = [(VIEW_PHRASES, MAX_VIEW_LEN, ch._PRIO_VIEW, ch.K.VIEW, 1),
              (RELATION_PHRASES, MAX_RELATION_LEN, ch._PRIO_REL, ch.K.REL, 1),
              (lx.NAV_VERBS, 4, ch._PRIO_NAV, ch.K.NAV, 1),
              (lx.SUPERLATIVE_PHRASES, lx.MAX_SUP_LEN, ch._PRIO_SUP, ch.K.SUP, 2)]
    for table, max_len, prio, kind, min_len in tables:
        for ln in range(min(max_len, len(toks) - i), min_len - 1, -1):
            if tuple(toks[i:i + ln]) in table:
                offers.append((ln, prio, ch.Chunk(kind, tuple(toks[i:i + ln]), table[tuple(toks[i:i + ln])], i)))
                break
    for ln in range(min(MAX_NOUN_LEN, len(toks) - i), 0, -1):
        span = tuple(toks[i:i + ln])
        if any(t in PUNCT for t in span):
            continue
        if ln == 1 and toks[i] in {"light", "dark"} and (
                i + 1 < len(toks) and (lx.is_attribute_word(toks[i + 1]) or toks[i + 1] in {"colored", "coloured"})
                or i > 0 and toks[i - 1] in ch._COPULA):
            break
        p = index.is_noun(span)
        if p is not None:
            offers.append((ln, ch._PRIO_NOUN, ch.Chunk(ch.K.NOUN, span, p, i)))
            break
    if not offers:
        return None
    return max(offers, key=lambda o: (o[0], o[1]))[2]


def _phrase_words():
    words = set()
    for table in (VIEW_PHRASES, RELATION_PHRASES, lx.NAV_VERBS, lx.SUPERLATIVE_PHRASES):
        for key in list(table)[:60]:
            words.update(key)
    return sorted(words)


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_chunker_table_lookup_matches_the_slow_rule(demo, demo_nouns, data):
    pool = _phrase_words() + _words(demo)
    toks = data.draw(st.lists(st.sampled_from(pool), min_size=1, max_size=8))
    for i in range(len(toks)):
        if toks[i] not in PUNCT:
            assert ch._phrase_at(toks, i, demo_nouns) == reference_phrase_at(toks, i, demo_nouns)


def _scene_with_text():
    return scene_of(
        box(1, "chair", (0, 0, 0.5), (0.5, 0.5, 1.0), color=[120, 60, 20], caption="a wooden brown chair"),
        box(2, "chair", (2, 0, 0.5), (0.6, 0.6, 1.2), color=[200, 200, 200]),
        box(3, "table", (1, 1, 0.4), (1.5, 0.8, 0.8), caption="a long round glass table"),
        box(4, "lamp", (3, 1, 1.0), (0.3, 0.3, 2.0)),
        box(5, "metal cabinet", (4, 0, 0.6), (1.0, 0.5, 1.2), color=[30, 30, 30]),
        color_names=[["brown"], [], ["white", "gray"], [], ["black"]],
    )


@pytest.mark.parametrize("make", [load_demo_scene, _scene_with_text])
def test_summary_words_are_the_summary_fields(make):
    scene = make()
    rows = np.arange(scene.n)[::-1]
    colour, size, height = summary_words(scene, rows)
    attrs = object_attributes(scene)
    assert colour == [attrs[k]["color"] for k in rows]
    assert size == [attrs[k]["size"] for k in rows]
    assert height == [attrs[k]["height"] for k in rows]


@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=6),
       st.sampled_from(["float64", "float32", "int64", "int32", "uint8", "bool"]), st.randoms())
def test_evidence_columns_convert_like_each_value(xs, dtype, rnd):
    arr = np.array(xs)
    if dtype.startswith(("int", "uint", "bool")):  # finite, in range, before the integer cast
        arr = np.clip(np.nan_to_num(arr, nan=0.0, posinf=7.0, neginf=-7.0), 0 if dtype == "uint8" else -100, 100)
    with np.errstate(over="ignore"):  # a float64 beyond float32 becomes inf, as a cast does
        col = arr.astype(dtype)
    perm = np.array(rnd.sample(range(len(col)), len(col)))
    assert _column(col, perm) == [_plain(col[k]) for k in perm]
    as_list = list(col)
    assert _column(as_list, perm) == [_plain(as_list[k]) for k in perm]
