"""Toolbox oracle benchmark: do the relation tools reproduce Sr3D / IRef-VLA ground truth?

For every statement the *gold* target class and the *gold* anchor ids are given to the tool that
matches the statement's relation; the statement counts as correct when the gold target is ranked
first (or at the statement's ordinal position for IRef-VLA's second/third closest/farthest). This
isolates the geometry of the toolbox from language understanding.

Inputs
- Sr3D / ReferIt3D csv (columns reference_type, instance_type, anchor_ids, target_id, scan_id) with a
  folder of native scene JSON files ``<scan_id>.json``;
- IRef-VLA ``*_referential_statements.json`` with its scene folder (the folder holding the statement
  file and ``<scene>_object_result.csv``), or a folder that contains that scene folder;
- an IRef-VLA ``*_scene_graph.json`` (scenes whose statement file is not shipped): statements are
  derived from its stored relations (see ``read_scene_graph``).

Outputs: ``out/summary.json`` and ``out/results.jsonl`` (one row per statement).
"""

from __future__ import annotations

import csv
import json
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import Sort3DError
from ..scene.model import Scene
from ..toolbox.registry import ToolError, call_tool


class ToolboxBenchError(Sort3DError):
    """A bench input is missing or malformed; the message names the file and the problem."""


# Sr3D reference_type -> (tool, extra args)
SR3D_TOOLS: dict[str, tuple[str, dict[str, Any]]] = {
    "closest": ("order_by_distance", {"order": "closest"}),
    "farthest": ("order_by_distance", {"order": "farthest"}),
    "between": ("find_between", {}),
    "above": ("find_above", {}),
    "below": ("find_below", {}),
    "supported-by": ("find_on", {}),
    "supporting": ("find_supporting", {}),
    "left": ("find_left", {"frame": "intrinsic"}),
    "right": ("find_right", {"frame": "intrinsic"}),
    "front": ("find_in_front_of", {"frame": "intrinsic"}),
    "back": ("find_behind", {"frame": "intrinsic"}),
}

# IRef-VLA relation -> (tool, extra args, rank index of the gold target)
IREF_TOOLS: dict[str, tuple[str, dict[str, Any], int]] = {
    "above": ("find_above", {}, 0),
    "below": ("find_below", {}, 0),
    "on": ("find_on", {}, 0),
    "in": ("find_inside", {}, 0),
    "near": ("find_near", {}, 0),
    "closest": ("order_by_distance", {"order": "closest"}, 0),
    "second_closest": ("order_by_distance", {"order": "closest"}, 1),
    "third_closest": ("order_by_distance", {"order": "closest"}, 2),
    "farthest": ("order_by_distance", {"order": "farthest"}, 0),
    "second_farthest": ("order_by_distance", {"order": "farthest"}, 1),
    "third_farthest": ("order_by_distance", {"order": "farthest"}, 2),
    "between": ("find_between", {}, 0),
}

SR3D_COLUMNS = ("reference_type", "instance_type", "anchor_ids", "target_id", "scan_id")


# ------------------------------------------------------------------------------------ scene loading
def _load_scene(path: Path) -> Scene:
    from ..scene.io import load_scene

    try:
        return load_scene(path, estimate_free=False)
    except ValueError as e:  # SceneFormatError names the file and the field
        raise ToolboxBenchError(f"cannot load scene {path}: {e}") from None


# ------------------------------------------------------------------------------------ statements
def _parse_id_list(text: str, where: str) -> list[int]:
    try:
        v = json.loads(text)
    except (json.JSONDecodeError, TypeError):
        raise ToolboxBenchError(f"{where}: anchor_ids must be a list like [4, 7], got {text!r}") from None
    if not isinstance(v, list) or not all(isinstance(x, int) for x in v):
        raise ToolboxBenchError(f"{where}: anchor_ids must be a list of integers, got {text!r}")
    return v


