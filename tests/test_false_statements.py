"""IRef-VLA false statements in the bench (issue 9 §2): the reader adds each statement's false
variants, the runner scores them as detected only when the engine answers "not found", and the
summary reports detection per kind and the false-alarm rate on the true statements."""

from __future__ import annotations

import json

import pytest

from sort3d.bench.datasets import DatasetError, load_statements
from sort3d.bench.runner import run_ground_bench
from sort3d.scene.model import make_scene


def _statements(tmp_path):
    entry = {
        "target_index": "1", "target_class": "chair", "relation": "near", "relation_type": "binary",
        "anchors": {"anchor_1": {"index": "2", "class": "table"}},
        "false_statements": {
            "false_target_color": "the orange chair near the table",
            "false_target_class": "the orange near the table",
            "false_anchors": {"anchor1": {"false_anchor_color": "the chair near the purple table",
                                          "false_anchor_class": "the chair near the piano"}},
        },
    }
    p = tmp_path / "s_referential_statements.json"
    p.write_text(json.dumps({"scene_name": "s", "regions": {"0": {"the chair near the table": [entry]}}}))
    return p


def test_reader_adds_variants_only_when_asked(tmp_path):
    p = _statements(tmp_path)
    assert len(load_statements(p)) == 1
    st = load_statements(p, false_statements=True)
    assert [s.variant for s in st] == [None, "false_target_color", "false_target_class", "false_anchor_color",
                                       "false_anchor_class"]
    assert [s.expect for s in st] == ["found"] + ["not_found"] * 4
    assert len({s.id for s in st}) == 5


def test_false_statements_only_for_irefvla(tmp_path):
    p = tmp_path / "nr3d.csv"
    p.write_text("scan_id,target_id,utterance,stimulus_id,tokens,dataset,mentions_target_class,correct_guess\n")
    with pytest.raises(DatasetError, match="only in IRef-VLA"):
        load_statements(p, dataset="nr3d", false_statements=True)


@pytest.mark.parametrize("honest", [True, False])
def test_detection_and_false_alarm_figures(tmp_path, honest):
    p = _statements(tmp_path)
    scene = make_scene("s", [{"id": 1, "label": "chair", "center": [0, 0, 0], "size": [1, 1, 1]},
                             {"id": 2, "label": "table", "center": [1, 0, 0], "size": [1, 1, 1]}])

    def grounder(sc, st):
        false = st.utterance != "the chair near the table"
        if honest and false:
            return {"target_id": 1, "status": "not_found"}
        return {"target_id": 1, "status": "found"}

    s = run_ground_bench(p, tmp_path, tmp_path / "out", grounder, engine_name="fake",
                         scene_loader=lambda path: scene, progress=False, false_statements=True)
    assert s["n"] == 1 and s["accuracy"] == 100.0  # accuracy is over the true statement only
    fs = s["false_statements"]
    assert fs["n"] == 4
    assert fs["detected"] == (100.0 if honest else 0.0)
    assert set(fs["by_kind"]) == {"false_target_color", "false_target_class", "false_anchor_color",
                                  "false_anchor_class"}
    assert fs["true_found_rate"] == 100.0
    assert s["verdict"]["false_alarm_rate"] == 0.0
