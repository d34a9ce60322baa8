"""Statement readers: ReferIt3D csv (Nr3D / Sr3D), IRef-VLA JSON, auto-detection, error messages."""

from __future__ import annotations

import collections
import csv
import json
from pathlib import Path

import pytest

from sort3d.bench.datasets import (
    DatasetError,
    detect_dataset,
    load_statements,
    read_irefvla_statements,
    read_referit3d_csv,
)
from sort3d.bench.protocol import prepare

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
ARKIT = DATA / "irefvla" / "ARKitScenes" / "47204840" / "47204840_referential_statements.json"

NR3D_COLS = ["stimulus_id", "utterance", "correct_guess", "speaker_id", "listener_id", "scan_id", "instance_type",
             "target_id", "tokens", "dataset", "mentions_target_class", "uses_object_lang", "uses_spatial_lang",
             "uses_color_lang", "uses_shape_lang", "is_train"]
SR3D_COLS = ["scan_id", "target_id", "distractor_ids", "utterance", "stimulus_id", "coarse_reference_type",
             "reference_type", "instance_type", "anchors_types", "anchor_ids", "tokens", "dataset",
             "mentions_target_class", "correct_guess", "is_train"]


def _write_csv(path: Path, cols, rows) -> Path:
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        w.writerows(rows)
    return path


def nr3d_row(**kw):
    base = dict(stimulus_id="scene0001_00-file_cabinet-3-5-6-7", utterance="The cabinet on the left.",
                correct_guess="True", speaker_id="1", listener_id="2", scan_id="scene0001_00",
                instance_type="file cabinet", target_id="5", tokens="['the', 'cabinet', 'on', 'the', 'left']",
                dataset="nr3d", mentions_target_class="True", uses_object_lang="True", uses_spatial_lang="True",
                uses_color_lang="False", uses_shape_lang="False", is_train="False")
    base.update(kw)
    return [base[c] for c in NR3D_COLS]


def sr3d_row(**kw):
    base = dict(scan_id="scene0002_00", target_id="20", distractor_ids="[16, 45]",
                utterance="select the picture that is to the left of the desk",
                stimulus_id="scene0002_00-picture-3-20-16-45", coarse_reference_type="allocentric",
                reference_type="left", instance_type="picture", anchors_types="['desk']", anchor_ids="[4]",
                tokens="['select', 'the', 'picture', 'left']", dataset="sr3d", mentions_target_class="True",
                correct_guess="True", is_train="False")
    base.update(kw)
    return [base[c] for c in SR3D_COLS]


def test_nr3d_reader(tmp_path):
    p = _write_csv(tmp_path / "n.csv", NR3D_COLS, [nr3d_row(), nr3d_row(correct_guess="False", target_id="6")])
    assert detect_dataset(p) == "nr3d"
    sts = read_referit3d_csv(p)
    assert [s.id for s in sts] == ["nr3d:2", "nr3d:3"]
    s = sts[0]
    assert (s.scan_id, s.target_id, s.target_label, s.line) == ("scene0001_00", 5, "file cabinet", 2)
    assert s.tokens == ["the", "cabinet", "on", "the", "left"]
    assert s.flags == {"uses_object_lang": True, "uses_spatial_lang": True, "uses_color_lang": False,
                       "uses_shape_lang": False}
    assert s.reference_type is None and sts[1].correct_guess is False
    p2 = prepare(sts)
    assert len(p2.statements) == 1 and p2.statements[0].hard is True and p2.statements[0].view_dep is True


def test_sr3d_reader_and_detection_without_dataset_column(tmp_path):
    p = _write_csv(tmp_path / "s.csv", SR3D_COLS, [sr3d_row(), sr3d_row(reference_type="closest", tokens="['x']")])
    s = load_statements(p)[0]
    assert s.dataset == "sr3d" and s.anchor_ids == [4] and s.anchor_labels == ["desk"]
    assert s.distractor_ids == [16, 45] and s.reference_type == "left" and s.coarse_reference_type == "allocentric"
    cols = [c for c in SR3D_COLS if c != "dataset"]
    rows = [[v for c, v in zip(SR3D_COLS, sr3d_row(), strict=True) if c != "dataset"]]
    assert detect_dataset(_write_csv(tmp_path / "s2.csv", cols, rows)) == "sr3d"


