"""CLI tests: ground, demo, bench, tools, scene — through typer's runner (no subprocess)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sort3d.cli import app
from sort3d.scene.io import load_demo_scene, save_scene

runner = CliRunner()
SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="module")
def demo_path(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("scene") / "demo.json"
    save_scene(load_demo_scene(), p)
    return p


def _json(result) -> dict:
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_ground_referring_json(demo_path):
    out = _json(runner.invoke(app, ["ground", "--scene", str(demo_path), "the chair closest to the closet door"]))
    for key in ("target_id", "label", "candidates", "program", "trace"):
        assert key in out
    assert out["label"] == "chair"
    scene = load_demo_scene()
    # the answer is the chair with the smallest box gap to the closet door
    from sort3d.toolbox.registry import call_tool

    r = call_tool(scene, "order_by_distance", {"target": "chair", "anchor": "closet door", "order": "closest"})
    assert out["target_id"] == r.ids[0]
    assert out["candidates"][0]["id"] == out["target_id"]


def test_ground_navigation_steps(demo_path):
    out = _json(runner.invoke(app, ["ground", "--scene", str(demo_path),
                                    "go to the table next to the bookshelf, then to the chair next to the plant"]))
    steps = out["steps"]
    assert [s["command"] for s in steps] == ["go_near", "go_near"]
    scene = load_demo_scene()
    assert scene.label_of(steps[0]["ids"][0]) == "table"
    assert scene.label_of(steps[1]["ids"][0]) == "chair"
    for s in steps:
        wp = s["waypoint"]
        assert {"x", "y", "yaw"} <= set(wp)


def test_ground_go_between(demo_path):
    out = _json(runner.invoke(app, ["ground", "--scene", str(demo_path), "go between the sofa and the tv"]))
    assert out["steps"][0]["command"] == "go_between"
    assert len(out["steps"][0]["ids"]) == 2


def test_ground_explain_is_text(demo_path):
    r = runner.invoke(app, ["ground", "--scene", str(demo_path), "--explain", "the largest plant"])
    assert r.exit_code == 0, r.output
    assert "answer" in r.stdout and "plant" in r.stdout


def test_ground_missing_scene_is_clear_error(tmp_path):
    r = runner.invoke(app, ["ground", "--scene", str(tmp_path / "nope.json"), "the chair"])
    assert r.exit_code == 2
    assert "does not exist" in r.output
    assert "Traceback" not in r.output


def test_ground_bad_scene_file_is_clear_error(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text('{"scene_id": "x", "objects": [{"id": 1, "label": "chair"}]}')
    r = runner.invoke(app, ["ground", "--scene", str(p), "the chair"])
    assert r.exit_code == 2
    assert "bad.json" in r.output
    assert "Traceback" not in r.output


def test_ground_empty_utterance_is_clear_error(demo_path):
    r = runner.invoke(app, ["ground", "--scene", str(demo_path), "   "])
    assert r.exit_code == 2
    assert "Traceback" not in r.output


def test_ground_absent_class_answers_clearly(demo_path):
    out = _json(runner.invoke(app, ["ground", "--scene", str(demo_path), "the piano next to the bed"]))
    assert out["target_id"] is None
    assert any("piano" in e for e in out["errors"])


def test_ground_unknown_engine(demo_path):
    r = runner.invoke(app, ["ground", "--scene", str(demo_path), "--engine", "magic", "the chair"])
    assert r.exit_code == 2 and "unknown engine" in r.output


def test_demo_runs_and_grounds_everything():
    r = runner.invoke(app, ["demo", "--json"])
    assert r.exit_code == 0, r.output
    rows = [json.loads(line) for line in r.stdout.splitlines() if line.strip()]
    assert len(rows) >= 6
    assert all(row["errors"] == [] for row in rows), [row["errors"] for row in rows]
    assert any(row.get("steps") for row in rows)
    assert all(row["target_id"] is not None or row.get("steps") for row in rows)


def test_tools_schema_lists_registry():
    r = runner.invoke(app, ["tools", "--schema"])
    assert r.exit_code == 0
    tools = json.loads(r.stdout)
    names = {t["function"]["name"] for t in tools}
    for n in ("find_near", "find_between", "find_above", "find_below", "order_bottom_to_top",
              "order_smallest_to_largest", "find_objects_near_room_corner", "find_left", "find_right",
              "order_left_to_right"):
        assert n in names
    assert all(t["function"]["parameters"]["type"] == "object" for t in tools)


def test_scene_info(demo_path):
    r = runner.invoke(app, ["scene", str(demo_path)])
    assert r.exit_code == 0 and "objects" in r.stdout


def test_bench_ground_on_synthetic_sr3d(tmp_path, demo_path):
    """End to end: a tiny Sr3D-format csv over the demo scene through `sort3d bench ground`."""
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    scene = load_demo_scene()
    save_scene(scene, scenes / f"{scene.scene_id}.json")
    from sort3d.toolbox.registry import call_tool

    chairs = [int(i) for i, lab in zip(scene.ids, scene.labels, strict=True) if lab == "chair"]
    r = call_tool(scene, "order_by_distance", {"target": "chair", "anchor": "closet door", "order": "closest"})
    target = r.ids[0]
    distractors = [c for c in chairs if c != target]
    anchor = int(r.evidence[0]["anchor_id"])
    header = ("scan_id,target_id,distractor_ids,utterance,stimulus_id,coarse_reference_type,reference_type,"
              "instance_type,anchors_types,anchor_ids,tokens,dataset,mentions_target_class,correct_guess,is_train\n")
    stim = f"{scene.scene_id}-chair-{len(chairs)}-{target}-" + "-".join(map(str, distractors))
    utt = "the chair that is closer to the closet door"
    toks = str(utt.split())
    row = (f'{scene.scene_id},{target},"{distractors}",{utt},{stim},horizontal,closest,chair,'
           f'"[\'closet door\']","[{anchor}]","{toks}",sr3d,True,True,False\n')
    csv = tmp_path / "sr3d.csv"
    csv.write_text(header + row)
    out = tmp_path / "out"
    res = runner.invoke(app, ["bench", "ground", "--statements", str(csv), "--scenes", str(scenes),
                              "--out", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n"] == 1 and summary["accuracy"] == 100.0
    assert set(summary["categories"]) >= {"easy", "hard", "view_dep", "view_indep"}
    assert (out / "results.jsonl").exists()
    # toolbox oracle on the same file
    res = runner.invoke(app, ["bench", "toolbox", "--statements", str(csv), "--scenes", str(scenes),
                              "--out", str(tmp_path / "tb"), "--no-progress"])
    assert res.exit_code == 0, res.output
    tb = json.loads((tmp_path / "tb" / "summary.json").read_text())
    assert tb["n"] == 1 and tb["accuracy"] == 100.0 and "closest" in tb["by_reference_type"]


def test_bench_ground_missing_file_clear_error(tmp_path):
    r = runner.invoke(app, ["bench", "ground", "--statements", str(tmp_path / "x.csv"), "--scenes",
                            str(tmp_path), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "does not exist" in r.output


@pytest.mark.skipif(not (SHARED / "irefvla" / "ARKitScenes" / "47204840").exists(),
                    reason="../shared/data (IRef-VLA sample) not present")
def test_ground_irefvla_folder():
    folder = SHARED / "irefvla" / "ARKitScenes" / "47204840"
    out = _json(runner.invoke(app, ["ground", "--scene", str(folder), "the table closest to the sofa"]))
    assert out["label"] == "table"


# ------------------------------------------------------------------ core refactor (issue 7)
def _option_names(command: str) -> list[str]:
    import typer.main

    group = typer.main.get_command(app)
    cmd = group
    for part in command.split():
        cmd = cmd.commands[part]  # type: ignore[attr-defined]
    return sorted(o for p in cmd.params for o in p.opts if o.startswith("--llm"))


def test_llm_options_are_the_same_on_every_llm_command():
    ground_opts = _option_names("ground")
    assert len(ground_opts) == 14  # --llm-config, 12 settings, --llm-transcript (ground only)
    assert [o for o in ground_opts if o != "--llm-transcript"] == _option_names("bench ground") \
        == _option_names("bench llm-only")


def test_domain_errors_map_to_one_exit_code_and_message(tmp_path):
    bad = tmp_path / "statements.csv"
    bad.write_text("not,a,referit3d,file\n1,2,3,4\n")
    r = runner.invoke(app, ["bench", "ground", "--statements", str(bad), "--scenes", str(tmp_path),
                            "--out", str(tmp_path / "out"), "--no-progress"])
    assert r.exit_code == 2 and "error:" in r.output and "Traceback" not in r.output


def test_bench_prompt_size_is_a_bench_command(tmp_path):
    r = runner.invoke(app, ["bench", "prompt-size", "--statements", str(tmp_path / "missing.csv"),
                            "--scenes", str(tmp_path)])
    assert r.exit_code == 2 and "does not exist" in r.output
    r = runner.invoke(app, ["bench", "--help"])
    assert "prompt-size" in r.output and "llm-only" in r.output
