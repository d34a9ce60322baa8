"""The grounding benchmark harness: engine-agnostic, resumable, crash-safe.

``run_ground_bench(statements, scenes, out, grounder, engine_name=...)`` reads a statements file
(Nr3D / Sr3D csv or IRef-VLA JSON, auto-detected), applies the protocol (``sort3d.bench.protocol``),
calls ``grounder(scene, statement) -> dict`` for every planned statement and writes

- ``out/results.jsonl``: one JSON line per statement, flushed and fsynced line by line;
- ``out/run.json``: the run configuration (checked on resume);
- ``out/summary.json``, ``out/summary.md`` and ``out/summary.html`` (``sort3d.bench.report``; the HTML
  links each failure to a viewer page in ``out/viewer/``).

The grounder's dict uses the engine API keys (``target_id``, ``label``, ``candidates``, ``program``,
``errors``, ``latency_ms`` and optionally ``usage``, ``fallback``, ``filtered_ids``). The harness never
knows which engine it runs.
"""

from __future__ import annotations

import dataclasses
import json
import os
import queue
import sys
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from sort3d.bench import report
from sort3d.bench.datasets import DatasetError, Statement, detect_dataset, load_statements
from sort3d.bench.protocol import CATEGORIES, SPLIT_CATEGORIES, mean_std, prepare, trial_samples
from sort3d.scene.limits import check_regular_file
from sort3d.scene.model import Scene

from ..errors import Sort3DError

__all__ = [
    "BenchError",
    "BenchInputError",
    "Grounder",
    "SceneCache",
    "as_result_dict",
    "default_grounder",
    "read_results",
    "resolve_scene_path",
    "run_ground_bench",
    "summarize",
]

Grounder = Callable[[Scene, Statement], dict]
RESULTS = "results.jsonl"
SUMMARY_JSON = "summary.json"
RUN_JSON = "run.json"
_CONFIG_KEYS = ("statements", "scenes", "dataset", "engine", "sample", "seed", "trials", "limit", "false_statements",
                "engine_settings")
PREVIOUS = "previous"  # earlier runs in the same --out are kept here, never deleted
_MAX_CANDIDATES = 10


class BenchError(Sort3DError):
    """A benchmark cannot start or resume (bad arguments, missing inputs, inconsistent outputs)."""


BenchInputError = BenchError  # the name the CLI catches


# ---------------------------------------------------------------------------------- scenes
def resolve_scene_path(st: Statement, scenes: Path | None) -> Path:
    """Where the scene of ``st`` lives.

    - ``scenes`` is a file: that file for every statement (a single-scene benchmark);
    - ReferIt3D: ``<scenes>/<scan_id>.json`` (else a folder ``<scenes>/<scan_id>``);
    - IRef-VLA: ``<scenes>`` itself when it is named ``<scan_id>``, ``<scenes>/<scan_id>`` or
      ``<scenes>/<Source>/<scan_id>``, else the folder that holds the statements file.
    Raises FileNotFoundError naming the paths tried.
    """
    _check_scan_id(st.scan_id)
    tried: list[Path] = []
    if scenes is not None:
        scenes = Path(scenes)
        if scenes.is_file():
            return scenes
        if scenes.name == st.scan_id:  # the scene folder itself
            tried.append(scenes)
        tried += [scenes / f"{st.scan_id}.json", scenes / st.scan_id]
        if st.dataset == "irefvla":
            tried += sorted(p for p in scenes.glob(f"*/{st.scan_id}") if p.is_dir())
    if st.scene_path:
        tried.append(Path(st.scene_path))
    for p in tried:
        if p.exists():
            return p
    raise FileNotFoundError(
        f"scene {st.scan_id!r} not found (tried {', '.join(str(p) for p in tried) or 'nothing: no scenes path'})"
    )


def _check_scan_id(scan_id: str) -> None:
    """A scan id names a file or folder *inside* the scenes folder: no path separators, no ``..``, no
    absolute path, no control characters."""
    bad = (
        not scan_id
        or scan_id in (".", "..")
        or any(c in scan_id for c in "/\\\0*?[]")
        or Path(scan_id).is_absolute()
        or any(ord(c) < 32 for c in scan_id)
        or len(scan_id) > 200
    )
    if bad:
        raise ValueError(
            f"scan_id {scan_id[:80]!r} is not a plain scene name (no '/', '\\', '..', wildcards or absolute paths); "
            "refusing to look for its scene outside the scenes folder"
        )


class SceneCache:
    """A thread-safe LRU of loaded scenes keyed by path; load failures are cached too."""

    def __init__(self, loader: Callable[[Path], Scene], maxsize: int = 32):
        self.loader = loader
        self.maxsize = max(1, int(maxsize))
        self._data: OrderedDict[str, Scene | Exception] = OrderedDict()
        self._lock = threading.Lock()
        self._key_locks: dict[str, threading.Lock] = {}
        self.loads = 0
        self.load_ms = 0.0

    def get(self, path: Path) -> Scene:
        key = str(path)
        with self._lock:
            if key in self._data:
                self._data.move_to_end(key)
                hit = self._data[key]
                if isinstance(hit, Exception):
                    raise hit
                return hit
            klock = self._key_locks.setdefault(key, threading.Lock())
        with klock:  # one loader per scene even with many threads
            with self._lock:
                if key in self._data:
                    hit = self._data[key]
                    if isinstance(hit, Exception):
                        raise hit
                    return hit
            t0 = time.perf_counter()
            try:
                value: Scene | Exception = self.loader(path)
            except Exception as e:  # noqa: BLE001 - recorded per statement
                value = e
            with self._lock:
                self.loads += 1
                self.load_ms += (time.perf_counter() - t0) * 1000.0
                self._data[key] = value
                self._data.move_to_end(key)
                while len(self._data) > self.maxsize:
                    self._data.popitem(last=False)
        if isinstance(value, Exception):
            raise value
        return value


