"""The benchmark harness: records, summary schema, failures, resume after a kill, trials, concurrency."""

from __future__ import annotations

import csv
import json
import os
import statistics
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from sort3d.bench import report
from sort3d.bench.datasets import Statement
from sort3d.bench.runner import (
    BenchError,
    default_grounder,
    read_results,
    resolve_scene_path,
    run_ground_bench,
    summarize,
)
from sort3d.scene.model import make_scene

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SRC = Path(__file__).resolve().parents[1] / "src"

SR3D_COLS = ["scan_id", "target_id", "distractor_ids", "utterance", "stimulus_id", "coarse_reference_type",
             "reference_type", "instance_type", "anchors_types", "anchor_ids", "tokens", "dataset",
             "mentions_target_class", "correct_guess", "is_train"]
REFS = [("closest", "horizontal", "near"), ("left", "allocentric", "left"), ("between", "between", "between")]


def load_fake_scene(path: Path):
    d = json.loads(Path(path).read_text())
    return make_scene(d["scene_id"], [dict(o, center=[o["id"], 0, 0], size=[1, 1, 1]) for o in d["objects"]])


@pytest.fixture()
def bench(tmp_path):
    """Two scans, 24 Sr3D statements (mixed easy/hard, view-dep/indep, three reference types)."""
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    rows = []
    for scan in ("scene0001_00", "scene0002_00"):
        objs = [{"id": i, "label": "chair" if i < 4 else "desk"} for i in range(6)]
        (scenes / f"{scan}.json").write_text(json.dumps({"scene_id": scan, "objects": objs}))
        for k in range(12):
            ref, coarse, word = REFS[k % 3]
            target = k % 4
            n = 2 if k % 2 else 4
            dis = [i for i in range(4) if i != target][: n - 1]
            rows.append([scan, target, str(dis), f"the chair {word} the desk {k}",
                         f"{scan}-chair-{n}-{target}-" + "-".join(map(str, dis)), coarse, ref, "chair",
                         "['desk']", "[4]", str(["the", "chair", word, "the", "desk"]), "sr3d", "True", "True",
                         "False"])
    path = tmp_path / "sr3d.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(SR3D_COLS)
        w.writerows(rows)
    return path, scenes, tmp_path / "out"


def oracle_on_even(scene, st):
    """Correct when the statement's line number is even, else a wrong id."""
    good = int(st.id.split(":")[1]) % 2 == 0
    return {"target_id": st.target_id if good else (st.target_id + 1) % 4, "label": "chair",
            "candidates": [st.target_id], "program": {"steps": [{"op": "pick"}]}, "errors": [], "latency_ms": 1.5}


def _run(bench, grounder=oracle_on_even, **kw):
    path, scenes, out = bench
    kw.setdefault("progress", False)
    return run_ground_bench(path, scenes, out, grounder, engine_name="fake", scene_loader=load_fake_scene, **kw)


def test_summary_schema_and_records(bench):
    s = _run(bench)
    out = bench[2]
    for key in ("n", "accuracy", "accuracy_std", "categories", "counts", "by_reference_type", "latency_ms",
                "engine", "dataset", "statements", "sample", "seed", "trials", "errors", "fallbacks"):
        assert key in s, key
    assert s["n"] == 24 and s["accuracy"] == pytest.approx(50.0) and s["accuracy_std"] is None
    assert s["engine"] == "fake" and s["dataset"] == "sr3d" and s["complete"] is True
    assert set(s["categories"]) == {"easy", "hard", "view_dep", "view_indep"}
    assert s["counts"] == {"easy": 12, "hard": 12, "view_dep": 8, "view_indep": 16}
    assert set(s["by_reference_type"]) == {"closest", "left", "between"}
    assert all(v["n"] == 8 for v in s["by_reference_type"].values())
    assert s["latency_ms"] == {"p50": 1.5, "p95": 1.5, "mean": 1.5}
    assert s["errors"] == 0 and s["scene_loads"] == 2
    assert "tokens" not in s and "filter_recall" not in s
    recs = read_results(out / "results.jsonl")
    assert len(recs) == 24 and len({r["id"] for r in recs}) == 24
    r = next(r for r in recs if r["id"] == "sr3d:2")
    assert r["correct"] is True and r["prediction"] == r["target_id"] and r["program"] == {"steps": [{"op": "pick"}]}
    assert r["categories"] == ["hard", "view_indep"] and r["reference_type"] == "closest" and r["trial"] == 0
    assert json.loads((out / "summary.json").read_text())["accuracy"] == s["accuracy"]
    md = (out / "summary.md").read_text()
    assert "| accuracy (%) | 50.0 |" in md and "| closest | 8 |" in md


