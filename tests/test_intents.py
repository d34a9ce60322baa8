"""Indirect requests (issue 9 §3): the need frame, the curated table, the embedding fallback and the
referring expression handed to the compiler."""

from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest

from sort3d.bench.indirect import read_items
from sort3d.language.intents import is_need_frame, load_needs, resolve_intent

LABELS = ["chair", "desk", "window", "toaster", "refrigerator", "sink", "couch", "table", "bed", "plant",
          "trash can", "lamp", "door"]


@pytest.mark.parametrize(
    ("utterance", "need", "cls"),
    [
        ("I want to make some toast", "make toast", "toaster"),
        ("where do the groceries go?", "keep food cold", "refrigerator"),
        ("my plant looks dry", "water a plant", "sink"),
        ("I need to throw away this wrapper", "throw away rubbish", "trash can"),
        ("it's too dark in here", "more light", "lamp"),
        ("I'm tired", "sleep", "bed"),
        ("I want to sit on the couch", "sit down", "couch"),  # the named serving class wins
    ],
)
def test_cue_resolution(utterance, need, cls):
    m = resolve_intent(utterance, LABELS)
    assert m is not None and m.need == need and m.object_class == cls and m.method == "cue"


def test_nothing_serves_names_what_would():
    m = resolve_intent("I have to sharpen this pencil", LABELS)
    assert m is not None and m.object_class is None
    assert "pencil sharpener" in m.absent
    assert m.to_dict()["would_serve"][0] == "pencil sharpener"


@pytest.mark.parametrize("utterance", ["the chair by the window", "the toaster", "chair", "the lamp on the left",
                                       "this basket is by the back wall. it is dark.",
                                       "the curtain is dark and goes from floor to ceiling",
                                       "the bin is full and blue. it is to the left of the trash can"])
def test_plain_descriptions_are_not_needs(utterance):
    assert not is_need_frame(utterance)
    assert resolve_intent(utterance, LABELS) is None


def test_combined_with_relations():
    m = resolve_intent("somewhere to work near the window", LABELS)
    assert m is not None and m.object_class == "desk" and m.rest == "near the window"
    assert m.referring_expression() == "the desk near the window"
    m = resolve_intent("I want to put my drink on the table next to the bed", LABELS)
    assert m is not None and m.referring_expression() == "the table next to the bed"


def test_modal_can_is_not_a_cue():
    m = resolve_intent("where can I put my coat", LABELS + ["coat rack"])
    assert m is not None and m.object_class == "coat rack"


def test_embedding_fallback_with_a_fake_embedder():
    """Unknown phrasing: the closest need text by cosine similarity wins when above the threshold."""
    needs = load_needs()

    def embed(texts):
        # bag-of-letters vectors: deterministic, and "parched throat" shares nothing with the cues
        out = np.zeros((len(texts), 26))
        for i, t in enumerate(texts):
            for ch in t.lower():
                if "a" <= ch <= "z":
                    out[i, ord(ch) - 97] += 1
        out[0] = out[[k for k, t in enumerate(texts) if t == "I want to drink water"][0]]  # make the query identical
        return out

    m = resolve_intent("I am parched beyond words", LABELS + ["water cooler"], embedder=embed)
    assert m is not None and m.method == "embedding" and m.need == "drink water"
    assert m.object_class == "water cooler"
    assert any(n.need == "drink water" for n in needs)


def test_table_is_well_formed():
    needs = load_needs()
    assert len(needs) >= 60
    assert len({n.need for n in needs}) == len(needs)
    for n in needs:
        assert n.cues and n.serve and n.why
    raw = json.loads(resources.files("sort3d").joinpath("data/intents.json").read_text())
    assert len(raw["needs"]) == len(needs)


def test_bundled_evaluation_set():
    items = read_items()
    seen = [i for i in items if i["group"] == "seen"]
    assert len(seen) >= 150
    assert {i["expect"] for i in items} == {"found", "not_found"}
    assert all(i["scan_id"].startswith("scene") for i in items)
