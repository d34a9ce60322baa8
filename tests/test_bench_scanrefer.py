"""ScanRefer: the JSON reader, detection, and the unique / multiple split in the bench summary."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sort3d.bench.datasets import DatasetError, detect_dataset, load_statements, read_scanrefer_json
from sort3d.bench.runner import run_ground_bench
from sort3d.scene.model import make_scene

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "scanrefer"
SAMPLE = DATA / "ScanRefer_filtered_train_sampled1000.json"


def _entry(scene="scene0001_00", obj="1", name="office_chair", ann="0", desc="this is a chair. it is by the desk."):
    return {"scene_id": scene, "object_id": obj, "object_name": name, "ann_id": ann, "description": desc,
            "token": desc.replace(".", " .").split()}


def _write(tmp_path: Path, data) -> Path:
    p = tmp_path / "scanrefer.json"
    p.write_text(json.dumps(data))
    return p


def test_reader_fields(tmp_path):
    p = _write(tmp_path, [_entry(), _entry(obj="4", ann="2", name="desk", desc="a  brown\ndesk")])
    assert detect_dataset(p) == "scanrefer"
    sts = load_statements(p)
    assert [s.id for s in sts] == ["scanrefer:scene0001_00:1:0", "scanrefer:scene0001_00:4:2"]
    a, b = sts
    assert a.dataset == "scanrefer" and a.target_id == 1 and a.target_label == "office chair"
    assert a.tokens[:4] == ["this", "is", "a", "chair"] and b.utterance == "a brown desk"


def test_irefvla_json_still_detected(tmp_path):
    p = tmp_path / "x_referential_statements.json"
    p.write_text(json.dumps({"scene_name": "x", "regions": {}}))
    assert detect_dataset(p) == "irefvla"


@pytest.mark.parametrize("data, msg", [
    ({"a": 1}, "must be a list"),
    ([], "no descriptions"),
    (["x"], "entry 0: must be an object"),
    ([{"scene_id": "s", "object_id": 1}], "missing field 'description'"),
    ([_entry(obj="chair")], "object_id"),
    ([_entry(desc="  ")], "non-empty string"),
    ([dict(_entry(), token="a b")], "list of strings"),
])
def test_reader_errors(tmp_path, data, msg):
    with pytest.raises(DatasetError, match=msg):
        read_scanrefer_json(_write(tmp_path, data))


def test_invalid_json_named(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text("[{")
    with pytest.raises(DatasetError, match="invalid JSON"):
        read_scanrefer_json(p)


def test_unique_multiple_split_in_summary(tmp_path):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    objs = [{"id": 1, "label": "chair"}, {"id": 2, "label": "chair"}, {"id": 3, "label": "desk"}]
    (scenes / "scene0001_00.json").write_text(json.dumps({"scene_id": "scene0001_00", "objects": objs}))
    data = [_entry(obj="1", name="chair", ann="0"), _entry(obj="2", name="chair", ann="1"),
            _entry(obj="3", name="desk", ann="2"), _entry(obj="3", name="desk", ann="3")]
    path = _write(tmp_path, data)

    def loader(p: Path):
        d = json.loads(Path(p).read_text())
        return make_scene(d["scene_id"], [dict(o, center=[o["id"], 0, 0], size=[1, 1, 1]) for o in d["objects"]])

    def grounder(scene, st):  # right on ann 0 and 2 only
        ok = st.id.endswith((":0", ":2"))
        return {"target_id": st.target_id if ok else 99, "latency_ms": 1.0}

    s = run_ground_bench(path, scenes, tmp_path / "out", grounder, engine_name="fake", scene_loader=loader,
                         progress=False)
    assert s["dataset"] == "scanrefer" and s["n"] == 4 and s["accuracy"] == pytest.approx(50.0)
    assert s["counts"]["unique"] == 2 and s["counts"]["multiple"] == 2
    assert s["categories"]["unique"] == pytest.approx(50.0) and s["categories"]["multiple"] == pytest.approx(50.0)
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "| unique | 2 | 50.0 |" in md


def test_sample_file_reads():
    if not SAMPLE.exists():
        pytest.skip("../shared/data/scanrefer not present")
    sts = load_statements(SAMPLE)
    assert len(sts) == 1000 and all(s.dataset == "scanrefer" for s in sts)
    assert len({s.id for s in sts}) == 1000