def _default_loader() -> Callable[[Path], Scene]:
    try:
        from sort3d.scene.io import load_scene
    except ImportError as e:
        raise BenchError(f"cannot load scenes: sort3d.scene.io.load_scene is unavailable ({e})") from None
    return load_scene


# ---------------------------------------------------------------------------------- grounder
def default_grounder(engine: str = "offline", llm_config: Any = None) -> Grounder:
    """Adapt ``sort3d.engine.ground(scene, utterance, engine=..., llm_config=...)`` to a grounder."""
    try:
        from sort3d.engine import ground
    except ImportError as e:
        raise BenchError(f"engine {engine!r} is unavailable: cannot import sort3d.engine ({e})") from None

    def grounder(scene: Scene, st: Statement) -> dict:
        return as_result_dict(ground(scene, st.utterance, engine=engine, llm_config=llm_config))

    grounder.__name__ = f"ground_{engine}"
    return grounder


# ---------------------------------------------------------------------------------- records
def _jsonable(obj: Any, depth: int = 0) -> Any:
    if depth > 40:
        return str(obj)
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, np.generic):
        return _jsonable(obj.item(), depth + 1)
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist(), depth + 1)
    if hasattr(obj, "model_dump"):
        try:
            return _jsonable(obj.model_dump(mode="json"), depth + 1)
        except Exception:  # noqa: BLE001
            return str(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _jsonable(dataclasses.asdict(obj), depth + 1)
    if isinstance(obj, dict):
        return {str(k): _jsonable(v, depth + 1) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [_jsonable(v, depth + 1) for v in obj]
    return str(obj)


def _as_id(value: Any) -> int | None:
    if value is None or isinstance(value, bool):
        return None
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, str) and value.strip().lstrip("-").isdigit():
        return int(value.strip())
    raise ValueError(f"engine returned a non-integer target_id {value!r}")


def _base_record(st: Statement, trial: int, seed: int, index: int) -> dict:
    rec = {
        "id": st.id,
        "trial": trial,
        "seed": seed,
        "index": index,
        "dataset": st.dataset,
        "scan_id": st.scan_id,
        "utterance": st.utterance,
        "target_id": st.target_id,
        "target_label": st.target_label,
        "prediction": None,
        "correct": False,
        "categories": st.categories,
        "hard": st.hard,
        "view_dep": st.view_dep,
        "n_same_class": st.n_same_class,
        "reference_type": st.reference_type,
        "error": None,
    }
    if st.flags:
        rec["flags"] = dict(st.flags)
    if st.variant is not None:
        rec["variant"] = st.variant
        rec["expect"] = st.expect
    return rec


_RESULT_KEYS = ("target_id", "label", "candidates", "program", "errors", "latency_ms", "usage", "cost_usd",
                "fallback", "filtered_ids", "llm")


def as_result_dict(result: Any) -> Any:
    """The engine-API dict of a grounder result: a dict as is; a result object with ``to_dict()`` (the
    engine's ``GroundResult``) by it; another dataclass by its attributes; else unchanged."""
    if isinstance(result, dict) or result is None:
        return result
    to_dict = getattr(result, "to_dict", None)
    if callable(to_dict):
        d = to_dict()
        if isinstance(d, dict):
            return d
    if dataclasses.is_dataclass(result) and not isinstance(result, type):
        return {k: getattr(result, k) for k in _RESULT_KEYS if hasattr(result, k)}
    return result


def _unconfirmed_relation(rec: dict) -> bool:
    from ..language.verdict import UNCONFIRMED_RELATION

    return any(UNCONFIRMED_RELATION in str(n) for n in rec.get("verdict_notes") or [])


def _fill_from_result(rec: dict, st: Statement, result: Any, wall_ms: float) -> None:
    rec["wall_ms"] = round(wall_ms, 3)
    result = as_result_dict(result)
    if not isinstance(result, dict):
        rec["error"] = f"grounder returned {type(result).__name__}, expected a dict"
        rec["latency_ms"] = round(wall_ms, 3)
        return
    try:
        pred = _as_id(result.get("target_id"))
    except ValueError as e:
        pred = None
        rec["error"] = str(e)
    rec["prediction"] = pred
    status = result.get("status")
    rec["status"] = str(status) if status in ("found", "not_found", "ambiguous") else (
        "found" if pred is not None else "not_found")
    if st.expect == "not_found":
        # a false statement: right only when the engine says the object is not there
        rec["correct"] = rec["status"] == "not_found"
    else:
        rec["correct"] = pred is not None and pred == int(st.target_id)
    if result.get("label") is not None:
        rec["label"] = str(result["label"])
    if result.get("mismatches"):
        rec["mismatch_kinds"] = sorted({str(m.get("kind")) for m in result["mismatches"] if isinstance(m, dict)})
    if result.get("verdict_notes"):
        rec["verdict_notes"] = [str(n)[:300] for n in list(result["verdict_notes"])[:5]]
    cands = result.get("candidates")
    if cands:
        rec["candidates"] = _jsonable(list(cands)[:_MAX_CANDIDATES])
    if result.get("program") is not None:
        rec["program"] = _jsonable(result["program"])
    errs = result.get("errors")
    if errs:
        rec["engine_errors"] = [str(e) for e in (errs if isinstance(errs, (list, tuple)) else [errs])]
    lat = result.get("latency_ms")
    rec["latency_ms"] = round(float(lat), 3) if isinstance(lat, (int, float)) and np.isfinite(lat) else round(wall_ms, 3)
    if isinstance(result.get("usage"), dict):
        rec["usage"] = _jsonable(result["usage"])
    cost = result.get("cost_usd")
    if isinstance(cost, (int, float)) and not isinstance(cost, bool) and np.isfinite(cost):
        rec["cost_usd"] = float(cost)
    llm = result.get("llm")
    if isinstance(llm, dict) and llm.get("model"):
        rec["model"] = str(llm["model"])
    if "fallback" in result:
        rec["fallback"] = bool(result["fallback"])
        if rec["fallback"]:
            # every fallback keeps its reason (timeout, step_limit, auth, connection, invalid_reply, ...)
            reason = result.get("fallback_reason")
            if reason is None and isinstance(llm, dict):
                reason = llm.get("fallback_reason")
            rec["fallback_reason"] = str(reason) if reason else "unknown"
            if isinstance(llm, dict) and llm.get("fallback_detail"):
                rec["fallback_detail"] = str(llm["fallback_detail"])[:500]
    hybrid = result.get("hybrid")
    if isinstance(hybrid, dict):
        rec["escalated"] = bool(hybrid.get("escalated"))
        if hybrid.get("why"):
            rec["escalation_why"] = str(hybrid["why"])[:200]
    filtered = result.get("filtered_ids")  # None when the filter did not run: not counted in its recall
    if filtered is not None:
        try:
            ids = {int(i) for i in filtered}
            rec["target_in_filter"] = int(st.target_id) in ids
            rec["n_filtered"] = len(ids)
        except (TypeError, ValueError):
            rec["engine_errors"] = rec.get("engine_errors", []) + ["filtered_ids is not a list of ids"]


# ---------------------------------------------------------------------------------- results file
def read_results(path: Path, repair: bool = False) -> list[dict]:
    """Records of a results.jsonl. A truncated / corrupt *last* line is ignored (and cut off the file
    when ``repair``); a corrupt line elsewhere is an error. Duplicate (id, trial) keep the first."""
    path = Path(path)
    if not path.exists():
        return []
    problem = check_regular_file(path)
    if problem is not None:
        raise BenchError(f"{path}: {problem}")
    data = path.read_bytes()
    records: list[dict] = []
    seen: set[tuple[str, int]] = set()
    good_end = 0
    pos = 0
    lines = data.split(b"\n")
    last_nonempty = max((k for k, raw in enumerate(lines) if raw.strip()), default=-1)
    for k, raw in enumerate(lines):
        end = pos + len(raw) + (1 if k < len(lines) - 1 else 0)
        is_last = k == last_nonempty
        if raw.strip():
            try:
                rec = json.loads(raw)
                if not isinstance(rec, dict) or "id" not in rec:
                    raise ValueError("not a result record")
                complete = k < len(lines) - 1  # the line ended with a newline
            except ValueError:
                rec, complete = None, False
            if rec is None or not complete:
                if is_last:
                    break
                raise BenchError(f"{path}: line {k + 1} is corrupt (not a JSON result record)")
            key = (str(rec["id"]), int(rec.get("trial", 0)))
            if key not in seen:
                seen.add(key)
                records.append(rec)
        pos = end
        good_end = end
    if repair and good_end < len(data):
        with path.open("r+b") as fh:
            fh.truncate(good_end)
            fh.flush()
            os.fsync(fh.fileno())
    return records


class _Writer:
    """Append-only JSONL writer. Every line is flushed to the OS before ``write`` returns, so a killed
    process loses nothing already written; ``fsync`` (durability against an OS crash / power loss) runs
    after a line when the last one is older than ``fsync_interval_s`` (0 = after every line) and on
    close, which bounds its cost on a slow or busy disk."""

    def __init__(self, path: Path, append: bool, fsync_interval_s: float = 0.05):
        self._fh = path.open("a" if append else "w", encoding="utf-8")
        self._lock = threading.Lock()
        self._interval = max(0.0, float(fsync_interval_s))
        self._last_sync = float("-inf")
        self._dirty = False

    def write(self, rec: dict) -> None:
        line = json.dumps(rec, ensure_ascii=False, separators=(",", ":")) + "\n"
        with self._lock:
            self._fh.write(line)
            self._fh.flush()
            self._dirty = True
            now = time.monotonic()
            if now - self._last_sync >= self._interval:
                os.fsync(self._fh.fileno())
                self._last_sync = now
                self._dirty = False

    def close(self) -> None:
        with self._lock:
            if self._dirty:
                self._fh.flush()
                os.fsync(self._fh.fileno())
            self._fh.close()


# ---------------------------------------------------------------------------------- summary
def _pct(num: int, den: int) -> float | None:
    return None if den == 0 else round(100.0 * num / den, 4)


def _categories_of(recs: list[dict]) -> tuple[str, ...]:
    """The protocol categories, plus ScanRefer's unique / multiple when any record has them."""
    if any(c in (r.get("categories") or []) for r in recs for c in SPLIT_CATEGORIES):
        return CATEGORIES + SPLIT_CATEGORIES
    return CATEGORIES


def scanrefer_split(st: Statement, scene: Scene, rec: dict) -> None:
    """ScanRefer: ``unique`` when the target is the only object with its label in the scene, else
    ``multiple`` (added to the record's categories with the count as ``n_same_class``)."""
    if st.dataset != "scanrefer":
        return
    try:
        label = scene.label_of(int(st.target_id))
    except (KeyError, ValueError, IndexError):
        label = None
    label = (label or st.target_label).strip().lower()
    n = sum(1 for lab in scene.labels if str(lab).strip().lower() == label)
    rec["n_same_class"] = n
    rec["categories"] = list(rec.get("categories") or []) + ["unique" if n <= 1 else "multiple"]


def _trial_metrics(recs: list[dict], cats: tuple[str, ...] = CATEGORIES) -> dict:
    n = len(recs)
    per_cat: dict[str, Any] = {}
    for c in cats:
        sub = [r for r in recs if c in (r.get("categories") or [])]
        per_cat[c] = _pct(sum(1 for r in sub if r.get("correct")), len(sub))
    return {"n": n, "accuracy": _pct(sum(1 for r in recs if r.get("correct")), n), "categories": per_cat}


def summarize(records: Iterable[dict], meta: dict | None = None) -> dict:
    """The summary dict (accuracies in percent) over result records; ``meta`` is merged in."""
    recs = sorted(records, key=lambda r: (int(r.get("trial", 0)), int(r.get("index", 0)), str(r.get("id"))))
    # statements whose gold data is broken (e.g. the target id is not in the scene) are reported, not scored
    data_errors = [r for r in recs if r.get("data_error")]
    recs = [r for r in recs if not r.get("data_error")]
    # false statements (IRef-VLA --false-statements) are scored on their own: detection rates
    false_recs = [r for r in recs if r.get("variant")]
    recs = [r for r in recs if not r.get("variant")]
    meta = dict(meta or {})
    trials_present = sorted({int(r.get("trial", 0)) for r in recs})
    cats = _categories_of(recs)
    per_trial = {t: _trial_metrics([r for r in recs if int(r.get("trial", 0)) == t], cats) for t in trials_present}
    acc_mean, acc_std = mean_std([m["accuracy"] for m in per_trial.values()])
    categories, categories_std = {}, {}
    for c in cats:
        m, s = mean_std([pt["categories"][c] for pt in per_trial.values()])
        categories[c] = None if m is None else round(m, 4)
        categories_std[c] = None if s is None else round(s, 4)
    counts = {c: sum(1 for r in recs if c in (r.get("categories") or [])) for c in cats}
    by_type: dict[str, dict] = {}
    for r in recs:
        t = r.get("reference_type")
        if t is None:
            continue
        d = by_type.setdefault(str(t), {"n": 0, "correct": 0})
        d["n"] += 1
        d["correct"] += bool(r.get("correct"))
    by_reference_type = {
        t: {"n": d["n"], "accuracy": _pct(d["correct"], d["n"])} for t, d in sorted(by_type.items())
    }
    by_flag: dict[str, dict] = {}
    for r in recs:
        for k, v in (r.get("flags") or {}).items():
            if v:
                d = by_flag.setdefault(str(k), {"n": 0, "correct": 0})
                d["n"] += 1
                d["correct"] += bool(r.get("correct"))
    lat = np.array([float(r["latency_ms"]) for r in recs if isinstance(r.get("latency_ms"), (int, float))])
    latency = (
        {"p50": None, "p95": None, "mean": None}
        if lat.size == 0
        else {
            "p50": round(float(np.percentile(lat, 50)), 3),
            "p95": round(float(np.percentile(lat, 95)), 3),
            "mean": round(float(lat.mean()), 3),
        }
    )
    summary: dict[str, Any] = {
        "engine": meta.pop("engine", None),
        "dataset": meta.pop("dataset", None),
        "statements": meta.pop("statements", None),
        "sample": meta.pop("sample", None),
        "seed": meta.pop("seed", None),
        "trials": meta.pop("trials", len(trials_present) or 1),
        "n": len(recs),
        "accuracy": None if acc_mean is None else round(acc_mean, 4),
        "accuracy_std": None if acc_std is None else round(acc_std, 4),
        "categories": categories,
        "counts": counts,
        "by_reference_type": by_reference_type,
        "latency_ms": latency,
        "errors": sum(1 for r in recs if r.get("error")),
        "engine_errors": sum(1 for r in recs if r.get("engine_errors")),
        "fallbacks": sum(1 for r in recs if r.get("fallback")),
        "data_errors": len(data_errors),
    }
    statuses = [r.get("status") for r in recs if r.get("status")]
    if statuses:
        right = [r for r in recs if r.get("correct") and r.get("status")]
        wrong = [r for r in recs if not r.get("correct") and r.get("status") and not r.get("error")]
        summary["verdict"] = {
            "status_counts": {k: statuses.count(k) for k in ("found", "not_found", "ambiguous")},
            "found_rate_of_correct": _pct(sum(1 for r in right if r["status"] == "found"), len(right)),
            "wrong_by_status": {k: sum(1 for r in wrong if r["status"] == k) for k in ("found", "not_found", "ambiguous")},
            "false_alarm_rate": _pct(sum(1 for r in recs if r.get("status") not in (None, "found")), len(statuses)),
            # a scan's false relations are notes, not verdicts: how often they would have fired
            "unconfirmed_relation": {"correct": sum(1 for r in right if _unconfirmed_relation(r)),
                                     "wrong": sum(1 for r in wrong if _unconfirmed_relation(r))},
        }
    if false_recs:
        kinds = sorted({str(r["variant"]) for r in false_recs})
        summary["false_statements"] = {
            "n": len(false_recs),
            "detected": _pct(sum(1 for r in false_recs if r.get("status") == "not_found"), len(false_recs)),
            "by_kind": {
                k: {"n": len(sub), "detected": _pct(sum(1 for r in sub if r.get("status") == "not_found"), len(sub))}
                for k in kinds for sub in [[r for r in false_recs if r["variant"] == k]]
            },
            "true_found_rate": _pct(sum(1 for r in recs if r.get("status") == "found"), len(recs)),
        }
    if data_errors:
        summary["data_error_examples"] = [
            {"id": r.get("id"), "scan_id": r.get("scan_id"), "problem": r["data_error"]} for r in data_errors[:20]
        ]
    model_recs = [r for r in recs if "fallback" in r]
    if model_recs:  # an LLM-backed engine: what the model answered vs. what the fallback answered
        own = [r for r in model_recs if not r.get("fallback")]
        summary["n_model"] = len(own)
        summary["accuracy_model"] = _pct(sum(1 for r in own if r.get("correct")), len(own))
        by_reason: dict[str, int] = {}
        for r in model_recs:
            if r.get("fallback"):
                key = str(r.get("fallback_reason") or "unknown")
                by_reason[key] = by_reason.get(key, 0) + 1
        summary["fallbacks_by_reason"] = dict(sorted(by_reason.items()))
        summary["provider_failures"] = sum(1 for r in recs if _provider_failure(r))
    esc = [r for r in recs if "escalated" in r]
    if esc:
        summary["escalated"] = sum(1 for r in esc if r["escalated"])
        summary["escalated_share"] = _pct(summary["escalated"], len(esc))
    if len(per_trial) > 1:
        summary["categories_std"] = categories_std
        summary["per_trial"] = [
            {"trial": t, "n": m["n"], "accuracy": m["accuracy"], "categories": m["categories"]}
            for t, m in per_trial.items()
        ]
    if by_flag:
        summary["by_language_flag"] = {
            k: {"n": d["n"], "accuracy": _pct(d["correct"], d["n"])} for k, d in sorted(by_flag.items())
        }
    chance = [1.0 / r["n_same_class"] for r in recs if isinstance(r.get("n_same_class"), int) and r["n_same_class"] > 0]
    if chance:
        summary["chance_accuracy"] = round(100.0 * sum(chance) / len(chance), 4)
    filt = [bool(r["target_in_filter"]) for r in recs if "target_in_filter" in r]
    if filt:
        summary["filter_recall"] = _pct(sum(filt), len(filt))
        summary["filter_n"] = len(filt)
    usages = [r["usage"] for r in recs if isinstance(r.get("usage"), dict)]

    def total(key: str) -> float:
        vals = (u.get(key) for u in usages)
        return sum(float(v) for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool))

    if usages:
        pt, ct = int(total("prompt_tokens")), int(total("completion_tokens"))
        summary["tokens"] = {"prompt": pt, "completion": ct, "total": pt + ct}
        per = np.array([float(u.get("prompt_tokens") or 0) + float(u.get("completion_tokens") or 0) for u in usages])
        if esc:  # hybrid: statements answered offline cost 0 tokens
            per = np.concatenate([per, np.zeros(max(0, len(recs) - len(usages)))])
        summary["tokens_per_statement"] = {"mean": round(float(per.mean()), 1),
                                           "p95": round(float(np.percentile(per, 95)), 1)}
        for key in ("requests", "cached_requests"):
            if any(key in u for u in usages):
                summary["tokens"][key] = int(total(key))
    costs = [
        float(r["cost_usd"]) if isinstance(r.get("cost_usd"), (int, float))
        else float(r["usage"]["cost_usd"])
        for r in recs
        if isinstance(r.get("cost_usd"), (int, float))
        or (isinstance(r.get("usage"), dict) and isinstance(r["usage"].get("cost_usd"), (int, float)))
    ]
    if costs:
        summary["cost_usd"] = round(sum(costs), 6)
    models = sorted({str(r["model"]) for r in recs if r.get("model")})
    if models:
        summary["models"] = models
    summary.update(meta)
    return summary