def test_category_accuracy_matches_records(bench):
    s = _run(bench)
    recs = read_results(bench[2] / "results.jsonl")
    for cat in ("easy", "hard", "view_dep", "view_indep"):
        sub = [r for r in recs if cat in r["categories"]]
        assert s["categories"][cat] == pytest.approx(100.0 * sum(r["correct"] for r in sub) / len(sub))


def test_failing_statements_recorded_and_run_goes_on(bench):
    def flaky(scene, st):
        if st.target_id == 1:
            raise RuntimeError("engine blew up")
        if st.target_id == 2:
            return "not a dict"
        if st.target_id == 3:
            return {"target_id": "banana"}
        return {"target_id": st.target_id}

    s = _run(bench, flaky)
    recs = read_results(bench[2] / "results.jsonl")
    assert len(recs) == 24
    boom = [r for r in recs if r["target_id"] == 1]
    assert boom and all(r["error"] == "RuntimeError: engine blew up" and r["correct"] is False for r in boom)
    assert all("expected a dict" in r["error"] for r in recs if r["target_id"] == 2)
    assert all("non-integer target_id" in r["error"] for r in recs if r["target_id"] == 3)
    assert s["errors"] == sum(1 for r in recs if r["target_id"] in (1, 2, 3))
    assert s["accuracy"] == pytest.approx(100.0 * sum(r["target_id"] == 0 for r in recs) / 24)


def test_missing_scene_is_an_error_per_statement(bench):
    (bench[1] / "scene0002_00.json").unlink()
    s = _run(bench)
    recs = read_results(bench[2] / "results.jsonl")
    bad = [r for r in recs if r["scan_id"] == "scene0002_00"]
    assert len(bad) == 12 and all(r["error"].startswith("scene: FileNotFoundError") for r in bad)
    assert s["errors"] == 12 and s["n"] == 24


def test_engine_extras_aggregated(bench):
    def llm_like(scene, st):
        return {"target_id": st.target_id, "usage": {"prompt_tokens": 100, "completion_tokens": 10, "cost_usd": 0.01},
                "fallback": st.target_id == 0, "filtered_ids": [st.target_id] if st.target_id != 3 else [0],
                "latency_ms": 10.0 * (1 + st.target_id)}

    s = _run(bench, llm_like)
    assert s["tokens"] == {"prompt": 2400, "completion": 240, "total": 2640}
    assert s["cost_usd"] == pytest.approx(0.24)
    recs = read_results(bench[2] / "results.jsonl")
    assert s["fallbacks"] == sum(r["target_id"] == 0 for r in recs)
    assert s["filter_recall"] == pytest.approx(100.0 * sum(r["target_id"] != 3 for r in recs) / 24)
    assert s["latency_ms"]["mean"] == pytest.approx(sum(10.0 * (1 + r["target_id"]) for r in recs) / 24)


def test_engine_result_shape_with_top_level_cost(bench):
    class Result(dict):  # the engine's GroundResult is a dict subclass
        pass

    def engine_like(scene, st):
        return Result(target_id=st.target_id, trace=[{"big": "x" * 100}], cost_usd=0.5,
                      usage={"requests": 2, "cached_requests": 1, "prompt_tokens": 7, "completion_tokens": 3},
                      llm={"model": "m-1", "fallback": False}, fallback=False, filtered_ids=[st.target_id])

    s = _run(bench, engine_like)
    assert s["cost_usd"] == pytest.approx(12.0) and s["models"] == ["m-1"]
    assert s["tokens"] == {"prompt": 168, "completion": 72, "total": 240, "requests": 48, "cached_requests": 24}
    assert s["filter_recall"] == 100.0 and s["fallbacks"] == 0
    rec = read_results(bench[2] / "results.jsonl")[0]
    assert "trace" not in rec and rec["model"] == "m-1"


