"""sort3d.scene.edit.apply_object_patch as the service uses it (PATCH /scenes/{id}/objects); the ROS
branch's tests/test_scene_edit.py covers the same function from the node's side."""

from __future__ import annotations

import copy

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sort3d.engine import ground
from sort3d.scene.edit import apply_object_patch
from sort3d.scene.io import SceneFormatError, load_demo_scene, scene_to_dict
from sort3d.scene.io_native import scene_from_dict


def _box(oid: int, label: str, x: float, y: float = 0.0) -> dict:
    return {"id": oid, "label": label, "center": [x, y, 0.5], "size": [0.5, 0.5, 1.0]}


@pytest.fixture
def doc() -> dict:
    return {"scene_id": "room", "objects": [_box(1, "chair", 0.0), _box(2, "table", 2.0), _box(3, "lamp", 4.0)]}


def test_upsert_replaces_in_place_and_appends(doc):
    before = copy.deepcopy(doc)
    new = apply_object_patch(doc, [_box(2, "desk", 2.5), _box(7, "plant", 6.0)], [])
    assert doc == before  # the input is not modified
    assert [o["id"] for o in new["objects"]] == [1, 2, 3, 7]
    assert new["objects"][1]["label"] == "desk" and new["objects"][1]["center"][0] == 2.5
    assert new["scene_id"] == "room"
    assert scene_from_dict(new, estimate_free=False).n == 4


def test_delete_and_unknown_ids_named(doc):
    new = apply_object_patch(doc, [], [1, 3])
    assert [o["id"] for o in new["objects"]] == [2]
    with pytest.raises(SceneFormatError, match=r"unknown object id\(s\) \[5, 9\]"):
        apply_object_patch(doc, [], [9, 1, 5])


def test_conflicting_or_malformed_patches(doc):
    with pytest.raises(SceneFormatError, match="both upserted and deleted"):
        apply_object_patch(doc, [_box(2, "desk", 1.0)], [2])
    with pytest.raises(SceneFormatError, match="duplicate object id 8"):
        apply_object_patch(doc, [_box(8, "desk", 1.0), _box(8, "desk", 2.0)], [])
    with pytest.raises(SceneFormatError, match=r"upsert\[0\]: missing field 'id'"):
        apply_object_patch(doc, [{"label": "desk"}], [])
    with pytest.raises(SceneFormatError, match=r"delete\[0\]: id must be an integer"):
        apply_object_patch(doc, [], ["2"])  # type: ignore[list-item]
    with pytest.raises(SceneFormatError, match=r"delete\[0\]: id must be an integer"):
        apply_object_patch(doc, [], [True])  # type: ignore[list-item]
    with pytest.raises(SceneFormatError, match="upsert must be a list"):
        apply_object_patch(doc, {"id": 1}, [])  # type: ignore[arg-type]
    with pytest.raises(SceneFormatError, match="must be a JSON object"):
        apply_object_patch(["not", "a", "doc"], [], [])  # type: ignore[arg-type]
    with pytest.raises(SceneFormatError, match="no 'objects' list"):
        apply_object_patch({"scene_id": "x"}, [], [])


def test_result_is_validated_by_the_loader(doc):
    bad = _box(4, "chair", 1.0)
    bad["size"] = [0.5, -0.2, 1.0]
    with pytest.raises(SceneFormatError, match=r"\(id 4\): size has a negative value -0.2"):
        apply_object_patch(doc, [bad], [])
    with pytest.raises(SceneFormatError, match=r"\(id 5\): label is empty"):
        apply_object_patch(doc, [{"id": 5, "label": " ", "center": [0, 0, 0], "size": [1, 1, 1]}], [])


def test_estimated_free_space_is_dropped_file_free_space_kept(doc):
    est = {**doc, "free_space": [[0.0, 1.0, 0.0]], "free_space_source": "estimated"}
    new = apply_object_patch(est, [_box(9, "plant", 1.0)], [])
    assert "free_space" not in new and "free_space_source" not in new
    scan = {**doc, "free_space": [[0.0, 1.0, 0.0]], "free_space_source": "file"}
    assert apply_object_patch(scan, [], [3])["free_space"] == [[0.0, 1.0, 0.0]]
    assert apply_object_patch(est, [], [])["free_space"] == [[0.0, 1.0, 0.0]]  # no change, nothing dropped


def test_patch_changes_the_grounding_answer():
    scene = load_demo_scene()
    doc = scene_to_dict(scene, include_free_space=False)
    first = ground(scene, "the chair closest to the closet door").to_dict()["target_id"]
    assert first is not None
    new = apply_object_patch(doc, [], [first])
    second = ground(scene_from_dict(new), "the chair closest to the closet door").to_dict()["target_id"]
    assert second is not None and second != first
    # moving the deleted chair back (upsert) restores the first answer
    chair = next(o for o in doc["objects"] if o["id"] == first)
    back = apply_object_patch(new, [chair], [])
    assert ground(scene_from_dict(back), "the chair closest to the closet door").to_dict()["target_id"] == first


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.integers(0, 12), st.floats(-5, 5)), max_size=25))
def test_patch_sequences_match_a_dict_model(ops):
    """Applying patches one by one equals the obvious id -> object dict model."""
    doc = {"scene_id": "h", "objects": [_box(0, "chair", 0.0)]}
    model = {0: _box(0, "chair", 0.0)}
    for is_upsert, oid, x in ops:
        if is_upsert:
            o = _box(oid, "box", x)
            doc = apply_object_patch(doc, [o], [])
            model[oid] = o
        elif oid in model:
            doc = apply_object_patch(doc, [], [oid])
            del model[oid]
        else:
            with pytest.raises(SceneFormatError, match=str(oid)):
                apply_object_patch(doc, [], [oid])
    assert {o["id"]: o for o in doc["objects"]} == model
    assert len({o["id"] for o in doc["objects"]}) == len(doc["objects"])