def _provider_failure(rec: dict) -> bool:
    """A fallback caused by the provider (server down, key refused, bad reply...), not by the model."""
    if not rec.get("fallback"):
        return False
    from sort3d.llm.provider import PROVIDER_REASONS

    return str(rec.get("fallback_reason")) in PROVIDER_REASONS


# ---------------------------------------------------------------------------------- the run
def _check_config(out: Path, config: dict, resume: bool) -> None:
    run_path = out / RUN_JSON
    if resume and run_path.exists():
        try:
            old = json.loads(run_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise BenchError(f"{run_path}: cannot read the previous run's configuration ({e})") from None
        diff = [k for k in _CONFIG_KEYS if old.get(k) != config.get(k)]
        if diff:
            detail = ", ".join(f"{k}: {old.get(k)!r} -> {config.get(k)!r}" for k in diff)
            raise BenchError(f"cannot resume in {out}: the configuration changed ({detail}); use a new output folder")
    tmp = run_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(config, indent=2), encoding="utf-8")
    os.replace(tmp, run_path)


def _archive_previous(out: Path) -> Path:
    """Move an earlier run's files (results, configuration, summaries) to ``out/previous/run-NNN/``:
    starting a new run in a used folder never deletes earlier results."""
    base = out / PREVIOUS
    base.mkdir(exist_ok=True)
    k = 1
    while (base / f"run-{k:03d}").exists():
        k += 1
    dest = base / f"run-{k:03d}"
    dest.mkdir()
    for name in (RESULTS, RUN_JSON, SUMMARY_JSON, "summary.md", "summary.html"):
        src = out / name
        if src.exists():
            os.replace(src, dest / name)
    return dest


