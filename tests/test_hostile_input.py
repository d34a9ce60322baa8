"""Regression tests for hostile and careless input (issue 8 §1): each case once gave a traceback, a
hang or a silent wrong answer; now each gives the right answer or one clear error naming the problem."""

from __future__ import annotations

import copy
import csv
import json
import os
import stat
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sort3d.bench.datasets import DatasetError, load_statements
from sort3d.bench.runner import BenchError, read_results, run_ground_bench
from sort3d.cli import app
from sort3d.cli.text import printable, safe
from sort3d.engine import GroundingError, ground
from sort3d.scene import limits
from sort3d.scene.io import SceneFormatError, load_demo_scene, load_scene, scene_from_dict, scene_to_dict

runner = CliRunner()


@pytest.fixture(scope="module")
def demo_doc() -> dict:
    return scene_to_dict(load_demo_scene(), include_free_space=False)


def _cli(*args: str):
    r = runner.invoke(app, list(args))
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in r.output
    return r


def _write(tmp_path: Path, doc: dict, name: str = "scene.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


# ----------------------------------------------------------------------------- loaders: numbers
@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("id", 2**70, "outside the signed 64-bit integer range"),
        ("id", 1e20, "outside the signed 64-bit integer range"),
        ("id", -(2**64), "outside the signed 64-bit integer range"),
        ("region_id", 2**70, "region_id .* outside the signed 64-bit integer range"),
    ],
)
def test_ids_beyond_int64_are_clear_errors(demo_doc, field, value, message):
    doc = copy.deepcopy(demo_doc)
    doc["objects"][0][field] = value
    with pytest.raises(SceneFormatError, match=message):
        scene_from_dict(doc, estimate_free=False)


def test_region_table_id_beyond_int64(demo_doc):
    doc = copy.deepcopy(demo_doc)
    doc["regions"] = [{"id": 2**70, "center": [0, 0, 0], "size": [1, 1, 1]}]
    with pytest.raises(SceneFormatError, match=r"regions\[0\].*64-bit"):
        scene_from_dict(doc, estimate_free=False)


def _scale_all(doc: dict, f) -> dict:
    doc = copy.deepcopy(doc)
    for o in doc["objects"]:
        for k in ("center", "aabb_min", "aabb_max", "size"):
            if k in o:
                o[k] = [f(v) for v in o[k]]
        if "obb" in o:
            o["obb"]["center"] = [f(v) for v in o["obb"]["center"]]
    return doc


@pytest.mark.parametrize("f", [lambda v: 1e308, lambda v: v * 1e300, lambda v: v + 2e5])
def test_extreme_but_finite_coordinates_are_rejected(demo_doc, f):
    with pytest.raises(SceneFormatError, match="outside the accepted range|larger than the accepted"):
        scene_from_dict(_scale_all(demo_doc, f))


def test_free_space_far_away_is_rejected(demo_doc):
    doc = copy.deepcopy(demo_doc)
    doc["free_space"] = [[1e308, -1e308, 0.0], [0.0, 0.0, 0.0]]
    with pytest.raises(SceneFormatError, match=r"free_space\[0\] is outside the accepted coordinate range"):
        scene_from_dict(doc)


def test_integer_too_large_for_a_float(demo_doc):
    doc = copy.deepcopy(demo_doc)
    doc["objects"][0]["center"] = [10**400, 0, 0]
    with pytest.raises(SceneFormatError, match="too large"):
        scene_from_dict(doc)


def test_a_map_at_the_coordinate_limit_still_works(demo_doc):
    """Just inside the range everything (free space, navigation) still answers."""
    shift = limits.MAX_COORD_M - 50.0
    doc = _scale_all(demo_doc, lambda v: v)
    for o in doc["objects"]:
        for k in ("center", "aabb_min", "aabb_max"):
            if k in o:
                o[k][0] += shift
        if "obb" in o:
            o["obb"]["center"][0] += shift
    scene = scene_from_dict(doc)
    res = ground(scene, "go to the sofa", robot_position=[shift + 1.0, 1.0])
    assert res.to_dict()["target_id"] is not None or res.to_dict()["steps"]


def test_long_label_is_rejected_quickly(demo_doc):
    doc = copy.deepcopy(demo_doc)
    doc["objects"][0]["label"] = "a" * 1_000_000
    with pytest.raises(SceneFormatError, match="label has 1000000 characters"):
        scene_from_dict(doc, estimate_free=False)


