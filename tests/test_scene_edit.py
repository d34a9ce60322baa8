"""apply_object_patch: incremental map edits on native scene documents."""

from __future__ import annotations

import copy

import pytest

from sort3d.scene.edit import apply_object_patch
from sort3d.scene.io import SceneFormatError, scene_from_dict


def _doc() -> dict:
    return {
        "scene_id": "room",
        "objects": [
            {"id": 1, "label": "table", "center": [0, 0, 0.4], "size": [1, 1, 0.8]},
            {"id": 2, "label": "chair", "center": [1, 0, 0.4], "size": [0.5, 0.5, 0.8]},
            {"id": 3, "label": "lamp", "center": [2, 0, 0.4], "size": [0.3, 0.3, 0.8]},
        ],
        "extra": {"kept": True},
    }


def test_upsert_replaces_in_place_and_appends():
    doc = _doc()
    before = copy.deepcopy(doc)
    new = apply_object_patch(
        doc,
        [{"id": 2, "label": "stool", "center": [1, 1, 0.3], "size": [0.4, 0.4, 0.6]},
         {"id": 9, "label": "plant", "center": [3, 3, 0.5], "size": [0.3, 0.3, 1.0]}],
        [],
    )
    assert doc == before  # the input is not modified
    assert [o["id"] for o in new["objects"]] == [1, 2, 3, 9]
    assert new["objects"][1]["label"] == "stool"
    assert new["extra"] == {"kept": True}
    assert scene_from_dict(new, estimate_free=False).label_of(9) == "plant"


def test_delete_and_upsert_of_one_id_is_an_error():
    new = apply_object_patch(_doc(), [{"id": 3, "label": "vase", "center": [2, 0, 0.2], "size": [0.2, 0.2, 0.4]}], [1])
    assert [(o["id"], o["label"]) for o in new["objects"]] == [(2, "chair"), (3, "vase")]
    with pytest.raises(SceneFormatError, match=r"\[3\] are both upserted and deleted"):
        apply_object_patch(_doc(), [{"id": 3, "label": "vase", "center": [2, 0, 0.2], "size": [0.2, 0.2, 0.4]}], [3])


def test_estimated_free_space_is_dropped_file_free_space_kept():
    free = [[0.0, 1.0, 0.0], [0.5, 1.0, 0.0]]
    est = {**_doc(), "free_space": free, "free_space_source": "estimated"}
    new = apply_object_patch(est, [], [3])
    assert "free_space" not in new and "free_space_source" not in new
    assert apply_object_patch(est, [], [])["free_space"] == free  # no change, nothing dropped
    kept = apply_object_patch({**_doc(), "free_space": free, "free_space_source": "file"}, [], [3])
    assert kept["free_space"] == free and kept["free_space_source"] == "file"


def test_unknown_delete_ids_are_named():
    with pytest.raises(SceneFormatError, match=r"unknown object id\(s\) \[7, 8\]"):
        apply_object_patch(_doc(), [], [8, 7, 1])


@pytest.mark.parametrize(
    ("upsert", "delete", "match"),
    [
        ([{"label": "x", "center": [0, 0, 0], "size": [1, 1, 1]}], [], "upsert\\[0\\]: missing field 'id'"),
        ([{"id": 5, "label": "x", "center": [0, 0, 0], "size": [1, -1, 1]}], [], "negative value"),
        ([{"id": 5, "label": "", "center": [0, 0, 0], "size": [1, 1, 1]}], [], "label is empty"),
        ([{"id": 5, "label": "a", "center": [0, 0, 0], "size": [1, 1, 1]},
          {"id": 5, "label": "b", "center": [0, 0, 0], "size": [1, 1, 1]}], [], "duplicate object id 5"),
        ("nope", [], "upsert must be a list"),
        ([], [1.5], "id must be an integer"),
        ([], "1", "delete must be a list"),
        ([3], [], "upsert\\[0\\] must be a JSON object"),
    ],
)
def test_bad_patches_raise_named_errors(upsert, delete, match):
    with pytest.raises(SceneFormatError, match=match):
        apply_object_patch(_doc(), upsert, delete)


def test_bad_document():
    with pytest.raises(SceneFormatError, match="no 'objects' list"):
        apply_object_patch({"scene_id": "x"}, [], [])
    with pytest.raises(SceneFormatError, match="must be a JSON object"):
        apply_object_patch([], [], [])  # type: ignore[arg-type]