def _validate_args(sample, seed, trials, limit, concurrency, abort_after_errors=None) -> None:
    def pos_int(v, name, allow_none):
        if v is None and allow_none:
            return
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise BenchError(f"{name} must be a positive integer, got {v!r}")

    pos_int(sample, "sample", True)
    pos_int(trials, "trials", False)
    pos_int(limit, "limit", True)
    pos_int(concurrency, "concurrency", False)
    pos_int(abort_after_errors, "abort_after_errors", True)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise BenchError(f"seed must be an integer, got {seed!r}")


def run_ground_bench(
    statements: Path,
    scenes: Path | None,
    out: Path,
    grounder: Grounder,
    *,
    engine_name: str,
    sample: int | None = None,
    seed: int = 0,
    trials: int = 1,
    resume: bool = False,
    limit: int | None = None,
    progress: bool = True,
    concurrency: int = 1,
    scene_loader: Callable[[Path], Scene] | None = None,
    scene_cache_size: int = 64,
    retry_errors: bool = False,
    retry_fallbacks: bool = False,
    false_statements: bool = False,
    abort_after_errors: int | None = 10,
    fsync_interval_s: float = 0.05,
    engine_settings: dict | None = None,
    interrupt_grace_s: float = 2.0,
) -> dict:
    """Run the grounding benchmark and return the summary dict (also written to ``out``).

    ``limit`` keeps the first ``limit`` planned statements of each trial (after sampling).
    ``resume`` skips (statement id, trial) pairs already in ``out/results.jsonl`` (the configuration,
    including ``limit`` and the scenes folder, must be the same); without it an earlier run's files are
    moved to ``out/previous/run-NNN/`` and the run starts afresh. With
    ``retry_errors`` a resume also re-runs the statements whose record has an ``error`` (their old
    lines are removed first); ``retry_fallbacks`` does the same for records the engine answered with
    its fallback. ``abort_after_errors=N`` stops the run with a BenchError when the first N statements
    of this invocation all fail (an error, or a fallback caused by the provider: server down, key
    refused...), so a whole benchmark is not burnt on one setup problem; ``None`` disables the check.
    Each result line is flushed before the next statement starts; ``fsync_interval_s`` bounds how often
    it is also fsynced (0 = after every line). ``engine_settings`` (e.g. the LLM settings that change
    answers) is part of the run configuration: a resume with different ones is refused.
    On Ctrl-C no new statement starts, statements in flight get ``interrupt_grace_s`` seconds to
    finish, every finished result is written with the summary, and KeyboardInterrupt propagates.
    """
    t_start = time.perf_counter()
    _validate_args(sample, seed, trials, limit, concurrency, abort_after_errors)
    if isinstance(fsync_interval_s, bool) or not isinstance(fsync_interval_s, (int, float)) or not (
        fsync_interval_s >= 0
    ):
        raise BenchError(f"fsync_interval_s must be a number >= 0, got {fsync_interval_s!r}")
    if not isinstance(engine_name, str) or not engine_name.strip():
        raise BenchError(f"engine_name must be a non-empty string, got {engine_name!r}")
    if not callable(grounder):
        raise BenchError("grounder must be callable (scene, statement) -> dict")
    if retry_errors and not resume:
        raise BenchError("retry_errors (--retry-errors) re-runs the error records of an earlier run: use it with --resume")
    statements = Path(statements)
    scenes = None if scenes is None else Path(scenes)
    out = Path(out)
    if not statements.exists():
        raise BenchError(f"{statements}: statements file not found")
    if scenes is not None and not scenes.exists():
        raise BenchError(f"{scenes}: scenes path not found")
    try:
        dataset = detect_dataset(statements)
        raw = load_statements(statements, dataset, false_statements=false_statements)
    except DatasetError as e:
        raise BenchError(str(e)) from None
    prepared = prepare(raw)
    if not prepared.statements:
        raise BenchError(f"{statements}: no statement left after the protocol drops {prepared.dropped}")
    plan = trial_samples(prepared.statements, sample, seed, trials)
    tasks: list[tuple[int, int, int, Statement]] = []
    for trial, tseed, chosen in plan:
        if limit is not None:
            chosen = chosen[:limit]
        tasks.extend((trial, tseed, i, st) for i, st in enumerate(chosen))
    loader = scene_loader or _default_loader()

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise BenchError(f"{out}: cannot create the output folder ({e.strerror})") from None
    config = {
        "statements": str(statements.resolve()),
        "scenes": None if scenes is None else str(scenes.resolve()),
        "dataset": dataset,
        "engine": engine_name,
        "sample": sample,
        "seed": seed,
        "trials": trials,
        "limit": limit,
        "false_statements": bool(false_statements),
        "engine_settings": _jsonable(engine_settings) if engine_settings is not None else None,
    }
    try:
        lock = _lock_output(out)
    except OSError as e:
        raise BenchError(f"{out}: cannot write to the output folder ({e.strerror})") from None
    try:
        return _run_locked(
            out, config, resume, (retry_errors, retry_fallbacks), tasks, loader, scene_cache_size, scenes,
            grounder, engine_name, progress, concurrency, abort_after_errors, fsync_interval_s, statements,
            dataset, prepared, sample, seed, trials, limit, t_start, interrupt_grace_s,
        )
    except OSError as e:
        where = e.filename or out
        raise BenchError(
            f"{where}: cannot write the benchmark output ({e.strerror or e}); every result written so far is "
            f"kept in {out / RESULTS}: fix the folder (permissions, free space) and rerun with --resume"
        ) from None
    finally:
        lock.close()