# ----------------------------------------------------------------------------- loaders: files
def test_deeply_nested_scene_json(tmp_path):
    p = tmp_path / "deep.json"
    p.write_text('{"objects": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(SceneFormatError, match="nested too deeply"):
        load_scene(p)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs POSIX named pipes")
def test_fifo_named_like_a_scene_does_not_hang(tmp_path):
    p = tmp_path / "x.json"
    os.mkfifo(p)
    assert stat.S_ISFIFO(os.stat(p).st_mode)
    with pytest.raises(SceneFormatError, match="not a regular file"):
        load_scene(p)
    r = _cli("scene", str(p))
    assert r.exit_code != 0 and "not a regular file" in r.output


def _irefvla_folder(tmp_path: Path, object_id: str = "1", header_extra: str = "", bom: bool = False) -> Path:
    d = tmp_path / "iref"
    d.mkdir()
    cols = ["object_id", "raw_label", "object_bbox_cx", "object_bbox_cy", "object_bbox_cz", "object_bbox_xlength",
            "object_bbox_ylength", "object_bbox_zlength", "object_bbox_heading"]
    text = ",".join(cols) + header_extra + "\n" + f"{object_id},chair,0,0,0.5,1,1,1,0" + ("," + "x" if header_extra else "") + "\n"
    (d / "s_object_result.csv").write_text(("\ufeff" if bom else "") + text, encoding="utf-8")
    return d


def test_irefvla_object_id_1e30(tmp_path):
    with pytest.raises(SceneFormatError, match="object_id '1e30' is outside the signed 64-bit"):
        load_scene(_irefvla_folder(tmp_path, "1e30"), estimate_free=False)


def test_irefvla_csv_with_bom_and_duplicate_column(tmp_path):
    scene = load_scene(_irefvla_folder(tmp_path, bom=True), estimate_free=False)
    assert scene.labels == ["chair"]
    with pytest.raises(SceneFormatError, match="duplicated column"):
        (tmp_path / "b").mkdir()
        load_scene(_irefvla_folder(tmp_path / "b", header_extra=",raw_label"), estimate_free=False)


# ----------------------------------------------------------------------------- CLI
def test_markup_and_control_characters_in_labels_are_shown_literally(tmp_path, demo_doc):
    doc = copy.deepcopy(demo_doc)
    doc["objects"][0]["label"] = "[/] [bold]odd\x1b[31m"
    r = _cli("scene", str(_write(tmp_path, doc)))
    assert r.exit_code == 0, r.output
    assert "[/] [bold]odd\\x1b[31m" in r.output.replace("\n", "")
    assert "\x1b" not in r.output


def test_bracketed_paths_survive_in_error_messages(tmp_path):
    r = _cli("ground", "--scene", str(tmp_path / "[bold]x[/].json"), "the chair")
    assert r.exit_code != 0
    assert "[bold]x[/].json" in r.output


def test_markup_in_an_utterance_is_not_an_error(tmp_path, demo_doc):
    r = _cli("ground", "--scene", str(_write(tmp_path, demo_doc)), "--explain", "the [/] chair [red]")
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize(("robot", "shown"), [("1e308,1e308", "1e+308"), ("nan,nan", "nan, nan"), ("inf,0", "inf")])
def test_bad_robot_position_is_named(tmp_path, demo_doc, robot, shown):
    r = _cli("ground", "--scene", str(_write(tmp_path, demo_doc)), "--robot", robot, "go to the sofa")
    assert r.exit_code == 2
    assert "robot_position" in r.output and shown in r.output


def test_engine_rejects_far_robot_position():
    with pytest.raises(GroundingError, match="outside the accepted coordinate range"):
        ground(load_demo_scene(), "go to the sofa", robot_position=[1e308, 1e308])


def test_printable_and_safe():
    assert printable("a\x1b[2Jb\x07") == "a\\x1b[2Jb\\x07"
    assert printable("\u202eevil") == "\\u202eevil"  # bidi override is escaped
    assert printable("x" * 600, 10).startswith("x" * 10) and "600 characters" in printable("x" * 600, 10)
    assert safe("[/]") == "\\[/]"


def test_scene_summary_of_a_huge_label_is_fast(tmp_path, demo_doc):
    """The label limit keeps `sort3d scene` from spending minutes in the highlighter."""
    doc = copy.deepcopy(demo_doc)
    doc["objects"][0]["label"] = "b" * (limits.MAX_LABEL_CHARS + 1)
    r = _cli("scene", str(_write(tmp_path, doc)))
    assert r.exit_code == 2 and f"{limits.MAX_LABEL_CHARS} accepted" in r.output


# ----------------------------------------------------------------------------- bench
SR3D_COLS = ["scan_id", "target_id", "distractor_ids", "utterance", "stimulus_id", "coarse_reference_type",
             "reference_type", "instance_type", "anchors_types", "anchor_ids", "tokens", "dataset",
             "mentions_target_class", "correct_guess", "is_train"]


def _sr3d(tmp_path: Path, rows: list[list], name: str = "sr3d.csv", bom: bool = False, cols=SR3D_COLS) -> Path:
    p = tmp_path / name
    with p.open("w", newline="", encoding="utf-8-sig" if bom else "utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        w.writerows(rows)
    return p


def _row(scan: str, target: int, k: int = 0) -> list:
    return [scan, target, "[1]", f"the chair near the desk {k}", f"{scan}-chair-2-{target}-1", "horizontal",
            "closest", "chair", "['desk']", "[4]", "['the', 'chair']", "sr3d", "True", "True", "False"]


@pytest.fixture()
def scenes(tmp_path):
    d = tmp_path / "scenes"
    d.mkdir()
    objs = [{"id": i, "label": "chair" if i < 4 else "desk", "center": [i, 0, 0.5], "size": [0.5, 0.5, 1]}
            for i in range(6)]
    (d / "scene0001_00.json").write_text(json.dumps({"scene_id": "scene0001_00", "objects": objs}))
    return d


def _oracle(scene, st):
    return {"target_id": st.target_id, "errors": [], "latency_ms": 1.0}


def _bench(statements, scenes, out, **kw):
    kw.setdefault("progress", False)
    return run_ground_bench(statements, scenes, out, _oracle, engine_name="fake", **kw)


def test_gold_target_missing_from_scene_is_a_data_error(tmp_path, scenes):
    st = _sr3d(tmp_path, [_row("scene0001_00", 0, 0), _row("scene0001_00", 99, 1)])
    s = _bench(st, scenes, tmp_path / "out")
    assert s["n"] == 1 and s["accuracy"] == 100.0
    assert s["data_errors"] == 1
    assert "gold target id 99" in s["data_error_examples"][0]["problem"]


@pytest.mark.parametrize("scan", ["/etc/passwd", "../outside", "..", "a/../../b", "scene*"])
def test_scan_id_cannot_leave_the_scenes_folder(tmp_path, scenes, scan):
    outside = tmp_path / "outside.json"
    outside.write_text(json.dumps({"scene_id": "x", "objects": [{"id": 0, "label": "chair", "center": [0, 0, 0],
                                                                 "size": [1, 1, 1]}]}))
    st = _sr3d(tmp_path, [_row(scan, 0)])
    s = _bench(st, scenes, tmp_path / "out", abort_after_errors=None)
    recs = read_results(tmp_path / "out" / "results.jsonl")
    assert s["errors"] == 1 and "not a plain scene name" in recs[0]["error"]


def test_duplicated_csv_column_is_refused(tmp_path):
    st = _sr3d(tmp_path, [_row("scene0001_00", 0) + ["x"]], cols=SR3D_COLS + ["utterance"])
    with pytest.raises(DatasetError, match=r"column\(s\) \['utterance'\] more than once"):
        load_statements(st)


def test_csv_with_bom_keeps_its_first_column(tmp_path):
    st = _sr3d(tmp_path, [_row("scene0001_00", 0)], bom=True)
    assert load_statements(st)[0].scan_id == "scene0001_00"


def test_deeply_nested_list_column(tmp_path):
    row = _row("scene0001_00", 0)
    row[2] = "[" * 50_000 + "]" * 50_000
    st = _sr3d(tmp_path, [row])
    with pytest.raises(DatasetError, match="distractor_ids"):
        load_statements(st)


def test_csv_field_beyond_the_csv_module_limit(tmp_path):
    row = _row("scene0001_00", 0)
    row[3] = "chair " * 40_000
    st = _sr3d(tmp_path, [row])
    with pytest.raises(DatasetError, match="field larger than field limit"):
        load_statements(st)


def test_deeply_nested_irefvla_statements(tmp_path):
    p = tmp_path / "x_referential_statements.json"
    p.write_text('{"regions": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(DatasetError, match="nested too deeply"):
        load_statements(p)


@pytest.mark.skipif(sys.platform == "win32" or os.geteuid() == 0, reason="root can write into read-only folders")
def test_read_only_output_folder(tmp_path, scenes):
    st = _sr3d(tmp_path, [_row("scene0001_00", 0)])
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o500)
    try:
        with pytest.raises(BenchError, match="cannot write"):
            _bench(st, scenes, out)
    finally:
        out.chmod(0o700)


def test_output_path_that_is_a_file(tmp_path, scenes):
    st = _sr3d(tmp_path, [_row("scene0001_00", 0)])
    out = tmp_path / "file"
    out.write_text("x")
    with pytest.raises(BenchError, match="cannot create the output folder"):
        _bench(st, scenes, out)


def test_full_disk_while_writing_results(tmp_path, scenes, monkeypatch):
    import errno

    from sort3d.bench import runner as runner_mod

    st = _sr3d(tmp_path, [_row("scene0001_00", k % 4, k) for k in range(3)])
    out = tmp_path / "out"
    path = str(out / "results.jsonl")

    def full(self, rec):
        raise OSError(errno.ENOSPC, "No space left on device", path)

    monkeypatch.setattr(runner_mod._Writer, "write", full)
    with pytest.raises(BenchError, match="No space left on device.*--resume"):
        _bench(st, scenes, out)


def test_results_file_that_is_not_a_regular_file(tmp_path, scenes):
    st = _sr3d(tmp_path, [_row("scene0001_00", 0)])
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.jsonl").symlink_to("/dev/zero")
    with pytest.raises(BenchError, match="not a regular file"):
        _bench(st, scenes, out, resume=True)


def test_resume_checks_limit_and_scenes(tmp_path, scenes):
    st = _sr3d(tmp_path, [_row("scene0001_00", k % 4, k) for k in range(6)])
    out = tmp_path / "out"
    _bench(st, scenes, out, limit=2)
    with pytest.raises(BenchError, match="limit: 2 -> 5"):
        _bench(st, scenes, out, limit=5, resume=True)
    other = tmp_path / "other_scenes"
    other.mkdir()
    with pytest.raises(BenchError, match="scenes"):
        _bench(st, other, out, limit=2, resume=True)
    s = _bench(st, scenes, out, limit=2, resume=True)
    assert s["n"] == 2 and s["complete"]


def test_error_records_do_not_make_a_run_complete(tmp_path, scenes):
    st = _sr3d(tmp_path, [_row("scene0001_00", 0, 0), _row("missing_scan", 0, 1)])
    out = tmp_path / "out"
    s = _bench(st, scenes, out, abort_after_errors=None)
    assert s["errors"] == 1 and not s["complete"]
    s = _bench(st, scenes, out, abort_after_errors=None, resume=True)
    assert not s["complete"]


def test_abort_message_names_real_flags(tmp_path, scenes):
    st = _sr3d(tmp_path, [_row("missing_scan", 0, k) for k in range(3)])
    with pytest.raises(BenchError, match="--resume --retry-errors"):
        _bench(st, scenes, tmp_path / "out", abort_after_errors=3)
    r = _cli("bench", "ground", "--help")
    assert "--retry-errors" in r.output


def test_retry_errors_needs_resume(tmp_path, scenes):
    st = _sr3d(tmp_path, [_row("scene0001_00", 0)])
    with pytest.raises(BenchError, match="with --resume"):
        _bench(st, scenes, tmp_path / "out", retry_errors=True)


# ----------------------------------------------------------------------------- language
def test_last_from_the_left_is_the_rightmost():
    scene = load_demo_scene()
    first = ground(scene, "the first chair from the left").to_dict()["target_id"]
    last = ground(scene, "the last chair from the left").to_dict()["target_id"]
    assert last != first
    assert last == ground(scene, "the first chair from the right").to_dict()["target_id"]


@pytest.mark.parametrize("text", ["the 0th chair", "the -1st chair", "the zeroth chair"])
def test_impossible_ordinals_are_not_silently_the_first(text):
    d = ground(load_demo_scene(), text).to_dict()
    assert d["status"] == "not_found" and "counting starts" in d["mismatches"][0]["detail"]


def test_ordinal_past_the_count():
    d = ground(load_demo_scene(), "the tenth chair from the left").to_dict()
    assert d["status"] == "not_found" and "only 5 chairs" in d["mismatches"][0]["detail"]


def test_broader_word_is_said_and_no_match_is_null():
    scene = scene_from_dict({"scene_id": "x", "objects": [
        {"id": 1, "label": "couch", "center": [0, 0, 0.4], "size": [2, 1, 0.8]},
        {"id": 2, "label": "table", "center": [2, 0, 0.4], "size": [1, 1, 0.8]}]})
    d = ground(scene, "the chair").to_dict()
    assert d["label"] == "couch" and any("taken to cover couch" in n for n in d["verdict_notes"])
    d = ground(scene, "the piano").to_dict()
    assert d["target_id"] is None and d["status"] == "not_found"
