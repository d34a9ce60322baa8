"""The object filter (two model queries, as SORT3D) with a label-matching recall net.

1. ``extract_phrases``: the utterance -> noun phrases of the mentioned objects (JSON, never eval).
2. ``select_ids``: phrases + the scene's {id: label (| caption)} -> relevant ids (validated).
3. Recall net (always applied): objects whose label matches an extracted phrase, its head noun, or an
   n-gram of the utterance; then every object sharing a label with a kept object (the target's
   same-class distractors stay, so the agent can tell them apart). The filter can therefore only
   drop an object when no phrase and no word of the sentence names its class.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

import numpy as np

from ..scene.labels import match_label, phrase_matches_label, tokens
from ..scene.model import Scene
from .jsonparse import JSONReplyError, parse_json_reply
from .provider import Provider, UnsupportedFeature, Usage

_CUT_WORDS = {
    "with", "on", "in", "near", "next", "by", "under", "above", "below", "beside", "between", "behind",
    "of", "that", "which", "who", "closest", "farthest", "nearest", "to", "from", "at", "against",
    "facing", "underneath", "inside", "across", "where", "is", "are", "has", "having",
}
_SKIP_NGRAMS = {"the", "a", "an", "one", "it", "side", "left", "right", "front", "back", "top", "bottom",
                "middle", "center", "centre", "end", "corner", "room", "thing", "object", "other", "two",
                "three", "first", "second", "third", "last"}
MAX_CAPTION_CHARS = 60


def load_prompt(name: str) -> str:
    return resources.files("sort3d.llm").joinpath("prompts", name).read_text(encoding="utf-8").strip()


@dataclass
class FilterResult:
    ids: list[int]
    phrases: list[str] = field(default_factory=list)
    llm_ids: list[int] = field(default_factory=list)
    net_ids: list[int] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    rejected_ids: list[Any] = field(default_factory=list)  # ids the model invented
    all_objects: bool = False  # nothing matched: the full list is kept

    def to_meta(self) -> dict[str, Any]:
        return {
            "filtered_ids": self.ids, "extracted_phrases": self.phrases, "filter_llm_ids": self.llm_ids,
            "filter_net_ids": self.net_ids, "filter_errors": self.errors,
            "filter_rejected_ids": self.rejected_ids, "filter_kept_all": self.all_objects,
        }


# ---------------------------------------------------------------------------------- recall net
def head_candidates(phrase: str) -> list[str]:
    """The noun phrase cut before its first preposition / relative word, its last two words and last word."""
    toks = tokens(phrase)
    cut: list[str] = []
    for t in toks:
        if t in _CUT_WORDS and cut:
            break
        cut.append(t)
    out = []
    if cut:
        out.append(" ".join(cut))
        if len(cut) >= 2:
            out.append(" ".join(cut[-2:]))
        out.append(cut[-1])
    seen: dict[str, None] = {}
    for c in out:
        seen.setdefault(c, None)
    return list(seen)


def _label_mask(phrase: str, scene: Scene) -> np.ndarray:
    mask = match_label(phrase, scene).copy()
    mask |= np.array([phrase_matches_label(phrase, lab) for lab in scene.labels], dtype=bool)
    return mask


def recall_net(scene: Scene, phrases: list[str], utterance: str) -> np.ndarray:
    mask = np.zeros(scene.n, dtype=bool)
    for p in phrases:
        mask |= _label_mask(p, scene)
        for h in head_candidates(p):
            if h not in _SKIP_NGRAMS:
                mask |= _label_mask(h, scene)
    toks = tokens(utterance)
    for n in (3, 2, 1):
        for k in range(len(toks) - n + 1):
            gram = toks[k:k + n]
            if n == 1 and gram[0] in _SKIP_NGRAMS | _CUT_WORDS:
                continue
            if gram[0] in _CUT_WORDS or gram[-1] in _CUT_WORDS:
                continue
            mask |= match_label(" ".join(gram), scene)
    return mask


def same_label_closure(scene: Scene, mask: np.ndarray) -> np.ndarray:
    norm = scene.cache.norm_labels
    kept = {norm[k] for k in np.flatnonzero(mask)}
    return mask | np.array([lab in kept for lab in norm], dtype=bool)


# ---------------------------------------------------------------------------------- model queries
def _response_format(provider: Provider, schema: dict) -> dict | None:
    mode = provider.tool_mode
    if mode == "json_schema":
        return {"type": "json_schema", "json_schema": {"name": "reply", "schema": schema}}
    if mode == "json_object":
        return {"type": "json_object", "schema": schema}
    return {"type": "json_object"}  # native tool servers all know plain JSON mode


def _ask_json(provider: Provider, system: str, user: str, schema: dict, usage: Usage | None) -> str | None:
    messages = [{"role": "system", "content": system}, {"role": "user", "content": user}]
    rf = _response_format(provider, schema)
    try:
        r = provider.chat(messages, response_format=rf, usage=usage)
    except UnsupportedFeature:
        r = provider.chat(messages, usage=usage)
    return r.content


PHRASES_SCHEMA = {"type": "object", "properties": {"objects": {"type": "array", "items": {"type": "string"}}},
                  "required": ["objects"]}
IDS_SCHEMA = {"type": "object", "properties": {"ids": {"type": "array", "items": {"type": "integer"}}},
              "required": ["ids"]}


def _as_list(v: Any, key: str) -> list:
    if isinstance(v, dict):
        for k in (key, *v.keys()):
            if isinstance(v.get(k), list):
                return v[k]
        raise JSONReplyError(f"the reply has no {key!r} list")
    return v


def extract_phrases(provider: Provider, utterance: str, usage: Usage | None = None) -> list[str]:
    text = _ask_json(provider, load_prompt("extract.md"), f"Instruction: {utterance}", PHRASES_SCHEMA, usage)
    items = _as_list(parse_json_reply(text), "objects")
    out: dict[str, None] = {}
    for it in items:
        if isinstance(it, str) and it.strip():
            out.setdefault(" ".join(it.split())[:80], None)
    return list(out)[:12]


def scene_label_dict(scene: Scene, with_captions: bool = True) -> dict[str, str]:
    d = {}
    for k in range(scene.n):
        s = scene.labels[k]
        cap = scene.captions[k] if with_captions else None
        if cap:
            s += " | " + " ".join(str(cap).split())[:MAX_CAPTION_CHARS]
        d[str(int(scene.ids[k]))] = s
    return d


def select_ids(provider: Provider, scene: Scene, phrases: list[str], utterance: str,
               usage: Usage | None = None) -> tuple[list[int], list[Any]]:
    user = (f"Instruction: {utterance}\nMentioned: {json.dumps(phrases)}\n"
            f"Objects: {json.dumps(scene_label_dict(scene), separators=(',', ':'))}")
    text = _ask_json(provider, load_prompt("select.md"), user, IDS_SCHEMA, usage)
    items = _as_list(parse_json_reply(text), "ids")
    good, bad = [], []
    for it in items:
        v = it
        if isinstance(v, str) and v.strip().lstrip("-").isdigit():
            v = int(v.strip())
        if isinstance(v, bool) or not isinstance(v, int) or not scene.has_id(v):
            bad.append(it)
        elif v not in good:
            good.append(v)
    return good, bad


def filter_objects(provider: Provider | None, scene: Scene, utterance: str, mode: str = "llm",
                   usage: Usage | None = None) -> FilterResult:
    """Run the filter. ``mode``: "llm" (two queries + recall net), "labels" (recall net only),
    "none" (every object). Unparseable replies are recorded in ``errors`` (the recall net still applies);
    ProviderError (server unreachable after retries) propagates."""
    res = FilterResult(ids=[])
    if mode == "none" or scene.n == 0:
        res.ids = sorted(int(i) for i in scene.ids)
        res.all_objects = True
        return res
    llm_mask = np.zeros(scene.n, dtype=bool)
    if mode == "llm":
        if provider is None:
            raise ValueError("filter mode 'llm' needs a provider")
        try:
            res.phrases = extract_phrases(provider, utterance, usage)
        except JSONReplyError as e:  # a ProviderError (server down) propagates: the caller falls back
            res.errors.append(f"extraction: {e}")
        try:
            good, bad = select_ids(provider, scene, res.phrases or [utterance], utterance, usage)
            res.llm_ids, res.rejected_ids = sorted(good), bad
            if good:
                llm_mask[scene.indices(good)] = True
        except JSONReplyError as e:
            res.errors.append(f"selection: {e}")
    elif mode != "labels":
        raise ValueError(f"unknown filter mode {mode!r}; use llm, labels or none")
    net = recall_net(scene, res.phrases, utterance)
    res.net_ids = scene.subset_ids(net)
    mask = same_label_closure(scene, llm_mask | net)
    if not mask.any():
        mask[:] = True
        res.all_objects = True
    res.ids = sorted(scene.subset_ids(mask))
    return res