def test_sampling_and_trials_mean_std(bench):
    s = _run(bench, sample=8, seed=3, trials=3)
    recs = read_results(bench[2] / "results.jsonl")
    assert s["n"] == 24 and sorted({r["trial"] for r in recs}) == [0, 1, 2]
    assert sorted({r["seed"] for r in recs}) == [3, 4, 5]
    per = [100.0 * sum(r["correct"] for r in recs if r["trial"] == t) / 8 for t in range(3)]
    assert s["accuracy"] == pytest.approx(statistics.mean(per))
    if len(set(per)) > 1:
        assert s["accuracy_std"] == pytest.approx(statistics.stdev(per))
    else:
        assert s["accuracy_std"] == 0.0
    assert [p["accuracy"] for p in s["per_trial"]] == pytest.approx(per)
    md = (bench[2] / "summary.md").read_text()
    assert f"| accuracy (%) | {s['accuracy']:.1f} ± {s['accuracy_std']:.1f} |" in md and "over 3 trials" in md
    # every trial keeps the input mix: 12 easy / 12 hard -> 4 / 4
    for t in range(3):
        assert sum("easy" in r["categories"] for r in recs if r["trial"] == t) == 4


def test_trials_std_known_values(bench):
    seen: dict[str, int] = {}

    def alternating(scene, st):  # the first call of a statement is right, the second wrong
        seen[st.id] = seen.get(st.id, 0) + 1
        return {"target_id": st.target_id if seen[st.id] == 1 else -1}

    s = _run(bench, alternating, trials=2)
    assert s["accuracy"] == pytest.approx(50.0) and s["accuracy_std"] == pytest.approx(statistics.stdev([100, 0]))


def test_limit(bench):
    s = _run(bench, limit=5)
    assert s["n"] == 5 and s["n_planned"] == 5


def test_concurrency_matches_serial(bench, tmp_path):
    def slow(scene, st):
        time.sleep(0.001 * (st.target_id % 3))
        return oracle_on_even(scene, st)

    serial = _run(bench, slow)
    par = _run((bench[0], bench[1], tmp_path / "par"), slow, concurrency=4)
    for key in ("n", "accuracy", "categories", "counts", "by_reference_type", "errors"):
        assert par[key] == serial[key]
    a = {r["id"]: r["correct"] for r in read_results(bench[2] / "results.jsonl")}
    b = {r["id"]: r["correct"] for r in read_results(tmp_path / "par" / "results.jsonl")}
    assert a == b


def test_concurrency_really_overlaps(bench):
    active, peak, lock = [0], [0], threading.Lock()

    def track(scene, st):
        with lock:
            active[0] += 1
            peak[0] = max(peak[0], active[0])
        time.sleep(0.01)
        with lock:
            active[0] -= 1
        return {"target_id": st.target_id}

    _run(bench, track, concurrency=4)
    assert peak[0] > 1


# ----------------------------------------------------------------------------------- resume
KILL_SCRIPT = textwrap.dedent(
    """
    import json, os, sys
    from pathlib import Path
    from sort3d.bench.runner import run_ground_bench
    from sort3d.scene.model import make_scene

    def loader(path):
        d = json.loads(Path(path).read_text())
        return make_scene(d["scene_id"], [dict(o, center=[o["id"], 0, 0], size=[1, 1, 1]) for o in d["objects"]])

    calls = {"n": 0}
    def grounder(scene, st):
        calls["n"] += 1
        if calls["n"] > int(sys.argv[4]):
            os._exit(3)   # hard kill: no cleanup, no summary
        return {"target_id": st.target_id}

    run_ground_bench(Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]), grounder,
                     engine_name="fake", scene_loader=loader, progress=False)
    """
)


