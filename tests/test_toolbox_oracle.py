"""The toolbox oracle bench (sort3d.bench.toolbox_oracle)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from conftest import box
from sort3d.bench.toolbox_oracle import ToolboxBenchError, run_toolbox_bench

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"

SR3D_HEADER = ["scan_id", "target_id", "reference_type", "instance_type", "anchor_ids", "utterance"]


def _obj(i, label, c, s):
    return box(i, label, c, s, aabb=True)


def _write_scene(folder: Path, scan_id: str, objects: list[dict]) -> None:
    (folder / f"{scan_id}.json").write_text(json.dumps({"scene_id": scan_id, "dataset": "scannet",
                                                         "objects": objects}))


def _write_csv(path: Path, rows: list[list]) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(SR3D_HEADER)
        w.writerows(rows)


@pytest.fixture
def sr3d(tmp_path):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    _write_scene(scenes, "scene_a", [
        _obj(0, "table", [0, 0, 0.4], [1.2, 0.8, 0.8]),
        _obj(1, "chair", [1.0, 0, 0.45], [0.5, 0.5, 0.9]),
        _obj(2, "chair", [3.0, 0, 0.45], [0.5, 0.5, 0.9]),
        _obj(3, "lamp", [0, 0, 0.95], [0.3, 0.3, 0.3]),  # on the table
        _obj(4, "lamp", [3.0, 2.0, 0.95], [0.3, 0.3, 0.3]),
        _obj(5, "end table", [0.9, 0, 0.3], [0.3, 0.3, 0.6]),  # 'end table' is not 'table'
        _obj(6, "door", [6, 0, 1.0], [0.1, 1.0, 2.0]),
        _obj(7, "plant", [4.6, 0, 0.4], [0.4, 0.4, 0.8]),  # between chair 2 and the door
        _obj(8, "plant", [4.6, 3, 0.4], [0.4, 0.4, 0.8]),
    ])
    rows = [
        ["scene_a", 1, "closest", "chair", "[0]", "the chair closest to the table"],
        ["scene_a", 2, "farthest", "chair", "[0]", "the chair farthest from the table"],
        ["scene_a", 3, "supported-by", "lamp", "[0]", "the lamp on the table"],
        ["scene_a", 0, "supporting", "table", "[3]", "the table supporting the lamp"],
        ["scene_a", 7, "between", "plant", "[2, 6]", "the plant between the chair and the door"],
        ["scene_a", 2, "closest", "chair", "[0]", "a wrong gold label: scored as incorrect"],
        ["scene_missing", 1, "closest", "chair", "[0]", "scene file absent"],
    ]
    _write_csv(tmp_path / "st.csv", rows)
    return tmp_path


def test_sr3d_oracle_on_synthetic_rows(sr3d):
    out = sr3d / "out"
    s = run_toolbox_bench(sr3d / "st.csv", sr3d / "scenes", out, progress=False)
    assert s["n"] == 7 and s["dataset"] == "sr3d"
    assert s["accuracy"] == pytest.approx(100 * 5 / 7, abs=0.01)
    assert s["by_reference_type"]["closest"] == {"n": 3, "accuracy": pytest.approx(100 / 3, abs=0.01)}
    assert s["by_reference_type"]["between"]["accuracy"] == 100.0
    assert s["by_reference_type"]["supported-by"]["accuracy"] == 100.0
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 7 and [r["row"] for r in rows] == list(range(7))
    assert rows[0]["predicted"] == 1 and rows[0]["correct"] and rows[0]["tool"] == "order_by_distance"
    assert rows[5]["predicted"] == 1 and not rows[5]["correct"]
    assert "not found" in rows[6]["error"]
    assert json.loads((out / "summary.json").read_text())["n"] == 7


def test_exact_class_matching(sr3d):
    # 'table' must not match the 'end table' (id 5) which is closer to chair 1
    _write_csv(sr3d / "t.csv", [["scene_a", 0, "closest", "table", "[1]", ""]])
    s = run_toolbox_bench(sr3d / "t.csv", sr3d / "scenes", sr3d / "o2", progress=False)
    assert s["accuracy"] == 100.0


def test_bench_input_errors(sr3d, tmp_path):
    with pytest.raises(ToolboxBenchError, match="does not exist"):
        run_toolbox_bench(tmp_path / "nope.csv", sr3d / "scenes", tmp_path / "o", progress=False)
    with pytest.raises(ToolboxBenchError, match="scenes path"):
        run_toolbox_bench(sr3d / "st.csv", tmp_path / "nodir", tmp_path / "o", progress=False)
    bad = tmp_path / "bad.csv"
    bad.write_text("scan_id,target_id\nscene_a,1\n")
    with pytest.raises(ToolboxBenchError, match="missing column"):
        run_toolbox_bench(bad, sr3d / "scenes", tmp_path / "o", progress=False)
    _write_csv(tmp_path / "bad2.csv", [["scene_a", 1, "closest", "chair", "zero", ""]])
    with pytest.raises(ToolboxBenchError, match="anchor_ids"):
        run_toolbox_bench(tmp_path / "bad2.csv", sr3d / "scenes", tmp_path / "o", progress=False)
    _write_csv(tmp_path / "bad3.csv", [["scene_a", "x", "closest", "chair", "[0]", ""]])
    with pytest.raises(ToolboxBenchError, match="target_id"):
        run_toolbox_bench(tmp_path / "bad3.csv", sr3d / "scenes", tmp_path / "o", progress=False)
    txt = tmp_path / "st.txt"
    txt.write_text("x")
    with pytest.raises(ToolboxBenchError, match="unknown statements format"):
        run_toolbox_bench(txt, sr3d / "scenes", tmp_path / "o", progress=False)
    (sr3d / "scenes" / "scene_bad.json").write_text('{"scene_id": "scene_bad", "objects": [{"id": 0}]}')
    _write_csv(tmp_path / "bad4.csv", [["scene_bad", 0, "closest", "chair", "[1]", ""]])
    with pytest.raises(ToolboxBenchError, match="cannot load scene"):
        run_toolbox_bench(tmp_path / "bad4.csv", sr3d / "scenes", tmp_path / "o", progress=False)
    js = tmp_path / "x_referential_statements.json"
    js.write_text("{not json")
    with pytest.raises(ToolboxBenchError, match="not valid JSON"):
        run_toolbox_bench(js, sr3d / "scenes", tmp_path / "o", progress=False)


OBJ_COLS = ["object_id", "region_id", "raw_label", "nyu_id", "nyu40_id", "nyu_label", "nyu40_label",
            "object_bbox_cx", "object_bbox_cy", "object_bbox_cz", "object_bbox_xlength", "object_bbox_ylength",
            "object_bbox_zlength", "object_bbox_heading", "object_front_heading"]


def _iref_folder(tmp_path):
    folder = tmp_path / "scene_x"
    folder.mkdir()
    objs = [  # id, label, centre, size, heading
        (0, "table", (0, 0, 0.4), (1.0, 0.6, 0.8), 0.3),
        (1, "chair", (1.0, 0, 0.45), (0.5, 0.5, 0.9), 0.0),
        (2, "chair", (2.5, 0, 0.45), (0.5, 0.5, 0.9), 0.0),
        (3, "chair", (4.5, 0, 0.45), (0.5, 0.5, 0.9), 0.0),
        (4, "lamp", (0, 0, 0.95), (0.2, 0.2, 0.3), 0.0),
    ]
    with (folder / "scene_x_object_result.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(OBJ_COLS)
        for i, lab, c, s, h in objs:
            w.writerow([i, 0, lab, 1, 1, lab, lab, *c, *s, h, "_"])
    with (folder / "scene_x_region_result.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["region_id", "region_label", "region_bbox_cx", "region_bbox_cy", "region_bbox_cz",
                    "region_bbox_xlength", "region_bbox_ylength", "region_bbox_zlength", "region_bbox_heading"])
        w.writerow([0, "room", 2, 0, 1, 8, 4, 2.5, 0])
    return folder


def test_irefvla_oracle_on_a_synthetic_scene(tmp_path):
    folder = _iref_folder(tmp_path)

    def entry(rel, target, cls, anchors):
        return [{"target_index": str(target), "target_class": cls, "relation": rel,
                 "anchors": {f"anchor_{k + 1}": {"index": str(a)} for k, a in enumerate(anchors)}}]

    st = {"scene_name": "scene_x", "regions": {"0": {
        "the chair closest to the table": entry("closest", 1, "chair", [0]),
        "the chair second closest to the table": entry("second_closest", 2, "chair", [0]),
        "the chair third closest to the table": entry("third_closest", 3, "chair", [0]),
        "the chair farthest from the table": entry("farthest", 3, "chair", [0]),
        "the lamp on the table": entry("on", 4, "lamp", [0]),
        "the chair between the chair and the chair": entry("between", 2, "chair", [1, 3]),
        "the chair nearest to the table": entry("closest", 1, "chair", [0]) + entry("closest", 3, "chair", [0]),
    }}}
    path = folder / "scene_x_referential_statements.json"
    path.write_text(json.dumps(st))
    s = run_toolbox_bench(path, folder, tmp_path / "out", progress=False)
    assert s["dataset"] == "irefvla" and s["n"] == 7
    assert s["accuracy"] == 100.0
    assert set(s["by_reference_type"]) == {"closest", "second_closest", "third_closest", "farthest", "on", "between"}
    # a folder that contains the scene folder works too
    s2 = run_toolbox_bench(path, tmp_path, tmp_path / "out2", progress=False)
    assert s2["accuracy"] == 100.0


def _need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared data not available: {path}")
    return path


def test_sr3d_dev_subset_accuracy(tmp_path):
    csv_path = _need(DATA / "referit3d" / "sr3d_dev.csv")
    scenes = _need(DATA / "scannet" / "scenes")
    lines = csv_path.read_text(encoding="utf-8").splitlines(keepends=True)
    sub = tmp_path / "sr3d_300.csv"
    sub.write_text("".join(lines[:301]), encoding="utf-8")
    s = run_toolbox_bench(sub, scenes, tmp_path / "out", progress=False)
    assert s["n"] == 300
    assert s["accuracy"] >= 99.0, s


def test_irefvla_arkit_accuracy(tmp_path):
    folder = _need(DATA / "irefvla" / "ARKitScenes" / "47204840")
    s = run_toolbox_bench(folder / "47204840_referential_statements.json", folder, tmp_path / "out", progress=False)
    assert s["n"] == 88
    assert s["accuracy"] >= 97.0, s


def test_scene_graph_derived_statements(tmp_path):
    folder = _iref_folder(tmp_path)
    labels = {0: "table", 1: "chair", 2: "chair", 3: "chair", 4: "lamp", 9: "wall"}
    graph = {"scene_name": "scene_x", "regions": {"0": {
        "objects": [{"object_id": str(i), "nyu_label": lab} for i, lab in labels.items()],
        "relationships": {
            "closest": {"0": ["1"]}, "second_closest": {"0": ["2"]}, "farthest": {"0": ["3"]},
            "on": {"0": ["4"], "9": ["4"]},  # the wall anchor is never phrased
            "near": {"0": ["1", "2"]},  # two chairs near the table: needs attributes, skipped
            "between": {"2": [["1", "3"]]},
        }}}}
    path = folder / "scene_x_scene_graph.json"
    path.write_text(json.dumps(graph))
    s = run_toolbox_bench(path, folder, tmp_path / "out", progress=False)
    assert s["dataset"] == "irefvla-scene-graph"
    assert s["n"] == 5 and s["accuracy"] == 100.0
    assert set(s["by_reference_type"]) == {"closest", "second_closest", "farthest", "on", "between"}
    bad = folder / "bad_scene_graph.json"
    bad.write_text(json.dumps({"regions": {"0": {"objects": [{"object_id": "1"}]}}}))
    with pytest.raises(ToolboxBenchError, match="region 0"):
        run_toolbox_bench(bad, folder, tmp_path / "out", progress=False)
