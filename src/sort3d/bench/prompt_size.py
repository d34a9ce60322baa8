"""Prompt-size statistics of the LLM engine (``sort3d bench prompt-size``): no model, no server.

For the first ``n`` statements of a ReferIt3D file (those that pass ``correct_guess`` and
``mentions_target_class``) it counts, with the same tokenizer the engine uses for estimates
(tiktoken cl100k), the tokens of the agent's *first request* (messages + tool schemas) built four ways:

- ``reference``: the wave-1 request with every object of the scene (full tool schemas, every tool,
  one JSON object per row): the "SORT3D-style prompt" the issue-14 goal is measured against;
- ``old``: the wave-1 request (full schemas, every tool, JSON rows) with the recall-net filter;
- ``new``: today's defaults: compact schemas, only the tools the offline parser's program needs (plus
  ``order_by_distance`` and the final tools), compact object rows, recall-net filter, worked example;
- ``hybrid``: the hybrid engine: 0 for statements answered offline; for escalated ones the request with
  the offline draft (no worked example, no filter queries, same tool subset).

The object filter is the recall net only (``filter = "labels"``): the model queries of ``filter =
"llm"`` can only add objects, and their own size is reported separately (``filter_queries``).
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path
from typing import Any

import numpy as np


def sort3d_style_rows(scene: Any) -> str:
    """SORT3D's object list for every object: [rel_id, name, caption, gx, gy, gz, largest_face] via str()
    (decimetre grid cells, y negated, raw largest-face floats)."""
    ox, oy = float(scene.aabb_min[:, 0].min()), float((-scene.aabb_max[:, 1]).min())
    rows = []
    for k in range(scene.n):
        c, s = scene.aabb_center[k], scene.aabb_size[k]
        face = float(max(s[0] * s[1], s[0] * s[2], s[1] * s[2]))
        rows.append([k, scene.labels[k], scene.captions[k] or scene.labels[k], int(math.floor((c[0] - ox) / 0.1)),
                     int(math.floor((-c[1] - oy) / 0.1)), int(math.floor(c[2] / 0.1)), face])
    return str(rows)


def _stats(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=float)
    return {"mean": round(float(a.mean()), 1), "p95": round(float(np.percentile(a, 95)), 1),
            "total": int(a.sum())}


def prompt_size(statements: Path, scenes: Path, n: int = 100) -> dict[str, Any]:
    """The figures described in the module docstring, as a dict (tokens per statement and per run)."""
    from ..engine import hybrid_triage, llm_tool_hint
    from ..llm.agent import build_messages, offered_tools, render_objects, tool_definitions
    from ..llm.config import LLMConfig
    from ..llm.filter import filter_objects, load_prompt, scene_label_dict
    from ..llm.pricing import count_message_tokens, count_text_tokens, tokenizer_name
    from ..scene.io import load_scene
    from .datasets import read_referit3d_csv

    sts = [s for s in read_referit3d_csv(statements) if s.correct_guess is not False
           and s.mentions_target_class is not False][:n]
    if not sts:
        raise ValueError(f"{statements}: no statement passes correct_guess and mentions_target_class")
    cfg = LLMConfig(base_url="http://127.0.0.1:1/v1", model="local")  # today's defaults
    full_all = tool_definitions("pick_object", "full")
    scenes_cache: dict[str, Any] = {}
    rec: dict[str, list[float]] = {k: [] for k in ("reference", "old", "new", "hybrid", "hybrid_escalated",
                                                    "filter_queries", "new_tools", "kept", "all", "recall",
                                                    "list_sort3d", "list_json", "list_rows")}
    escalated = 0
    for st in sts:
        if st.scan_id not in scenes_cache:
            scenes_cache[st.scan_id] = load_scene(Path(scenes) / f"{st.scan_id}.json")
        sc = scenes_cache[st.scan_id]
        flt = filter_objects(None, sc, st.utterance, mode="labels")
        all_ids = sorted(int(i) for i in sc.ids)
        rec["reference"].append(count_message_tokens(
            build_messages(sc, all_ids, st.utterance, "refer", "native", full_all, True, "json"), full_all))
        rec["old"].append(count_message_tokens(
            build_messages(sc, flt.ids, st.utterance, "refer", "native", full_all, True, "json"), full_all))
        only = offered_tools(cfg, llm_tool_hint(sc, st.utterance))
        tools = tool_definitions("pick_object", cfg.tool_schema, only)
        rec["new_tools"].append(len(tools))
        rec["new"].append(count_message_tokens(
            build_messages(sc, flt.ids, st.utterance, "refer", "native", tools, True, cfg.object_format), tools))
        tri = hybrid_triage(sc, st.utterance)
        if tri.escalate:
            escalated += 1
            ids = sorted(set(flt.ids) | {i for i in tri.draft_ids if sc.has_id(i)})
            h = count_message_tokens(build_messages(sc, ids, st.utterance, "refer", "native", tools, False,
                                                    cfg.object_format, tri.draft or None), tools)
            rec["hybrid_escalated"].append(h)
        else:
            h = 0
        rec["hybrid"].append(h)
        extract = [{"role": "system", "content": load_prompt("extract.md")},
                   {"role": "user", "content": f"Instruction: {st.utterance}"}]
        select = [{"role": "system", "content": load_prompt("select.md")},
                  {"role": "user", "content": f"Instruction: {st.utterance}\nMentioned: []\nObjects: "
                                              + json.dumps(scene_label_dict(sc), separators=(",", ":"))}]
        rec["filter_queries"].append(count_message_tokens(extract, None) + count_message_tokens(select, None))
        rec["list_sort3d"].append(count_text_tokens(sort3d_style_rows(sc)))
        rec["list_json"].append(count_text_tokens(render_objects(sc, flt.ids, "json")))
        rec["list_rows"].append(count_text_tokens(render_objects(sc, flt.ids, "rows")))
        rec["kept"].append(len(flt.ids))
        rec["all"].append(sc.n)
        rec["recall"].append(float(st.target_id in flt.ids))
    ref = statistics.mean(rec["reference"])
    out: dict[str, Any] = {
        "statements": len(sts), "tokenizer": tokenizer_name(),
        "objects_shown_mean": round(statistics.mean(rec["kept"]), 1),
        "objects_in_scene_mean": round(statistics.mean(rec["all"]), 1),
        "filter_recall_label_net_pct": round(100 * statistics.mean(rec["recall"]), 1),
        "tool_schema_tokens": {"full_all_tools": count_text_tokens(json.dumps(full_all, separators=(",", ":"))),
                               "compact_all_tools": count_text_tokens(json.dumps(
                                   tool_definitions("pick_object", "compact"), separators=(",", ":")))},
        "object_list_tokens_mean": {
            "sort3d_style_all_objects": round(statistics.mean(rec["list_sort3d"]), 1),
            "json_filtered": round(statistics.mean(rec["list_json"]), 1),
            "rows_filtered": round(statistics.mean(rec["list_rows"]), 1)},
        "tools_offered_new_mean": round(statistics.mean(rec["new_tools"]), 1),
        "first_request": {k: _stats(rec[k]) for k in ("reference", "old", "new", "hybrid")},
        "new_vs_reference_pct": round(100 * statistics.mean(rec["new"]) / ref, 1),
        "old_vs_reference_pct": round(100 * statistics.mean(rec["old"]) / ref, 1),
        "hybrid_escalated": escalated,
        "hybrid_escalated_pct": round(100 * escalated / len(sts), 1),
        "hybrid_vs_reference_pct": round(100 * statistics.mean(rec["hybrid"]) / ref, 1),
        "filter_queries_llm_mode": _stats(rec["filter_queries"]),
    }
    if rec["hybrid_escalated"]:
        out["first_request"]["hybrid_escalated_only"] = _stats(rec["hybrid_escalated"])
    return out