def test_resume_after_hard_kill(bench, tmp_path):
    path, scenes, out = bench
    script = tmp_path / "kill.py"
    script.write_text(KILL_SCRIPT)
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, str(script), str(path), str(scenes), str(out), "7"], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 3, proc.stderr
    first = read_results(out / "results.jsonl")
    assert len(first) == 7 and not (out / "summary.json").exists()
    seen = []

    def grounder(scene, st):
        seen.append(st.id)
        return {"target_id": st.target_id}

    s = _run(bench, grounder, resume=True)
    recs = read_results(out / "results.jsonl")
    ids = [r["id"] for r in recs]
    assert len(ids) == 24 and len(set(ids)) == 24
    assert len(seen) == 17 and not set(seen) & {r["id"] for r in first}
    lines = (out / "results.jsonl").read_text().splitlines()
    assert len(lines) == 24  # no duplicate lines appended
    assert s["n"] == 24 and s["accuracy"] == pytest.approx(100.0) and s["complete"] is True and s["resumed"] == 7


def test_keyboard_interrupt_writes_partial_summary_then_resume(bench):
    calls = {"n": 0}

    def interrupting(scene, st):
        calls["n"] += 1
        if calls["n"] == 6:
            raise KeyboardInterrupt
        return {"target_id": st.target_id}

    with pytest.raises(KeyboardInterrupt):
        _run(bench, interrupting)
    out = bench[2]
    partial = json.loads((out / "summary.json").read_text())
    assert partial["n"] == 5 and partial["complete"] is False
    s = _run(bench, lambda scene, st: {"target_id": st.target_id}, resume=True)
    assert s["n"] == 24 and s["complete"] is True
    assert len((out / "results.jsonl").read_text().splitlines()) == 24


def test_truncated_last_line_tolerated_and_repaired(bench):
    _run(bench, limit=10)
    res = bench[2] / "results.jsonl"
    data = res.read_bytes()
    cut = data[: len(data) - 25]  # the 10th line loses its tail (and newline)
    res.write_bytes(cut)
    assert len(read_results(res)) == 9
    s = _run(bench, resume=True, limit=10)
    assert s["n"] == 10
    lines = res.read_text().splitlines()
    assert len(lines) == 10 and all(json.loads(x) for x in lines)


def test_corrupt_middle_line_is_an_error(bench):
    _run(bench, limit=4)
    res = bench[2] / "results.jsonl"
    lines = res.read_text().splitlines()
    lines[1] = lines[1][:10]
    res.write_text("\n".join(lines) + "\n")
    with pytest.raises(BenchError, match="line 2 is corrupt"):
        _run(bench, resume=True, limit=4)


def test_abort_when_everything_fails_then_retry_errors(bench):
    def broken(scene, st):
        raise ImportError("no engine installed")

    with pytest.raises(BenchError, match="first 10 statements all failed.*no engine installed"):
        _run(bench, broken)
    res = bench[2] / "results.jsonl"
    assert len(read_results(res)) == 10
    assert json.loads((bench[2] / "summary.json").read_text())["complete"] is False
    s = _run(bench, lambda scene, st: {"target_id": st.target_id}, resume=True, retry_errors=True)
    recs = read_results(res)
    assert s["n"] == 24 and s["errors"] == 0 and s["accuracy"] == 100.0
    assert len(res.read_text().splitlines()) == 24 and len({r["id"] for r in recs}) == 24


def test_resume_without_retry_keeps_failed_records(bench):
    _run(bench, lambda scene, st: {"target_id": st.target_id} if st.target_id else 1 / 0)
    seen = []
    s = _run(bench, lambda scene, st: seen.append(st.id) or {"target_id": st.target_id}, resume=True)
    assert seen == [] and s["errors"] == 6


@pytest.mark.parametrize("interval,expected", [(0.0, 24), (3600.0, 2)])
def test_fsync_policy(bench, monkeypatch, interval, expected):
    import sort3d.bench.runner as runner_mod

    calls = []
    real = os.fsync
    monkeypatch.setattr(runner_mod.os, "fsync", lambda fd: (calls.append(fd), real(fd))[1])
    _run(bench, fsync_interval_s=interval)
    # strict: one fsync per line; bounded: the first line, then once at close
    assert len(calls) == expected
    with pytest.raises(BenchError, match="fsync_interval_s"):
        _run(bench, fsync_interval_s=-1)


