"""Attribute filtering: ``filter_attributes`` ranks targets by colour / size / shape / material words."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import BaseModel, Field

from ...scene.attributes import (
    MATCH,
    attribute_score,
    is_comparative,
    parse_attribute,
    summary_words,
    vocabulary_summary,
)
from ...scene.model import Scene
from ..registry import ObjRef, ToolError, ToolResult, register, resolve_ref
from ._common import STRICT, ranked, target_field


class AttributeArgs(BaseModel):
    model_config = STRICT
    target: ObjRef = target_field()
    attributes: list[str] = Field(
        ...,
        description="Attribute words the target should have, e.g. ['brown'], ['light gray', 'big'], "
        "['tall'], ['long'], ['wooden']. Colours (white, black, gray, brown, beige, red, orange, yellow, "
        "green, blue, purple, pink, light/dark variants), sizes relative to same-class objects (big, small, "
        "tall, short), shapes (long, wide, thin, flat, square, round) and caption materials.",
    )


@register(
    "filter_attributes",
    AttributeArgs,
    "All targets ordered by how well they match the attribute words (colour from the object's RGB or "
    "dataset colour names, size / height relative to objects of the same class, shape from box "
    "proportions, caption words). Evidence: a 0-1 score per word; holds when every word matches. A word "
    "every target matches does not rank them.",
    category="select",
)
def filter_attributes(scene: Scene, target: ObjRef, attributes: list[str]) -> ToolResult:
    words = [w.strip() for w in attributes if isinstance(w, str) and w.strip()]
    if not words:
        raise ToolError("filter_attributes needs at least one attribute word, e.g. ['brown'] or ['big']")
    bad = [w for w in words if parse_attribute(w) is None]
    if bad:
        raise ToolError(f"unknown attribute word(s) {bad}; accepted: {vocabulary_summary()}")
    words = list(dict.fromkeys(words))
    rows = resolve_ref(scene, target, "target")
    per_word = {w: attribute_score(scene, rows, w) for w in words}
    mat = np.stack([per_word[w] for w in words], axis=0)  # (W, R)
    # a word that every target has ("the brown chair" among brown chairs) does not tell them apart: its
    # closeness to the word's prototype is noise, so it does not rank them (ties stay ties); a comparative
    # ("the darker one") still compares them
    plain = np.array([not is_comparative(w) for w in words], dtype=bool)
    shared = np.asarray((mat >= MATCH).all(axis=1)) & plain & (len(rows) > 1)
    combined = np.exp(np.log(np.maximum(np.where(shared[:, None], 1.0, mat), 1e-6)).mean(axis=0))
    holds = (mat >= MATCH).all(axis=0)
    colour_w, size_w, height_w = summary_words(scene, rows)  # object_attributes' words, for these rows only
    colour = [c or "unknown" for c in colour_w]
    evidence: dict[str, Any] = {f"score_{w}": per_word[w] for w in words}
    evidence["color"] = colour
    evidence["size"] = size_w
    evidence["height"] = height_w
    evidence["combined"] = combined

    def describe(j: int) -> str:
        parts = ", ".join(f"{w} {per_word[w][j]:.2f}" for w in words)
        return f"{parts}; colour {colour[j]}"

    return ranked(
        "filter_attributes",
        scene,
        rows,
        scores=combined,
        holds=np.asarray(holds),
        evidence=evidence,
        describe=describe,
        headline=f"match for {', '.join(repr(w) for w in words)} (holds = every word scores >= {MATCH})",
    )