def _lock_output(out: Path):
    """An exclusive lock on ``out/.lock`` for the run's lifetime (released by the OS if the process dies),
    so two runs never append to the same results file."""
    fh = (out / ".lock").open("a+")
    try:
        import fcntl

        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except ImportError:  # not POSIX: no locking available
        pass
    except OSError:
        fh.close()
        raise BenchError(f"{out}: another benchmark run is writing to this folder; wait for it or use another --out") from None
    return fh


def _retry_this(rec: dict, retry_errors: bool, retry_fallbacks: bool) -> bool:
    return (retry_errors and bool(rec.get("error"))) or (retry_fallbacks and bool(rec.get("fallback")))


def _run_locked(
    out, config, resume, retry, tasks, loader, scene_cache_size, scenes, grounder, engine_name, progress,
    concurrency, abort_after_errors, fsync_interval_s, statements, dataset, prepared, sample, seed, trials, limit,
    t_start, interrupt_grace_s,
) -> dict:
    retry_errors, retry_fallbacks = retry
    results_path = out / RESULTS
    if not resume and (results_path.exists() or (out / RUN_JSON).exists()):
        _archive_previous(out)
    _check_config(out, config, resume)
    existing: list[dict] = []
    if resume:
        existing = read_results(results_path, repair=True)
        if any(_retry_this(r, retry_errors, retry_fallbacks) for r in existing):
            existing = [r for r in existing if not _retry_this(r, retry_errors, retry_fallbacks)]
            tmp = results_path.with_name(RESULTS + ".tmp")
            with tmp.open("w", encoding="utf-8") as fh:
                for r in existing:
                    fh.write(json.dumps(r, ensure_ascii=False, separators=(",", ":")) + "\n")
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, results_path)
    done = {(str(r["id"]), int(r.get("trial", 0))) for r in existing}
    todo = [t for t in tasks if (t[3].id, t[0]) not in done]
    # Execute scene by scene (first-appearance order), all trials of a scene together, so each scene
    # loads once per run; records keep their protocol (trial, index), which orders every summary.
    first_seen: dict[str, int] = {}
    for t in todo:
        first_seen.setdefault(t[3].scan_id, len(first_seen))
    todo.sort(key=lambda t: (first_seen[t[3].scan_id], t[0], t[2]))

    cache = SceneCache(loader, scene_cache_size)
    writer = _Writer(results_path, append=resume, fsync_interval_s=fsync_interval_s)
    new_records: list[dict] = []

    def failed(r: dict) -> bool:
        return bool(r.get("error")) or _provider_failure(r)

    def record(rec: dict) -> None:
        writer.write(rec)
        new_records.append(rec)
        if bar:
            bar.advance(rec)
        if abort_after_errors and len(new_records) == abort_after_errors and all(failed(r) for r in new_records):
            last = rec.get("error") or (f"fallback ({rec.get('fallback_reason')}): "
                                        f"{rec.get('fallback_detail') or 'the provider failed'}")
            flags = "--resume --retry-errors" + (" --retry-fallbacks" if any(
                r.get("fallback") for r in new_records) else "")
            raise BenchError(
                f"aborting: the first {abort_after_errors} statements all failed (last: {last}); fix the setup "
                f"and rerun with {flags}"
            )

    def run_one(task: tuple[int, int, int, Statement]) -> dict:
        trial, tseed, index, st = task
        rec = _base_record(st, trial, tseed, index)
        try:
            scene = cache.get(resolve_scene_path(st, scenes))
        except Exception as e:  # noqa: BLE001 - a missing / broken scene fails only its statements
            rec["error"] = f"scene: {type(e).__name__}: {e}"
            rec["latency_ms"] = 0.0
            return rec
        if not bool(np.any(scene.ids == int(st.target_id))):
            # a statement whose gold target is not in its scene cannot be scored: a data error,
            # reported and kept out of the accuracy (not a miss of the engine)
            rec["data_error"] = f"gold target id {st.target_id} is not an object of scene {st.scan_id}"
            rec["latency_ms"] = 0.0
            return rec
        scanrefer_split(st, scene, rec)
        t0 = time.perf_counter()
        try:
            result = grounder(scene, st)
        except Exception as e:  # noqa: BLE001 - recorded, counted incorrect, the run goes on
            rec["error"] = f"{type(e).__name__}: {e}"
            rec["latency_ms"] = round((time.perf_counter() - t0) * 1000.0, 3)
            return rec
        _fill_from_result(rec, st, result, (time.perf_counter() - t0) * 1000.0)
        return rec

    bar = _Progress(len(todo), engine_name) if progress and todo else None
    complete = False
    try:
        if concurrency == 1:
            for task in todo:
                record(run_one(task))
        else:
            _run_parallel(todo, run_one, record, concurrency, interrupt_grace_s)
        complete = True
    finally:
        writer.close()
        if bar:
            bar.close()
        planned = {(t[3].id, t[0]) for t in tasks}
        all_records = read_results(results_path) if resume else existing + new_records
        # the summary covers exactly this run's plan (a resumed file never adds statements outside it)
        all_records = [r for r in all_records if (str(r["id"]), int(r.get("trial", 0))) in planned]
        # a statement counts as done only with a real answer (an error record is to be retried)
        scored = {(str(r["id"]), int(r.get("trial", 0))) for r in all_records if not r.get("error")}
        meta = {
            "engine": engine_name,
            "dataset": dataset,
            "statements": str(statements),
            "sample": sample,
            "seed": seed,
            "trials": trials,
            "limit": limit,
            "n_input": prepared.n_input,
            "n_after_drops": len(prepared.statements),
            "dropped": prepared.dropped,
            "n_planned": len(tasks),
            "complete": complete and planned <= scored,
            "resumed": len(existing),
            "scene_loads": cache.loads,
            "scene_load_s": round(cache.load_ms / 1000.0, 3),
            "wall_time_s": round(time.perf_counter() - t_start, 3),
        }
        summary = summarize(all_records, meta)
        report.write_summary(summary, out)
        _write_html_report(summary, all_records, out, tasks, scenes, cache)
    return summary


