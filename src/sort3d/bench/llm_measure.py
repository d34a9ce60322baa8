"""Measurements for the LLM engine (behind ``sort3d bench``): an LLM-only grounding run and prompt sizes.

    sort3d bench llm-only --statements sr3d_dev.csv --scenes scannet/scenes --out DIR \
        --llm-base-url http://127.0.0.1:8765/v1 --llm-model smollm2 [--sample 50]
    sort3d bench prompt-size --statements nr3d_dev.csv --scenes scannet/scenes [--n 100]

``llm_only_bench`` runs ``sort3d.bench.runner.run_ground_bench`` with the LLM engine and returns the
summary plus the LLM-only figures (picks made by the model, accuracy without the offline fallback).
``prompt_size`` counts tokens (tiktoken) of our first agent request and object list against a
SORT3D-style full object list (all objects, decimetre grid rows, y negated, raw largest-face floats).
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path
from typing import Any

from .runner import BenchInputError


def llm_only_bench(statements: Path, scenes: Path, out_dir: Path, cfg: Any, *, sample: int | None = 50,
                   seed: int = 0, concurrency: int = 1) -> dict[str, Any]:
    """The grounding benchmark with the LLM engine (no offline fallback in the LLM-only figure)."""
    from ..engine import offline_fallback, run_program
    from ..llm.agent import ground_llm
    from .runner import run_ground_bench

    llm_only: list[bool] = []

    def grounder(scene: Any, st: Any) -> dict[str, Any]:
        g = ground_llm(scene, st.utterance, cfg, fallback=offline_fallback)
        r = run_program(scene, g.program).to_dict()
        m = g.meta
        picked = None if m["fallback"] else r.get("target_id")
        llm_only.append(picked is not None and picked == st.target_id)
        r.update(usage=m["usage"], cost_usd=m["cost_usd"], fallback=m["fallback"], filtered_ids=m["filtered_ids"],
                 llm={"model": m["model"], "fallback_reason": m["fallback_reason"], "steps_used": m["steps_used"]})
        return r

    s = run_ground_bench(Path(statements), Path(scenes), Path(out_dir), grounder, engine_name=f"llm:{cfg.model}",
                         sample=sample, seed=seed, concurrency=concurrency, progress=False,
                         abort_after_errors=None)
    keys = ("n", "accuracy", "fallbacks", "filter_recall", "tokens", "cost_usd", "wall_time_s")
    out = {k: s.get(k) for k in keys}
    out["llm_only_accuracy"] = round(100.0 * sum(llm_only) / len(llm_only), 2) if llm_only else None
    out["model_picks"] = (s.get("n") or 0) - (s.get("fallbacks") or 0)
    return out


def sort3d_style_rows(scene: Any) -> str:
    """SORT3D's object list for every object: [rel_id, name, caption, gx, gy, gz, largest_face] via str()."""
    ox, oy = float(scene.aabb_min[:, 0].min()), float((-scene.aabb_max[:, 1]).min())
    rows = []
    for k in range(scene.n):
        c, s = scene.aabb_center[k], scene.aabb_size[k]
        face = float(max(s[0] * s[1], s[0] * s[2], s[1] * s[2]))
        rows.append([k, scene.labels[k], scene.captions[k] or scene.labels[k], int(math.floor((c[0] - ox) / 0.1)),
                     int(math.floor((-c[1] - oy) / 0.1)), int(math.floor(c[2] / 0.1)), face])
    return str(rows)


def prompt_size(statements: Path, scenes_dir: Path, n: int = 100, tool_schema: str = "full") -> dict[str, Any]:
    """Prompt tokens of our first agent request and object list vs a SORT3D-style full object list."""
    from ..llm.agent import build_messages, render_objects, tool_definitions
    from ..llm.filter import filter_objects
    from ..llm.pricing import count_message_tokens, count_text_tokens, tokenizer_name
    from ..scene.io import load_scene
    from .datasets import read_referit3d_csv

    sts = [s for s in read_referit3d_csv(statements) if s.correct_guess is not False
           and s.mentions_target_class is not False][:n]
    if not sts:
        raise BenchInputError(f"no usable statements in {str(statements)!r}")
    tools = tool_definitions("pick_object", tool_schema)
    scenes: dict[str, Any] = {}
    rec: dict[str, list[float]] = {k: [] for k in ("req", "req_all", "list", "list_sort3d", "kept", "all", "recall")}
    for st in sts:
        if st.scan_id not in scenes:
            scenes[st.scan_id] = load_scene(Path(scenes_dir) / f"{st.scan_id}.json")
        sc = scenes[st.scan_id]
        f = filter_objects(None, sc, st.utterance, mode="labels")
        allids = sorted(int(i) for i in sc.ids)
        rec["req"].append(count_message_tokens(build_messages(sc, f.ids, st.utterance, "refer", "native", tools), tools))
        rec["req_all"].append(count_message_tokens(build_messages(sc, allids, st.utterance, "refer", "native", tools),
                                                   tools))
        rec["list"].append(count_text_tokens(render_objects(sc, f.ids)))
        rec["list_sort3d"].append(count_text_tokens(sort3d_style_rows(sc)))
        rec["kept"].append(len(f.ids))
        rec["all"].append(sc.n)
        rec["recall"].append(float(st.target_id in f.ids))
    m = statistics.mean
    return {
        "statements": len(sts), "tokenizer": tokenizer_name(), "tool_schema": tool_schema,
        "tools_tokens": count_text_tokens(json.dumps(tools, separators=(",", ":"))),
        "objects_shown_mean": round(m(rec["kept"]), 1), "objects_in_scene_mean": round(m(rec["all"]), 1),
        "filter_recall_label_net_pct": round(100 * m(rec["recall"]), 1),
        "object_list_tokens_ours_mean": round(m(rec["list"]), 1),
        "object_list_tokens_sort3d_style_all_objects_mean": round(m(rec["list_sort3d"]), 1),
        "first_request_tokens_ours_mean": round(m(rec["req"]), 1),
        "first_request_tokens_ours_all_objects_mean": round(m(rec["req_all"]), 1),
    }
