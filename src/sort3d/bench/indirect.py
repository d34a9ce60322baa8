"""The indirect-request benchmark: requests that name a need, not an object.

The set (``sort3d/bench/data/indirect_requests.jsonl``, built by ``scripts/make_indirect_set.py`` from
ScanNet *train* scans) holds items ``{id, scan_id, utterance, need, group, target_id, expect}``:
``expect == "found"`` items have exactly one object in their scan that serves the need (the answer);
``expect == "not_found"`` items have none, and the right answer is "not found" naming what would
serve. ``group`` is ``seen`` (phrasings that use the curated table's cue words) or ``unseen``
(paraphrases written to avoid them); the two are reported separately.
"""

from __future__ import annotations

import json
import time
from collections import defaultdict
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

from sort3d.bench.datasets import DatasetError
from sort3d.scene.limits import check_regular_file, loads_json
from sort3d.scene.model import Scene

DEFAULT_SET = "bench/data/indirect_requests.jsonl"


def default_set_text() -> str:
    return resources.files("sort3d").joinpath(DEFAULT_SET).read_text(encoding="utf-8")


def read_items(path: Path | None = None) -> list[dict[str, Any]]:
    """The items of an indirect-request set (the bundled one when ``path`` is None)."""
    if path is None:
        text, src = default_set_text(), "bundled indirect_requests.jsonl"
    else:
        problem = check_regular_file(path)
        if problem is not None:
            raise DatasetError(f"{path}: {problem}")
        text, src = Path(path).read_text(encoding="utf-8-sig"), str(path)
    items = []
    for k, line in enumerate(text.splitlines()):
        if not line.strip():
            continue
        try:
            it = loads_json(line)
        except ValueError as e:
            raise DatasetError(f"{src}, line {k + 1}: not JSON ({e})") from None
        if not isinstance(it, dict):
            raise DatasetError(f"{src}, line {k + 1}: an item must be a JSON object")
        for f in ("id", "scan_id", "utterance", "expect"):
            if f not in it:
                raise DatasetError(f"{src}, line {k + 1}: missing field '{f}'")
        if it["expect"] not in ("found", "not_found"):
            raise DatasetError(f"{src}, line {k + 1}: expect must be 'found' or 'not_found'")
        if it["expect"] == "found" and not isinstance(it.get("target_id"), int):
            raise DatasetError(f"{src}, line {k + 1}: a 'found' item needs an integer target_id")
        items.append(it)
    if not items:
        raise DatasetError(f"{src}: no items")
    return items


def score_item(item: dict[str, Any], result: dict[str, Any]) -> dict[str, Any]:
    """One record: the answer, whether it is right, and what the engine said of the intent."""
    status = result.get("status") or ("found" if result.get("target_id") is not None else "not_found")
    intent = result.get("intent") or {}
    if item["expect"] == "found":
        correct = status == "found" and result.get("target_id") == item["target_id"]
    else:
        correct = status == "not_found"
    return {
        "id": item["id"], "scan_id": item["scan_id"], "utterance": item["utterance"], "group": item.get("group"),
        "need": item.get("need"), "expect": item["expect"], "target_id": item.get("target_id"),
        "prediction": result.get("target_id"), "status": status, "correct": bool(correct),
        "intent_need": intent.get("need"), "intent_class": intent.get("object_class"),
        "intent_method": intent.get("method"), "latency_ms": result.get("latency_ms"),
    }


def run_indirect_bench(
    scenes: Path,
    out: Path | None,
    grounder: Callable[[Scene, str], dict[str, Any]],
    *,
    items_path: Path | None = None,
    loader: Callable[[Path], Scene] | None = None,
) -> dict[str, Any]:
    """Run every item and return the summary (written to ``out/summary.json`` with the records)."""
    from sort3d.scene.io import load_scene

    items = read_items(items_path)
    load = loader or load_scene
    cache: dict[str, Scene] = {}
    records = []
    t0 = time.perf_counter()
    for it in items:
        scan = str(it["scan_id"])
        if "/" in scan or "\\" in scan or scan in (".", ".."):
            raise DatasetError(f"{it['id']}: scan_id {scan!r} is not a plain scene name")
        if scan not in cache:
            p = Path(scenes) / f"{scan}.json"
            cache[scan] = load(p)
        records.append(score_item(it, grounder(cache[scan], it["utterance"])))
    by: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        by[f"{r['group']}/{r['expect']}"].append(r)
        by[str(r["group"])].append(r)

    def acc(rs: list[dict[str, Any]]) -> float | None:
        return None if not rs else round(100.0 * sum(r["correct"] for r in rs) / len(rs), 2)

    summary = {
        "n": len(records),
        "accuracy": acc(records),
        "groups": {k: {"n": len(v), "accuracy": acc(v)} for k, v in sorted(by.items())},
        "intent_detected": round(100.0 * sum(1 for r in records if r["intent_need"]) / len(records), 2),
        "wall_time_s": round(time.perf_counter() - t0, 3),
        "failures": [r for r in records if not r["correct"]][:50],
    }
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        with (out / "results.jsonl").open("w", encoding="utf-8") as fh:
            for r in records:
                fh.write(json.dumps(r) + "\n")
    return summary