def test_sr3d_flags_optional(tmp_path):
    cols = [c for c in SR3D_COLS if c not in ("correct_guess", "mentions_target_class")]
    rows = [[v for c, v in zip(SR3D_COLS, sr3d_row(), strict=True) if c in cols]]
    s = read_referit3d_csv(_write_csv(tmp_path / "s.csv", cols, rows))[0]
    assert s.correct_guess is None and len(prepare([s]).statements) == 1


def test_missing_column_names_file_and_column(tmp_path):
    cols = [c for c in NR3D_COLS if c != "correct_guess"]
    p = _write_csv(tmp_path / "n.csv", cols, [[v for c, v in zip(NR3D_COLS, nr3d_row(), strict=True) if c in cols]])
    with pytest.raises(DatasetError, match=r"n\.csv.*correct_guess"):
        load_statements(p)


@pytest.mark.parametrize(
    "kw,column",
    [
        ({"target_id": "five"}, "target_id"),
        ({"tokens": "['unterminated"}, "tokens"),
        ({"tokens": "__import__('os').system('echo hi')"}, "tokens"),  # literal parsing only, never eval
        ({"tokens": "42"}, "tokens"),
        ({"correct_guess": "maybe"}, "correct_guess"),
        ({"scan_id": ""}, "scan_id"),
    ],
)
def test_bad_values_name_line_and_column(tmp_path, kw, column):
    p = _write_csv(tmp_path / "n.csv", NR3D_COLS, [nr3d_row(), nr3d_row(**kw)])
    with pytest.raises(DatasetError, match=rf"n\.csv, line 3: column '{column}'"):
        read_referit3d_csv(p)


def test_bad_sr3d_list_column(tmp_path):
    p = _write_csv(tmp_path / "s.csv", SR3D_COLS, [sr3d_row(anchor_ids="[4, 'x']")])
    with pytest.raises(DatasetError, match="anchor_ids"):
        read_referit3d_csv(p)


