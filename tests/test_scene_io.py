"""Scene loaders: native JSON (validation, round trip), IRef-VLA folders, PLY free space, demo scene."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from sort3d.scene.geometry import obb_corners
from sort3d.scene.io import (
    SceneFormatError,
    detect_format,
    load_demo_scene,
    load_scene,
    save_scene,
    scene_from_dict,
    scene_to_dict,
)

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SCANNET = SHARED / "scannet" / "scenes"
IREF = SHARED / "irefvla"


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared data not available: {path}")
    return path


def tiny() -> dict:
    return {
        "scene_id": "tiny",
        "dataset": "test",
        "objects": [
            {"id": 0, "label": "floor", "center": [2, 2, -0.02], "size": [4, 4, 0.04], "color_rgb": [150, 120, 90]},
            {
                "id": 3,
                "label": "chair",
                "center": [1, 1, 0.45],
                "size": [0.5, 0.5, 0.9],
                "aabb_min": [0.75, 0.75, 0.0],
                "aabb_max": [1.25, 1.25, 0.9],
                "color_rgb": [120, 80, 40],
                "front_point": [1.0, 2.0, 0.45],
                "obb": {"center": [1, 1, 0.45], "size": [0.5, 0.5, 0.9], "heading": 0.0},
                "caption": "a brown chair",
                "nyu_label": "chair",
            },
            {"id": 7, "label": "table", "obb": {"center": [3, 3, 0.4], "size": [1.0, 0.5, 0.8], "heading": 0.5}},
        ],
    }


# ----------------------------------------------------------------------------------- native format
def test_native_tiny_fields(tmp_path):
    p = tmp_path / "tiny.json"
    p.write_text(json.dumps(tiny()))
    s = load_scene(p)
    assert s.scene_id == "tiny" and s.dataset == "test" and s.source_path == str(p)
    assert s.ids.tolist() == [0, 3, 7]
    assert s.labels == ["floor", "chair", "table"]
    # floor: AABB from center/size, no OBB
    assert np.allclose(s.aabb_min[0], [0, 0, -0.04]) and np.allclose(s.aabb_max[0], [4, 4, 0.0])
    assert s.has_obb.tolist() == [False, True, True]
    assert s.obb_heading[0] == 0.0 and np.allclose(s.obb_center[0], s.aabb_center[0])
    # front from front_point - obb.center, unit xy
    assert np.allclose(s.fronts[1], [0, 1])
    assert np.isnan(s.fronts[0]).all() and np.isnan(s.fronts[2]).all()
    # obb-only object: AABB from the rotated corners
    corners = obb_corners(s.obb_center[2:3], s.obb_size[2:3], s.obb_heading[2:3])[0]
    assert np.allclose(s.aabb_min[2], corners.min(0)) and np.allclose(s.aabb_max[2], corners.max(0))
    assert np.isnan(s.colors[2]).all() and np.allclose(s.colors[1], [120, 80, 40])
    assert s.captions == [None, "a brown chair", None]
    assert s.nyu_labels[1] == "chair"
    assert s.free_space_source == "estimated" and s.free_space.shape[1] == 3 and len(s.free_space) > 0
    assert s.region_ids is None


def test_native_free_space_and_regions_from_file():
    d = tiny()
    d["free_space"] = [[0.5, 0.5, 0.0], [3.5, 0.5, 0.0]]
    d["regions"] = [{"id": 0, "label": "room", "center": [2, 2, 1], "size": [4, 4, 2]}]
    d["objects"][1]["region_id"] = 0
    d["objects"][1]["color_names"] = ["brown", "black"]
    s = scene_from_dict(d, source="mapper")
    assert s.free_space_source == "file" and s.free_space.shape == (2, 3)
    assert len(s.regions) == 1 and s.regions[0].label == "room" and s.regions[0].heading == 0.0
    assert s.region_ids.tolist() == [-1, 0, -1]
    assert s.color_names[1] == ["brown", "black"] and s.color_names[0] == []


def test_load_scene_accepts_dict_and_rejects_other_types():
    assert load_scene(tiny()).ids.tolist() == [0, 3, 7]
    with pytest.raises(SceneFormatError, match="needs a file / folder path or a dict, got int"):
        load_scene(5)


def test_no_estimate_option():
    s = scene_from_dict(tiny(), estimate_free=False)
    assert s.free_space is None and s.free_space_source == "none"


def test_heading_shorthand_makes_an_oriented_box():
    d = tiny()
    d["objects"].append({"id": 9, "label": "bed", "center": [2, 2, 0.3], "size": [2.0, 1.0, 0.6], "heading": 0.5})
    s = scene_from_dict(d)
    k = s.index_of(9)
    assert s.has_obb[k] and np.isclose(s.obb_heading[k], 0.5) and np.allclose(s.obb_size[k], [2.0, 1.0, 0.6])
    corners = obb_corners(s.obb_center[k : k + 1], s.obb_size[k : k + 1], s.obb_heading[k : k + 1])[0]
    assert np.allclose(s.aabb_min[k], corners.min(0)) and np.allclose(s.aabb_max[k], corners.max(0))
    d["objects"][-1]["heading"] = "north"
    with pytest.raises(SceneFormatError, match=r"objects\[3\] \(id 9\): heading must be a number"):
        scene_from_dict(d, source="x.json")


def test_explicit_front_and_front_heading():
    d = tiny()
    d["objects"][1].pop("front_point")
    d["objects"][1]["front"] = [0, -2]
    d["objects"][2]["front_heading"] = math.pi / 2
    s = scene_from_dict(d)
    assert np.allclose(s.fronts[1], [0, -1]) and np.allclose(s.fronts[2], [0, 1], atol=1e-12)


def _mut(path, value):
    """Return a mutated copy of tiny(): path is a tuple of keys; value None deletes."""

    def f():
        d = copy.deepcopy(tiny())
        node = d
        for k in path[:-1]:
            node = node[k]
        if value is _DEL:
            del node[path[-1]]
        else:
            node[path[-1]] = value
        return d

    return f


_DEL = object()

ERROR_CASES = [
    (lambda: [], "a scene must be a JSON object"),
    (_mut(("objects",), _DEL), "missing field 'objects'"),
    (_mut(("objects",), {"a": 1}), "objects must be a list"),
    (_mut(("objects", 1), "chair"), "objects[1]: each object must be a JSON object"),
    (_mut(("objects", 1, "id"), _DEL), "objects[1]: missing field 'id'"),
    (_mut(("objects", 1, "id"), "3"), "objects[1]: id must be an integer, got str"),
    (_mut(("objects", 1, "id"), True), "objects[1]: id must be an integer, got bool"),
    (_mut(("objects", 1, "id"), 0), "objects[1] (id 0): duplicate object id 0 (also objects[0])"),
    (_mut(("objects", 1, "label"), _DEL), "objects[1] (id 3): missing field 'label'"),
    (_mut(("objects", 1, "label"), 5), "objects[1] (id 3): label must be a string"),
    (_mut(("objects", 1, "label"), "  "), "objects[1] (id 3): label is empty"),
    (_mut(("objects", 0, "center"), [1, 2]), "objects[0] (id 0): center must have 3 values, got 2"),
    (_mut(("objects", 0, "center"), [1, "a", 2]), "objects[0] (id 0): center must contain numbers, got str"),
    (_mut(("objects", 0, "center"), [1, float("nan"), 2]), "objects[0] (id 0): center contains a non-finite"),
    (_mut(("objects", 0, "size"), [1, float("inf"), 2]), "objects[0] (id 0): size contains a non-finite"),
    (_mut(("objects", 0, "size"), [1, -0.2, 2]), "objects[0] (id 0): size has a negative value -0.2"),
    (_mut(("objects", 0, "size"), _DEL), "objects[0] (id 0): missing field 'size'"),
    (_mut(("objects", 0, "center"), 3.0), "objects[0] (id 0): center must be a list of 3 numbers, got float"),
    (_mut(("objects", 1, "aabb_max"), _DEL), "objects[1] (id 3): missing field 'aabb_max'"),
    (_mut(("objects", 1, "aabb_max"), [1, 1, -1]), "objects[1] (id 3): aabb_max.z (-1.0) is below aabb_min.z"),
    (_mut(("objects", 1, "size"), [1, 1, -1]), "objects[1] (id 3): size has a negative value"),
    (_mut(("objects", 1, "obb"), [1, 2]), "objects[1] (id 3): obb must be an object"),
    (_mut(("objects", 1, "obb", "heading"), _DEL), "objects[1] (id 3): obb is missing field 'heading'"),
    (_mut(("objects", 1, "obb", "heading"), "x"), "objects[1] (id 3): obb.heading must be a number"),
    (_mut(("objects", 2, "obb", "size"), [1, -1, 1]), "objects[2] (id 7): obb.size has a negative value"),
    (_mut(("objects", 2, "obb"), _DEL), "objects[2] (id 7): missing box"),
    (_mut(("objects", 1, "color_rgb"), [300, 0, 0]), "objects[1] (id 3): color_rgb values must be in 0..255"),
    (_mut(("objects", 1, "color_rgb"), [1, 2]), "objects[1] (id 3): color_rgb must have 3 values"),
    (_mut(("objects", 1, "front"), [1]), "objects[1] (id 3): front must be a list of 2"),
    (_mut(("objects", 1, "front_point"), [1, 2]), "objects[1] (id 3): front_point must have 3 values"),
    (_mut(("objects", 1, "caption"), 12), "objects[1] (id 3): caption must be a string or null"),
    (_mut(("objects", 1, "nyu_label"), ["x"]), "objects[1] (id 3): nyu_label must be a string or null"),
    (_mut(("objects", 1, "color_names"), "brown"), "objects[1] (id 3): color_names must be a list of strings"),
    (_mut(("objects", 1, "region_id"), 1.5), "objects[1] (id 3): region_id must be an integer"),
    (_mut(("scene_id",), ["a"]), "scene_id must be a string"),
    (_mut(("dataset",), 3), "dataset must be a string"),
    (_mut(("free_space",), [[0, 0, 0], [1, 1]]), "free_space must be a list of [x, y, z] points"),
    (_mut(("free_space",), [[0, 0]]), "free_space must be a list of [x, y, z] points, got shape [1, 2]"),
    (_mut(("free_space",), [[0, 0, float("nan")]]), "free_space[0] contains a non-finite value"),
    (_mut(("free_space",), [["a", "b", "c"]]), "free_space must contain numbers only"),
    (_mut(("free_space",), 5), "free_space must be a list of [x, y, z] points, got int"),
    (_mut(("regions",), {"id": 1}), "regions must be a list"),
    (_mut(("regions",), [{"id": 1, "center": [0, 0, 0]}]), "regions[0]: missing field 'size'"),
    (
        _mut(("regions",), [{"id": 1, "center": [0, 0, 0], "size": [1, 1, 1]}] * 2),
        "regions[1]: duplicate region id 1",
    ),
]


@pytest.mark.parametrize("make,expected", ERROR_CASES, ids=[e for _, e in ERROR_CASES])
def test_native_validation_errors(make, expected):
    with pytest.raises(SceneFormatError) as ei:
        scene_from_dict(make(), source="bad.json")
    msg = str(ei.value)
    assert msg.startswith("bad.json: "), msg
    assert expected in msg, msg


def test_free_space_source_validated():
    d = tiny()
    d["free_space"] = [[0, 0, 0]]
    d["free_space_source"] = "guess"
    with pytest.raises(SceneFormatError, match="free_space_source must be 'file' or 'estimated'"):
        scene_from_dict(d, source="x.json")


def test_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text('{"objects": [')
    with pytest.raises(SceneFormatError, match=r"broken\.json: not valid JSON"):
        load_scene(bad)
    nan = tmp_path / "nan.json"
    d = tiny()
    d["objects"][0]["center"] = [float("nan"), 0, 0]
    nan.write_text(json.dumps(d))  # Python writes NaN, which json.loads accepts: must still be rejected
    with pytest.raises(SceneFormatError, match=r"nan\.json: objects\[0\] \(id 0\): center contains a non-finite"):
        load_scene(nan)
    with pytest.raises(SceneFormatError, match="no such file or directory"):
        load_scene(tmp_path / "missing.json")
    other = tmp_path / "scene.txt"
    other.write_text("hello")
    with pytest.raises(SceneFormatError, match=r"scene\.txt: unknown scene format"):
        load_scene(other)
    empty_dir = tmp_path / "empty"
    empty_dir.mkdir()
    with pytest.raises(SceneFormatError, match="unknown scene folder"):
        load_scene(empty_dir)
    binary = tmp_path / "bin.json"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(SceneFormatError, match="cannot read the file as UTF-8"):
        load_scene(binary)


def _assert_same(a, b):
    assert a.scene_id == b.scene_id and a.dataset == b.dataset
    assert a.ids.tolist() == b.ids.tolist() and a.labels == b.labels
    for f in ("aabb_min", "aabb_max", "obb_center", "obb_size", "obb_heading", "colors", "fronts"):
        x, y = getattr(a, f), getattr(b, f)
        assert np.allclose(x, y, atol=1e-4, equal_nan=True), f
    assert a.has_obb.tolist() == b.has_obb.tolist()
    assert a.captions == b.captions and a.nyu_labels == b.nyu_labels and a.color_names == b.color_names
    assert (a.region_ids is None) == (b.region_ids is None)
    if a.region_ids is not None:
        assert a.region_ids.tolist() == b.region_ids.tolist()
    assert [(r.id, r.label) for r in a.regions] == [(r.id, r.label) for r in b.regions]
    assert a.free_space_source == b.free_space_source
    assert np.allclose(a.free_space, b.free_space, atol=1e-4)


def test_round_trip_dict_and_file(tmp_path):
    d = tiny()
    d["regions"] = [{"id": 2, "label": "office", "center": [2, 2, 1], "size": [4, 4, 2], "heading": 0.1}]
    d["objects"][1]["region_id"] = 2
    d["objects"][1]["color_names"] = ["brown"]
    s = scene_from_dict(d)
    s2 = scene_from_dict(scene_to_dict(s))
    _assert_same(s, s2)
    p = save_scene(s, tmp_path / "out.json")
    _assert_same(s, load_scene(p))


def test_round_trip_demo_scene():
    s = load_demo_scene()
    _assert_same(s, scene_from_dict(json.loads(json.dumps(scene_to_dict(s)))))


def test_scannet_scene_loads():
    p = need(SCANNET / "scene0000_00.json")
    raw = json.loads(p.read_text())
    s = load_scene(p)
    assert s.scene_id == "scene0000_00" and s.dataset == "scannet"
    assert s.n == len(raw["objects"])
    assert s.ids.tolist() == list(range(s.n))  # ids are the positions (ReferIt3D instance index)
    assert s.has_obb.sum() == sum("obb" in o for o in raw["objects"])
    for k, o in enumerate(raw["objects"]):
        assert np.allclose(s.aabb_min[k], o["aabb_min"]) and np.allclose(s.aabb_max[k], o["aabb_max"])
        if "front_point" in o:
            v = np.array(o["front_point"][:2]) - np.array(o["obb"]["center"][:2])
            assert np.allclose(s.fronts[k], v / np.linalg.norm(v))
        else:
            assert np.isnan(s.fronts[k]).all()
    assert s.free_space_source == "estimated" and len(s.free_space) > 100


# -------------------------------------------------------------------------------------- IRef-VLA
def test_irefvla_arkit_scene():
    folder = need(IREF / "ARKitScenes" / "47204840")
    assert detect_format(folder) == "irefvla"
    s = load_scene(folder)
    assert s.scene_id == "47204840" and s.dataset == "irefvla" and s.n == 7
    assert s.labels[0] == "sofa" and s.nyu_labels[0] == "sofa"
    # colour names: only shares > 0.25, in order (sofa: gray 0.41, brown 0.21 -> only gray)
    assert s.color_names[0] == ["gray"]
    assert np.allclose(s.colors[0], [105, 105, 105])
    assert s.has_obb.all() and np.isclose(s.obb_heading[0], 1.4793684605836097)
    corners = obb_corners(s.obb_center, s.obb_size, s.obb_heading)
    assert np.allclose(s.aabb_min, corners.min(1)) and np.allclose(s.aabb_max, corners.max(1))
    assert s.free_space_source == "file" and s.free_space.shape == (1578, 3)
    assert np.allclose(s.free_space[:, 2], -0.742, atol=0.01)
    assert len(s.regions) == 1 and s.regions[0].label == "47204840"
    assert (s.region_ids == 0).all()
    assert np.isnan(s.fronts).all()  # fronts are only filled for ScanNet sources
    # the object csv itself is accepted too
    s2 = load_scene(next(folder.glob("*_object_result.csv")))
    assert s2.ids.tolist() == s.ids.tolist()


def test_irefvla_round_trip_to_native():
    folder = need(IREF / "Unity" / "loft")
    s = load_scene(folder)
    back = scene_from_dict(json.loads(json.dumps(scene_to_dict(s))))
    _assert_same(s, back)
    assert [r.heading for r in back.regions] == pytest.approx([r.heading for r in s.regions])


def test_irefvla_3rscan_scene():
    folder = need(IREF / "3RScan" / "02b33e01-be2b-2d54-93fb-4145a709cec5")
    s = load_scene(folder)
    assert s.n == 27 and s.free_space.shape == (1141, 3)
    assert np.allclose(s.free_space[:, 2], -0.909, atol=0.01)
    assert all(all(isinstance(n, str) for n in names) for names in s.color_names)


def test_irefvla_scannet_fronts():
    folder = need(IREF / "Scannet" / "scene0010_01")
    s = load_scene(folder)
    known = ~np.isnan(s.fronts[:, 0])
    assert known.sum() == 14
    assert np.allclose(np.linalg.norm(s.fronts[known], axis=1), 1.0)


HEADER = (
    "object_id,region_id,raw_label,nyu_id,nyu40_id,nyu_label,nyu40_label,object_bbox_cx,object_bbox_cy,"
    "object_bbox_cz,object_bbox_xlength,object_bbox_ylength,object_bbox_zlength,object_bbox_heading,"
    "object_front_heading,object_color_r1,object_color_g1,object_color_b1,object_color_scheme1,"
    "object_color_scheme_percentage1,object_color_scheme_average_dist1,object_color_r2,object_color_g2,"
    "object_color_b2,object_color_scheme2,object_color_scheme_percentage2,object_color_scheme_average_dist2"
)


def write_iref(folder: Path, rows: list[str], header: str = HEADER, ply_points=None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "s1_object_result.csv").write_text(header + "\n" + "\n".join(rows) + "\n")
    (folder / "s1_region_result.csv").write_text(
        "region_id,region_label,region_bbox_cx,region_bbox_cy,region_bbox_cz,region_bbox_xlength,"
        "region_bbox_ylength,region_bbox_zlength,region_bbox_heading\n0,kitchen,1,1,1,4,4,2,0\n"
    )
    if ply_points is not None:
        from plyfile import PlyData, PlyElement

        arr = np.array([tuple(p) for p in ply_points], dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"),
                                                               ("region_id", "i4")])
        PlyData([PlyElement.describe(arr, "vertex")]).write(str(folder / "s1_free_space_pc_result.ply"))
    return folder


ROW0 = "0,0,floor,2,2,floor,floor,1,1,-0.05,4,4,0.1,0,_,160,82,45,brown,0.9,10,_,_,_,_,_,_"
ROW1 = "5,0,armchair,5,5,chair,chair,1,1,0.4,0.6,0.5,0.8,0.5,1.5707963,0,0,0,black,0.6,5,255,255,255,white,0.3,9"
ROW2 = "6,-1,cup,9,9,cup,otherprop,2,2,0.8,0.1,0.1,0.1,0,_,_,_,_,_,_,_,_,_,_,_,_,_"


def test_irefvla_tiny_folder_with_ply(tmp_path):
    folder = write_iref(tmp_path / "s1", [ROW0, ROW1, ROW2], ply_points=[(0.5, 0.5, 0.45, 0), (1.5, 0.5, 0.45, 0)])
    s = load_scene(folder)
    assert s.ids.tolist() == [0, 5, 6] and s.labels == ["floor", "armchair", "cup"]
    assert s.nyu_labels == ["floor", "chair", "cup"]
    assert s.color_names == [["brown"], ["black", "white"], []]
    assert np.isnan(s.colors[2]).all() and np.allclose(s.colors[1], [0, 0, 0])
    assert np.allclose(s.fronts[1], [0, 1], atol=1e-6) and np.isnan(s.fronts[0]).all()
    assert s.region_ids.tolist() == [0, 0, -1]
    assert s.free_space_source == "file" and np.allclose(s.free_space, [[0.5, 0.5, 0.45], [1.5, 0.5, 0.45]])
    assert s.regions[0].label == "kitchen"


def test_irefvla_without_ply_estimates(tmp_path):
    s = load_scene(write_iref(tmp_path / "s1", [ROW0, ROW1]))
    assert s.free_space_source == "estimated" and len(s.free_space) > 0


@pytest.mark.parametrize(
    "rows,header,expected",
    [
        ([ROW0], HEADER.replace("object_bbox_heading,", "heading_x,"), "missing column(s) ['object_bbox_heading']"),
        ([ROW0.replace(",1,1,-0.05,", ",1,abc,-0.05,")], HEADER, "row 2 (object 0): object_bbox_cy must be a number"),
        ([ROW0, ROW0], HEADER, "row 3 (object 0): duplicate object_id 0 (also row 2)"),
        ([ROW0.replace(",4,4,0.1,", ",4,-4,0.1,")], HEADER, "row 2 (object 0): object_bbox_ylength is negative (-4)"),
        ([ROW0.replace(",1,1,-0.05,", ",1,nan,-0.05,")], HEADER, "row 2 (object 0): NaN for object_bbox_cy"),
        ([ROW0.replace(",1,1,-0.05,", ",1,inf,-0.05,")], HEADER, "object_bbox_cy is not finite"),
        ([ROW0.replace("0,0,floor", "x,0,floor", 1)], HEADER, "row 2: object_id must be an integer"),
        ([ROW0.replace(",_,160,82,45,", ",up,160,82,45,")], HEADER, "object_front_heading must be a number"),
        ([ROW0.replace(",160,82,45,", ",360,82,45,")], HEADER, "colour values must be in 0..255"),
    ],
)
def test_irefvla_validation_errors(tmp_path, rows, header, expected):
    folder = write_iref(tmp_path / "s1", rows, header=header)
    with pytest.raises(SceneFormatError) as ei:
        load_scene(folder)
    assert "s1_object_result.csv" in str(ei.value) and expected in str(ei.value), str(ei.value)


def test_bad_ply_is_reported(tmp_path):
    folder = write_iref(tmp_path / "s1", [ROW0])
    (folder / "s1_free_space_pc_result.ply").write_bytes(b"not a ply at all")
    with pytest.raises(SceneFormatError, match=r"s1_free_space_pc_result\.ply: not a readable PLY"):
        load_scene(folder)


def test_ply_without_z(tmp_path):
    from plyfile import PlyData, PlyElement

    from sort3d.scene.freespace import read_free_space_ply

    arr = np.array([(0.0, 1.0)], dtype=[("x", "f4"), ("y", "f4")])
    p = tmp_path / "f.ply"
    PlyData([PlyElement.describe(arr, "vertex")]).write(str(p))
    with pytest.raises(ValueError, match=r"lacks property \['z'\]"):
        read_free_space_ply(p)


def test_real_ply_reading():
    p = need(IREF / "Unity" / "loft" / "loft_free_space_pc_result.ply")
    from sort3d.scene.freespace import read_free_space_ply

    pts, reg = read_free_space_ply(p)
    assert pts.shape == (193, 3) and reg is not None and len(reg) == 193 and np.isfinite(pts).all()


def test_region_csv_errors(tmp_path):
    folder = write_iref(tmp_path / "s1", [ROW0])
    (folder / "s1_region_result.csv").write_text("region_id,region_label\n0,a\n")
    with pytest.raises(SceneFormatError, match=r"s1_region_result\.csv: missing column"):
        load_scene(folder)


# ---------------------------------------------------------------------------------------- demo
def test_demo_scene_contents():
    s = load_demo_scene()
    assert 30 <= s.n <= 60 and s.scene_id == "demo_studio"
    labels = set(s.labels)
    for lab in ("door", "window", "closet", "closet door", "bed", "sofa", "table", "chair", "lamp", "plant",
                "bookshelf", "tv", "pillow", "trash can", "rug", "floor", "wall"):
        assert lab in labels, lab
    assert 3 <= s.labels.count("chair") <= 5 and s.labels.count("lamp") >= 3
    assert s.free_space_source == "estimated" and len(s.free_space) > 200
    assert s.has_obb.any() and (~np.isnan(s.fronts[:, 0])).sum() >= 8
    assert sum(c is not None for c in s.captions) >= 5
    assert not np.isnan(s.colors).any()


def test_demo_file_matches_generator():
    from importlib import resources

    from sort3d.data.demo import make_demo as mod

    stored = json.loads(resources.files("sort3d").joinpath("data/demo/demo_scene.json").read_text())
    assert mod.build_dict() == stored  # deterministic and up to date


def test_zero_depth_front_point_falls_back_to_heading(tmp_path):
    """A front point on the obb centre (zero-depth box) gives front = heading + pi, not unknown."""
    import json
    import math

    import numpy as np

    from sort3d.scene.io import load_scene

    obj = {
        "id": 0, "label": "tv", "center": [1.0, 1.0, 1.0], "size": [0.0, 1.0, 0.6],
        "obb": {"center": [1.0, 1.0, 1.0], "size": [0.0, 1.0, 0.6], "heading": 0.5},
        "front_point": [1.0, 1.0, 1.0],
    }
    p = tmp_path / "s.json"
    p.write_text(json.dumps({"scene_id": "s", "objects": [obj]}))
    sc = load_scene(p)
    np.testing.assert_allclose(sc.fronts[0], [-math.cos(0.5), -math.sin(0.5)], atol=1e-9)