def _run_parallel(todo: list, run_one: Callable[[Any], dict], record: Callable[[dict], None], concurrency: int,
                  grace_s: float) -> None:
    """Run ``todo`` on ``concurrency`` daemon worker threads; ``record`` runs in this thread.

    Daemon threads (not a ThreadPoolExecutor, whose exit joins every worker) let Ctrl-C end the run
    promptly: workers take no new task once stopped, finished results are recorded, statements in
    flight get ``grace_s`` seconds, and whatever is still waiting on a slow server is abandoned.
    """
    tasks: queue.Queue = queue.Queue()
    for t in todo:
        tasks.put(t)
    done: queue.Queue = queue.Queue()
    stop = threading.Event()
    busy = [0]
    busy_lock = threading.Lock()

    def worker() -> None:
        while not stop.is_set():
            try:
                task = tasks.get_nowait()
            except queue.Empty:
                return
            with busy_lock:
                busy[0] += 1
            try:
                done.put(("ok", run_one(task)))
            except BaseException as e:  # noqa: BLE001 - handed to the main thread, which stops the run
                stop.set()
                done.put(("exc", e))
            finally:
                with busy_lock:
                    busy[0] -= 1

    threads = [threading.Thread(target=worker, daemon=True, name=f"bench-{k}") for k in range(concurrency)]
    for th in threads:
        th.start()
    remaining = len(todo)
    try:
        while remaining:
            try:
                kind, item = done.get(timeout=0.1)
            except queue.Empty:
                if not any(th.is_alive() for th in threads) and done.empty():
                    break
                continue
            remaining -= 1
            if kind == "exc":
                raise item
            record(item)
    except BaseException:
        stop.set()
        deadline = time.monotonic() + max(0.0, grace_s)
        while time.monotonic() < deadline:
            try:
                kind, item = done.get(timeout=0.05)
            except queue.Empty:
                with busy_lock:
                    if busy[0] == 0 and done.empty():
                        break
                continue
            if kind == "ok":
                try:
                    record(item)
                except BenchError:
                    pass
        raise


