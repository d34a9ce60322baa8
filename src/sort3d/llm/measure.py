"""Measurements for the LLM engine: a small grounding benchmark run and prompt-size statistics.

    python -m sort3d.llm.measure bench --statements sr3d_dev.csv --scenes scannet/scenes --out DIR \
        --base-url http://127.0.0.1:8765/v1 --model smollm2 [--sample 50] [--set key=value ...]
    python -m sort3d.llm.measure prompt-size --statements nr3d_dev.csv --scenes scannet/scenes [--n 100]

``bench`` runs ``sort3d.bench.runner.run_ground_bench`` with the LLM engine and prints the summary plus
the LLM-only figures (picks made by the model, accuracy without the offline fallback).
``prompt-size`` counts tokens (tiktoken) of our first agent request and object list against a
SORT3D-style full object list (all objects, decimetre grid rows, y negated, raw largest-face floats).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path
from typing import Any

from .config import LLMConfigError, load_config


def _parse_sets(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for it in items:
        if "=" not in it:
            raise SystemExit(f"error: --set expects key=value, got {it!r}")
        k, v = it.split("=", 1)
        try:
            out[k.strip()] = json.loads(v)
        except json.JSONDecodeError:
            out[k.strip()] = v
    return out


def cmd_bench(a: argparse.Namespace) -> int:
    from ..bench.runner import run_ground_bench
    from ..engine import run_program
    from .agent import ground_llm

    overrides = {"base_url": a.base_url, "model": a.model, **_parse_sets(a.set)}
    try:
        cfg = load_config(a.llm_config, overrides=overrides)
    except LLMConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    llm_only = []

    def grounder(scene, st):
        g = ground_llm(scene, st.utterance, cfg)
        r = run_program(scene, g.program).to_dict()
        m = g.meta
        picked = None if m["fallback"] else r.get("target_id")
        llm_only.append(picked is not None and picked == st.target_id)
        r.update(usage=m["usage"], cost_usd=m["cost_usd"], fallback=m["fallback"], filtered_ids=m["filtered_ids"],
                 llm={"model": m["model"], "fallback_reason": m["fallback_reason"], "steps_used": m["steps_used"]})
        return r

    s = run_ground_bench(Path(a.statements), Path(a.scenes), Path(a.out), grounder, engine_name=f"llm:{cfg.model}",
                         sample=a.sample, seed=a.seed, concurrency=a.concurrency, progress=False,
                         abort_after_errors=None)
    keys = ("n", "accuracy", "fallbacks", "filter_recall", "tokens", "cost_usd", "wall_time_s")
    out = {k: s.get(k) for k in keys}
    out["llm_only_accuracy"] = round(100.0 * sum(llm_only) / len(llm_only), 2) if llm_only else None
    out["model_picks"] = (s.get("n") or 0) - (s.get("fallbacks") or 0)
    print(json.dumps(out, indent=1, default=str))
    return 0


def sort3d_style_rows(scene) -> str:
    """SORT3D's object list for every object: [rel_id, name, caption, gx, gy, gz, largest_face] via str()."""
    ox, oy = float(scene.aabb_min[:, 0].min()), float((-scene.aabb_max[:, 1]).min())
    rows = []
    for k in range(scene.n):
        c, s = scene.aabb_center[k], scene.aabb_size[k]
        face = float(max(s[0] * s[1], s[0] * s[2], s[1] * s[2]))
        rows.append([k, scene.labels[k], scene.captions[k] or scene.labels[k], int(math.floor((c[0] - ox) / 0.1)),
                     int(math.floor((-c[1] - oy) / 0.1)), int(math.floor(c[2] / 0.1)), face])
    return str(rows)


def cmd_prompt_size(a: argparse.Namespace) -> int:
    from ..bench.datasets import read_referit3d_csv
    from ..scene.io import load_scene
    from .agent import build_messages, render_objects, tool_definitions
    from .filter import filter_objects
    from .pricing import count_message_tokens, count_text_tokens, tokenizer_name

    sts = [s for s in read_referit3d_csv(a.statements) if s.correct_guess is not False
           and s.mentions_target_class is not False][: a.n]
    tools = tool_definitions("pick_object", a.tool_schema)
    scenes: dict[str, Any] = {}
    rec: dict[str, list[float]] = {k: [] for k in ("req", "req_all", "list", "list_sort3d", "kept", "all", "recall")}
    for st in sts:
        if st.scan_id not in scenes:
            scenes[st.scan_id] = load_scene(Path(a.scenes) / f"{st.scan_id}.json")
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
    print(json.dumps({
        "statements": len(sts), "tokenizer": tokenizer_name(), "tool_schema": a.tool_schema,
        "tools_tokens": count_text_tokens(json.dumps(tools, separators=(",", ":"))),
        "objects_shown_mean": round(m(rec["kept"]), 1), "objects_in_scene_mean": round(m(rec["all"]), 1),
        "filter_recall_label_net_pct": round(100 * m(rec["recall"]), 1),
        "object_list_tokens_ours_mean": round(m(rec["list"]), 1),
        "object_list_tokens_sort3d_style_all_objects_mean": round(m(rec["list_sort3d"]), 1),
        "first_request_tokens_ours_mean": round(m(rec["req"]), 1),
        "first_request_tokens_ours_all_objects_mean": round(m(rec["req_all"]), 1),
    }, indent=1))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sort3d.llm.measure", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("bench", help="grounding benchmark with the LLM engine")
    b.add_argument("--statements", required=True)
    b.add_argument("--scenes", required=True)
    b.add_argument("--out", required=True)
    b.add_argument("--base-url", default=None)
    b.add_argument("--model", default=None)
    b.add_argument("--llm-config", default=None)
    b.add_argument("--sample", type=int, default=50)
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--concurrency", type=int, default=1)
    b.add_argument("--set", action="append", default=[], help="an LLM setting, key=value (JSON values allowed)")
    p = sub.add_parser("prompt-size", help="prompt tokens: ours vs a SORT3D-style full object list")
    p.add_argument("--statements", required=True)
    p.add_argument("--scenes", required=True)
    p.add_argument("--n", type=int, default=100)
    p.add_argument("--tool-schema", choices=["full", "compact"], default="full")
    a = ap.parse_args(argv)
    return cmd_bench(a) if a.cmd == "bench" else cmd_prompt_size(a)


if __name__ == "__main__":
    raise SystemExit(main())