def read_sr3d(path: Path) -> list[dict[str, Any]]:
    try:
        f = path.open(newline="", encoding="utf-8")
    except OSError as e:
        raise ToolboxBenchError(f"cannot read statements {path}: {e.strerror}") from None
    with f:
        reader = csv.DictReader(f)
        missing = [c for c in SR3D_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise ToolboxBenchError(f"{path}: missing column(s) {', '.join(missing)} (need {', '.join(SR3D_COLUMNS)})")
        rows = []
        for k, r in enumerate(reader):
            where = f"{path}: row {k + 2}"
            try:
                target_id = int(r["target_id"])
            except (TypeError, ValueError):
                raise ToolboxBenchError(f"{where}: target_id must be an integer, got {r['target_id']!r}") from None
            rows.append(
                {
                    "row": k,
                    "scan_id": r["scan_id"],
                    "reference_type": r["reference_type"],
                    "instance_type": r["instance_type"],
                    "anchor_ids": _parse_id_list(r["anchor_ids"], where),
                    "target_id": target_id,
                }
            )
    return rows


def _read_regions(path: Path, what: str, suffix: str) -> tuple[str, dict[str, Any]]:
    """An IRef-VLA per-scene JSON file (statements or scene graph): its scene name (``scene_name``, else
    the file name without ``suffix``) and its ``regions`` mapping."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise ToolboxBenchError(f"cannot read {what} {path}: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise ToolboxBenchError(f"{path}: not valid JSON ({e.msg} at line {e.lineno})") from None
    if not isinstance(data, dict) or not isinstance(data.get("regions"), dict):
        raise ToolboxBenchError(f"{path}: expected an object with a 'regions' mapping")
    return str(data.get("scene_name") or path.name.replace(suffix, "")), data["regions"]


def read_irefvla(path: Path) -> tuple[str, list[dict[str, Any]]]:
    scene_name, regions = _read_regions(path, "statements", "_referential_statements.json")
    rows: list[dict[str, Any]] = []
    for rid, sentences in regions.items():
        if not isinstance(sentences, dict):
            raise ToolboxBenchError(f"{path}: region {rid} must map sentences to entry lists")
        for sentence, entries in sentences.items():
            if not isinstance(entries, list) or not entries or not isinstance(entries[0], dict):
                raise ToolboxBenchError(f"{path}: region {rid}, {sentence!r}: expected a non-empty entry list")
            entry = entries[0]  # the IRef-VLA dataloader keeps the first entry per sentence
            where = f"{path}: region {rid}, {sentence!r}"
            try:
                anchors = entry["anchors"]
                anchor_ids = [int(anchors[k]["index"]) for k in ("anchor_1", "anchor_2") if k in anchors]
                rows.append(
                    {
                        "row": len(rows),
                        "scan_id": scene_name,
                        "region_id": int(rid),
                        "sentence": sentence,
                        "reference_type": str(entry["relation"]),
                        "instance_type": str(entry["target_class"]),
                        "anchor_ids": anchor_ids,
                        "target_id": int(entry["target_index"]),
                    }
                )
            except (KeyError, TypeError, ValueError) as err:
                raise ToolboxBenchError(f"{where}: bad or missing field ({err})") from None
    return scene_name, rows


_STRUCTURES = {"wall", "floor", "ceiling"}
_UNIQUE_BINARY = {"above", "below", "on", "in", "near"}


def read_scene_graph(path: Path) -> tuple[str, list[dict[str, Any]]]:
    """Statements derived from an IRef-VLA ``*_scene_graph.json`` (for scenes without a statement file).

    Every stored (relation, anchor, target) becomes a statement, as IRef-VLA's generator would phrase
    it without attributes: wall / floor / ceiling never take part; a binary relation (above, below,
    on, in, near) is kept only when the target is the only object of its class in that relation
    with that anchor; a between triple only when no other object of the target's class is between
    objects of the same two classes. Ordinal relations are kept as stored.
    """
    scene_name, regions = _read_regions(path, "scene graph", "_scene_graph.json")
    rows: list[dict[str, Any]] = []

    def add(rid, rel, target, cls, anchors):
        rows.append({"row": len(rows), "scan_id": scene_name, "region_id": int(rid), "reference_type": rel,
                     "instance_type": cls, "anchor_ids": anchors, "target_id": target})

    for rid, reg in regions.items():
        try:
            cls = {int(o["object_id"]): str(o["nyu_label"]) for o in reg.get("objects", [])}
            rels = reg.get("relationships", {})
            for rel in IREF_TOOLS:
                table = rels.get(rel) or {}
                if rel == "between":
                    for t, pairs in sorted(table.items(), key=lambda kv: int(kv[0])):
                        t = int(t)
                        for a, b in pairs:
                            a, b = int(a), int(b)
                            if _STRUCTURES & {cls[t], cls[a], cls[b]}:
                                continue
                            key = {cls[a], cls[b]}
                            rival = any(
                                int(o) != t and cls[int(o)] == cls[t]
                                and any({cls[int(p)], cls[int(q)]} == key for p, q in ps)
                                for o, ps in table.items()
                            )
                            if not rival:
                                add(rid, rel, t, cls[t], [a, b])
                    continue
                for a, ts in sorted(table.items(), key=lambda kv: int(kv[0])):
                    a = int(a)
                    ts = [int(x) for x in ts]
                    for t in ts:
                        if cls[t] in _STRUCTURES or cls[a] in _STRUCTURES:
                            continue
                        if rel in _UNIQUE_BINARY and sum(cls[x] == cls[t] for x in ts) > 1:
                            continue
                        add(rid, rel, t, cls[t], [a])
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            raise ToolboxBenchError(f"{path}: region {rid}: bad or missing field ({err})") from None
    return scene_name, rows


# ------------------------------------------------------------------------------------ evaluation
def _evaluate(scene: Scene, st: dict[str, Any], dataset: str) -> dict[str, Any]:
    rtype = st["reference_type"]
    out = {**st, "tool": None, "predicted": None, "correct": False, "error": None}
    if dataset == "sr3d":
        if rtype not in SR3D_TOOLS:
            out["error"] = f"unknown reference_type {rtype!r}"
            return out
        tool, extra = SR3D_TOOLS[rtype]
        index = 0
        mask = np.array([lab == st["instance_type"] for lab in scene.labels], dtype=bool)
    else:
        if rtype not in IREF_TOOLS:
            out["error"] = f"unknown relation {rtype!r}"
            return out
        tool, extra, index = IREF_TOOLS[rtype]
        mask = np.array([lab == st["instance_type"] for lab in scene.nyu_labels], dtype=bool)
        if scene.region_ids is not None:
            mask &= np.asarray(scene.region_ids) == st["region_id"]
    out["tool"] = tool
    targets = [int(i) for i in scene.ids[mask]]
    anchors = st["anchor_ids"]
    if not targets:
        out["error"] = f"no object of class {st['instance_type']!r} in the scene"
        return out
    if tool == "find_between":
        if len(anchors) != 2:
            out["error"] = f"between needs 2 anchor ids, got {anchors}"
            return out
        args = {"target": targets, "anchor_a": [anchors[0]], "anchor_b": [anchors[1]]}
    else:
        if not anchors:
            out["error"] = "no anchor ids"
            return out
        args = {"target": targets, "anchor": list(anchors)}
    args.update(extra)
    try:
        res = call_tool(scene, tool, args)
    except ToolError as e:
        out["error"] = str(e)
        return out
    if len(res.ids) > index:
        out["predicted"] = int(res.ids[index])
    out["correct"] = out["predicted"] == st["target_id"]
    return out


def _summary(results: list[dict[str, Any]], dataset: str, statements: Path, scenes: Path, secs: float) -> dict:
    by: dict[str, list[bool]] = defaultdict(list)
    for r in results:
        by[r["reference_type"]].append(bool(r["correct"]))
    n = len(results)
    acc = 100.0 * sum(r["correct"] for r in results) / n if n else 0.0
    errors = Counter(r["error"].split(":")[0] for r in results if r["error"])
    return {
        "n": n,
        "accuracy": round(acc, 2),
        "by_reference_type": {
            k: {"n": len(v), "accuracy": round(100.0 * sum(v) / len(v), 2)} for k, v in sorted(by.items())
        },
        "n_errors": int(sum(errors.values())),
        "errors": dict(errors.most_common(10)),
        "dataset": dataset,
        "statements": str(statements),
        "scenes": str(scenes),
        "seconds": round(secs, 2),
    }


def _iref_scene_folder(scenes: Path, statements: Path, scene_name: str) -> Path:
    for cand in (scenes, scenes / scene_name, statements.parent):
        if cand.is_dir() and any(cand.glob("*_object_result.csv")):
            return cand
    raise ToolboxBenchError(
        f"{scenes}: no IRef-VLA scene folder for {scene_name!r} (expected *_object_result.csv in it or in "
        f"{scenes / scene_name})"
    )


def run_toolbox_bench(statements: Path, scenes: Path, out: Path, progress: bool = True) -> dict:
    """Run the oracle bench; write ``out/summary.json`` and ``out/results.jsonl``; return the summary.

    ``statements``: an Sr3D csv (with ``scenes`` = folder of ``<scan_id>.json``) or an IRef-VLA
    ``*_referential_statements.json`` (with ``scenes`` = its scene folder or a folder containing it).
    Raises ToolboxBenchError with a clear message for a missing or malformed input.
    """
    statements, scenes, out = Path(statements), Path(scenes), Path(out)
    if not statements.is_file():
        raise ToolboxBenchError(f"statements file {statements} does not exist")
    if not scenes.exists():
        raise ToolboxBenchError(f"scenes path {scenes} does not exist")
    t0 = time.perf_counter()
    results: list[dict[str, Any]] = []
    if statements.suffix.lower() == ".csv":
        dataset = "sr3d"
        rows = read_sr3d(statements)
        if not scenes.is_dir():
            raise ToolboxBenchError(f"scenes path {scenes} must be a folder of <scan_id>.json files")
        by_scan: dict[str, list[dict]] = defaultdict(list)
        for r in rows:
            by_scan[r["scan_id"]].append(r)
        done = 0
        for scan_id in sorted(by_scan):
            p = scenes / f"{scan_id}.json"
            if not p.is_file():
                for r in by_scan[scan_id]:
                    results.append({**r, "tool": None, "predicted": None, "correct": False,
                                    "error": f"scene file {p} not found"})
                continue
            scene = _load_scene(p)
            for r in by_scan[scan_id]:
                results.append(_evaluate(scene, r, dataset))
            done += len(by_scan[scan_id])
            if progress:
                print(f"\r[toolbox bench] {done}/{len(rows)} statements", end="", file=sys.stderr, flush=True)
        if progress:
            print(file=sys.stderr)
        results.sort(key=lambda r: r["row"])
    elif statements.name.endswith(".json"):
        if statements.name.endswith("_scene_graph.json"):
            dataset = "irefvla-scene-graph"
            scene_name, rows = read_scene_graph(statements)
        else:
            dataset = "irefvla"
            scene_name, rows = read_irefvla(statements)
        scene = _load_scene(_iref_scene_folder(scenes, statements, scene_name))
        for r in rows:
            results.append(_evaluate(scene, r, dataset))
    else:
        raise ToolboxBenchError(
            f"{statements}: unknown statements format (expected an Sr3D .csv, an IRef-VLA "
            f"*_referential_statements.json or an IRef-VLA *_scene_graph.json)"
        )
    summary = _summary(results, dataset, statements, scenes, time.perf_counter() - t0)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        with (out / "results.jsonl").open("w", encoding="utf-8") as f:
            for r in results:
                f.write(json.dumps(r) + "\n")
    except OSError as e:
        raise ToolboxBenchError(f"cannot write results to {out}: {e.strerror}") from None
    if progress:
        print(f"[toolbox bench] {dataset}: {summary['n']} statements, accuracy {summary['accuracy']:.2f}%",
              file=sys.stderr)
    return summary


__all__ = ["ToolboxBenchError", "run_toolbox_bench", "read_sr3d", "read_irefvla", "read_scene_graph"]