def test_file_level_errors(tmp_path):
    with pytest.raises(DatasetError, match="not found"):
        load_statements(tmp_path / "nope.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(DatasetError, match="empty csv"):
        load_statements(tmp_path / "empty.csv")
    p = _write_csv(tmp_path / "h.csv", NR3D_COLS, [])
    with pytest.raises(DatasetError, match="no statements"):
        load_statements(p)
    _write_csv(tmp_path / "x.csv", ["a", "b"], [["1", "2"]])
    with pytest.raises(DatasetError, match="cannot tell the dataset"):
        load_statements(tmp_path / "x.csv")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(DatasetError, match="invalid JSON"):
        load_statements(tmp_path / "bad.json")
    (tmp_path / "noreg.json").write_text(json.dumps({"scene_name": "a"}))
    with pytest.raises(DatasetError, match="'regions'"):
        load_statements(tmp_path / "noreg.json")
    (tmp_path / "d").mkdir()
    with pytest.raises(DatasetError, match="no '\\*_referential_statements.json'"):
        load_statements(tmp_path / "d")


def _entry(target="3", relation="near", anchors=None, distractors=()):
    return {"target_index": target, "target_class": "chair", "relation": relation, "relation_type": "binary",
            "anchors": anchors if anchors is not None else {"anchor_1": {"index": "7", "class": "table"}},
            "distractor_ids": list(distractors), "target_color_used": "black", "target_size_used": ""}


def test_irefvla_reader_first_entry_and_folder(tmp_path):
    scene = tmp_path / "Src" / "sceneA"
    scene.mkdir(parents=True)
    doc = {"scene_name": "sceneA", "regions": {"0": {
        "the chair near the table": [_entry("3", distractors=["4"]), _entry("99")],
        "the chair between the tables": [_entry("4", "between", {"anchor_2": {"index": "8", "class": "table"},
                                                                 "anchor_1": {"index": "7", "class": "table"}})],
    }}}
    (scene / "sceneA_referential_statements.json").write_text(json.dumps(doc))
    assert detect_dataset(tmp_path) == "irefvla"
    sts = load_statements(tmp_path)  # a dataset root: every statements file below it
    assert [s.id for s in sts] == ["irefvla:sceneA:0:0", "irefvla:sceneA:0:1"]
    a, b = sts
    assert a.target_id == 3 and a.distractor_ids == [4] and a.anchor_ids == [7] and a.target_color_used == "black"
    assert a.target_size_used is None and a.scene_path == str(scene) and a.region_id == "0"
    assert b.anchor_ids == [7, 8] and b.reference_type == "between" and b.tokens is None


@pytest.mark.parametrize(
    "entry,msg",
    [
        ({"target_class": "chair", "relation": "near"}, "target_index"),
        ({**_entry(), "target_index": "x"}, "target_index"),
        ({**_entry(), "anchors": {"anchor_1": {"class": "t"}}}, "anchor 'anchor_1'"),
        ({**_entry(), "distractor_ids": "4"}, "distractor_ids"),
    ],
)
def test_irefvla_errors(tmp_path, entry, msg):
    p = tmp_path / "s_referential_statements.json"
    p.write_text(json.dumps({"scene_name": "s", "regions": {"0": {"the chair": [entry]}}}))
    with pytest.raises(DatasetError, match=msg):
        read_irefvla_statements(p)


def test_irefvla_empty_entry_list(tmp_path):
    p = tmp_path / "s_referential_statements.json"
    p.write_text(json.dumps({"scene_name": "s", "regions": {"0": {"the chair": []}}}))
    with pytest.raises(DatasetError, match="non-empty list"):
        read_irefvla_statements(p)


# ----------------------------------------------------------------------------- shared data
def _need(path: Path) -> None:
    if not path.exists():
        pytest.skip(f"shared data not available: {path}")


def test_shared_arkit_statements():
    _need(ARKIT)
    sts = load_statements(ARKIT)
    assert detect_dataset(ARKIT) == "irefvla"
    assert len(sts) == 88 and len({s.id for s in sts}) == 88
    rel = collections.Counter(s.reference_type for s in sts)
    assert rel == {"near": 10, "closest": 16, "second_closest": 16, "third_closest": 2, "farthest": 16,
                   "second_farthest": 16, "third_farthest": 2, "between": 9, "on": 1}
    assert all(len(s.anchor_ids) == (2 if s.reference_type == "between" else 1) for s in sts)
    # in this scene colour / size words are only ever used on anchors (README: 22 and 24 entries)
    assert not any(s.target_color_used or s.target_size_used for s in sts)
    assert sum(1 for s in sts if any(s.anchor_colors_used)) == 22
    assert sum(1 for s in sts if any(s.anchor_sizes_used)) == 24
    fire = next(s for s in sts if s.utterance == "the fireplace that is between both of the tables")
    assert fire.target_id == 3 and fire.anchor_ids == [2, 4] and fire.scan_id == "47204840"
    p = prepare(sts)
    assert len(p.statements) == 88 and not any(s.view_dep for s in p.statements)


def test_shared_referit3d_counts():
    nr3d, sr3d = DATA / "referit3d" / "nr3d_dev.csv", DATA / "referit3d" / "sr3d_dev.csv"
    _need(nr3d)
    _need(sr3d)
    assert detect_dataset(nr3d) == "nr3d" and detect_dataset(sr3d) == "sr3d"
    pn = prepare(load_statements(nr3d))
    assert pn.n_input == 1000 and len(pn.statements) == 925 and pn.dropped["correct_guess"] == 75
    assert all(s.hard is not None for s in pn.statements)
    ps = prepare(load_statements(sr3d))
    assert len(ps.statements) == 4402
    # the exact-token rule selects exactly the allocentric rows on Sr3D
    assert {s.id for s in ps.statements if s.view_dep} == {
        s.id for s in ps.statements if s.coarse_reference_type == "allocentric"}
    # easy/hard from the stimulus agrees with the distractor list everywhere
    assert all(s.n_same_class == 1 + len(s.distractor_ids) for s in ps.statements)