def _write_html_report(summary: dict, records: list[dict], out: Path, tasks: list, scenes: Path | None,
                       cache: SceneCache) -> None:
    """summary.html with the failures linked to viewer pages; a problem here never fails the run."""
    first: dict[str, Statement] = {}
    for t in tasks:
        first.setdefault(t[3].scan_id, t[3])

    def scene_for(scan_id: str) -> Scene | None:
        st = first.get(scan_id)
        return None if st is None else cache.get(resolve_scene_path(st, scenes))

    try:
        report.write_summary_html(summary, records, out, scene_for=scene_for)
    except Exception as e:  # noqa: BLE001 - the JSON / Markdown summaries are already written
        print(f"warning: summary.html not written: {type(e).__name__}: {e}", file=sys.stderr)


class _Progress:
    """A rich progress bar on stderr, showing the running accuracy."""

    def __init__(self, total: int, engine: str):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self._engine = engine
        self._n = self._correct = 0
        self._p = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("acc {task.fields[acc]}"),
            TimeRemainingColumn(),
            console=Console(stderr=True),
            transient=False,
        )
        self._p.start()
        self._task = self._p.add_task(engine, total=total, acc="-")

    def advance(self, rec: dict) -> None:
        self._n += 1
        self._correct += bool(rec.get("correct"))
        self._p.update(self._task, advance=1, acc=f"{100.0 * self._correct / self._n:.1f}%")

    def close(self) -> None:
        self._p.stop()