def test_concurrent_run_on_same_folder_refused(bench):
    from sort3d.bench.runner import _lock_output

    bench[2].mkdir(parents=True)
    held = _lock_output(bench[2])
    try:
        with pytest.raises(BenchError, match="another benchmark run"):
            _run(bench)
    finally:
        held.close()
    assert _run(bench)["n"] == 24  # released: runs again


def test_resume_refuses_changed_configuration(bench):
    _run(bench, sample=8, seed=1)
    with pytest.raises(BenchError, match="configuration changed.*seed"):
        _run(bench, sample=8, seed=2, resume=True)


def test_fresh_runs_keep_every_previous_run(bench):
    _run(bench, limit=3)
    _run(bench, limit=2)
    _run(bench, limit=1)
    out = bench[2]
    assert len(read_results(out / "results.jsonl")) == 1
    assert len(read_results(out / "previous" / "run-001" / "results.jsonl")) == 3
    assert len(read_results(out / "previous" / "run-002" / "results.jsonl")) == 2
    assert json.loads((out / "previous" / "run-001" / "run.json").read_text())["limit"] == 3


# ----------------------------------------------------------------------------------- inputs
def test_argument_and_input_errors(bench, tmp_path):
    path, scenes, out = bench
    with pytest.raises(BenchError, match="not found"):
        run_ground_bench(tmp_path / "none.csv", scenes, out, oracle_on_even, engine_name="x", progress=False)
    with pytest.raises(BenchError, match="scenes path not found"):
        run_ground_bench(path, tmp_path / "noscenes", out, oracle_on_even, engine_name="x", progress=False)
    with pytest.raises(BenchError, match="sample must be a positive integer"):
        _run(bench, sample=0)
    with pytest.raises(BenchError, match="concurrency"):
        _run(bench, concurrency=0)
    with pytest.raises(BenchError, match="grounder must be callable"):
        _run(bench, grounder=None)
    bad = tmp_path / "bad.csv"
    bad.write_text("scan_id,target_id,utterance,stimulus_id,instance_type,tokens,reference_type,anchor_ids\n")
    with pytest.raises(BenchError, match="distractor_ids"):
        run_ground_bench(bad, scenes, out, oracle_on_even, engine_name="x", progress=False)


def test_resolve_scene_path(tmp_path):
    native = tmp_path / "scenes"
    native.mkdir()
    (native / "scene0001_00.json").write_text("{}")
    st = Statement(id="sr3d:2", dataset="sr3d", scan_id="scene0001_00", utterance="u", target_id=1,
                   target_label="chair")
    assert resolve_scene_path(st, native) == native / "scene0001_00.json"
    assert resolve_scene_path(st, native / "scene0001_00.json") == native / "scene0001_00.json"
    st.scan_id = "scene0009_00"
    with pytest.raises(FileNotFoundError, match="scene0009_00.json"):
        resolve_scene_path(st, native)
    root = tmp_path / "irefvla"
    folder = root / "ARKitScenes" / "4720"
    folder.mkdir(parents=True)
    iref = Statement(id="irefvla:4720:0:0", dataset="irefvla", scan_id="4720", utterance="u", target_id=1,
                     target_label="chair", scene_path=str(tmp_path / "elsewhere"))
    assert resolve_scene_path(iref, root) == folder  # <root>/<Source>/<scene>
    assert resolve_scene_path(iref, folder) == folder  # the scene folder itself
    iref.scene_path = str(folder)
    assert resolve_scene_path(iref, None) == folder  # next to the statements file


def test_default_grounder_adapts_engine(monkeypatch):
    import types

    calls = []
    fake = types.ModuleType("sort3d.engine")

    def ground(scene, utterance, engine="offline", llm_config=None):
        calls.append((scene.scene_id, utterance, engine, llm_config))
        return {"target_id": 1}

    fake.ground = ground
    monkeypatch.setitem(sys.modules, "sort3d.engine", fake)
    g = default_grounder("llm", llm_config={"model": "m"})
    st = Statement(id="x:1", dataset="nr3d", scan_id="s", utterance="the chair", target_id=1, target_label="chair")
    assert g(make_scene("s", [{"id": 1, "label": "chair", "center": [0, 0, 0], "size": [1, 1, 1]}]), st) == {
        "target_id": 1}
    assert calls == [("s", "the chair", "llm", {"model": "m"})]


def test_default_grounder_missing_engine(monkeypatch):
    monkeypatch.setitem(sys.modules, "sort3d.engine", None)  # makes the import fail
    with pytest.raises(BenchError, match="cannot import sort3d.engine"):
        default_grounder("offline")


def test_report_helpers(bench):
    s = _run(bench)
    md = report.compare_markdown([s, summarize([], {"engine": "empty"})], ["a", "b"])
    assert "| a | sr3d | 24 | 50.0 |" in md and "| b | None | 0 | – |" in md
    assert report.load_summary(bench[2])["n"] == 24
    with pytest.raises(ValueError, match="summary not found"):
        report.load_summary(bench[2] / "nothing")


# ----------------------------------------------------------------------------------- speed
def test_full_sr3d_dev_harness_speed(tmp_path):
    sr3d, scenes = DATA / "referit3d" / "sr3d_dev.csv", DATA / "scannet" / "scenes"
    if not sr3d.exists() or not scenes.exists():
        pytest.skip(f"shared data not available: {sr3d}")

    def loader(path):
        d = json.loads(Path(path).read_text())
        return make_scene(d["scene_id"], [{"id": o["id"], "label": o["label"], "center": o["center"],
                                           "size": o["size"]} for o in d["objects"]])

    t0 = time.perf_counter()
    s = run_ground_bench(sr3d, scenes, tmp_path / "o", lambda sc, st: {"target_id": st.target_id},
                         engine_name="oracle", scene_loader=loader, progress=False)
    elapsed = time.perf_counter() - t0
    assert s["n"] == 4402 and s["accuracy"] == 100.0 and s["scene_loads"] == 64
    assert elapsed < 15.0, f"harness overhead too high: {elapsed:.1f}s"


def test_irefvla_end_to_end_with_real_loader(tmp_path):
    arkit = DATA / "irefvla" / "ARKitScenes" / "47204840" / "47204840_referential_statements.json"
    if not arkit.exists():
        pytest.skip(f"shared data not available: {arkit}")

    def by_nyu_label(scene, st):
        ids = [int(i) for i, lab in zip(scene.ids, scene.nyu_labels, strict=True) if lab == st.target_label]
        return {"target_id": ids[0] if ids else None}

    s = run_ground_bench(arkit, None, tmp_path / "o", by_nyu_label, engine_name="first", progress=False)
    assert s["n"] == 88 and s["errors"] == 0 and s["dataset"] == "irefvla"
    assert s["counts"]["view_dep"] == 0 and s["categories"]["view_dep"] is None
    assert s["counts"]["easy"] + s["counts"]["hard"] == 88
    assert sum(v["n"] for v in s["by_reference_type"].values()) == 88
    # the targets exist in the scene: a first-of-class guess is right for every unique-class target
    recs = read_results(tmp_path / "o" / "results.jsonl")
    assert all(r["correct"] for r in recs if r["n_same_class"] == 1)


def test_nr3d_language_flags(tmp_path):
    nr3d, scenes = DATA / "referit3d" / "nr3d_dev.csv", DATA / "scannet" / "scenes"
    if not nr3d.exists() or not scenes.exists():
        pytest.skip(f"shared data not available: {nr3d}")

    def loader(path):
        d = json.loads(Path(path).read_text())
        return make_scene(d["scene_id"], [{"id": o["id"], "label": o["label"], "center": o["center"],
                                           "size": o["size"]} for o in d["objects"]])

    s = run_ground_bench(nr3d, scenes, tmp_path / "o", lambda sc, st: {"target_id": st.target_id},
                         engine_name="oracle", scene_loader=loader, progress=False, sample=100, seed=0)
    assert s["n"] == 100 and s["n_after_drops"] == 925 and s["dropped"]["correct_guess"] == 75
    assert set(s["by_language_flag"]) <= {"uses_object_lang", "uses_spatial_lang", "uses_color_lang",
                                          "uses_shape_lang"}
    assert s["by_language_flag"]["uses_spatial_lang"]["accuracy"] == 100.0
    # the sample keeps the protocol set's mix (easy 50.9 %: 471 of 925)
    assert s["counts"]["easy"] in (50, 51)
