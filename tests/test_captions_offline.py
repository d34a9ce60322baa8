"""The offline captioner: painted colours come back as colour names; captions feed the engine."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from captions_support import painted_frames
from sort3d.captions.camera import look_at
from sort3d.captions.colors import base_name, box_words, dominant_colors, offline_caption
from sort3d.captions.errors import CaptionError
from sort3d.captions.frames import load_frames
from sort3d.captions.pipeline import CaptionOptions, apply_captions, caption_colors, caption_scene
from sort3d.captions.synthetic import PAINTS, pinhole_camera, write_frames
from sort3d.engine import ground
from sort3d.scene.attributes import MATCH, attribute_score, object_attributes
from sort3d.scene.io_native import scene_from_dict, scene_to_dict
from sort3d.scene.model import make_scene

ROOM = (np.zeros(3), np.array([8.0, 6.0, 3.0]))


@pytest.fixture(scope="module", params=["pinhole", "equirectangular"])
def painted(request, tmp_path_factory):
    root = tmp_path_factory.mktemp(f"painted_{request.param}") / "frames"
    scene, names, colors, cam, poses, rendered = painted_frames(root, 12, 14, model=request.param, seed=1)
    return scene, names, load_frames(root), rendered


def test_painted_colour_is_named_first(painted) -> None:
    scene, names, fs, rendered = painted
    new, rep = caption_scene(scene, fs)
    seen = {int(k) for r in rendered for k in np.unique(r.ids) if k >= 0}
    captioned = [o for o in rep["objects"] if o["caption"] is not None]
    assert len(captioned) >= 0.8 * len(seen)
    right = [o for o in captioned if o["color_names"][:1] == [names[scene.index_of(o["id"])]]]
    assert len(right) >= 0.95 * len(captioned), [(o["id"], o["color_names"]) for o in captioned]
    for o in captioned:
        k = scene.index_of(o["id"])
        assert o["caption"].startswith(f"The {scene.labels[k]} is ")
        assert len(o["views"]) <= 3 and o["views"][0]["score"] >= o["views"][-1]["score"]
        assert o["colors"]["depth"] is True
        assert new.captions[k] == o["caption"] and new.color_names[k] == o["color_names"]
    # objects never seen are left without a caption (and said so)
    for o in rep["objects"]:
        if scene.index_of(o["id"]) not in seen:
            assert o["caption"] is None and "not visible" in o["note"]


def test_captioned_scene_scores_the_painted_colour(painted) -> None:
    scene, names, fs, _ = painted
    new, rep = caption_scene(scene, fs)
    rows = [scene.index_of(o["id"]) for o in rep["objects"] if o["caption"]]
    for k in rows:
        assert attribute_score(new, [k], names[k])[0] >= MATCH
    assert np.isnan(scene.colors).all() and not np.isnan(new.colors[rows]).any()  # RGB filled in
    back = scene_from_dict(scene_to_dict(new), estimate_free=False)
    assert back.captions == new.captions and back.color_names == new.color_names


def test_ground_uses_the_captions(tmp_path: Path) -> None:
    # two chairs differing only by colour: without captions the request is a guess, with them it is exact
    scene = make_scene("chairs", [
        {"id": 1, "label": "chair", "center": [3.0, 2.0, 0.45], "size": [0.6, 0.6, 0.9]},
        {"id": 2, "label": "chair", "center": [5.0, 4.0, 0.45], "size": [0.6, 0.6, 0.9]},
    ])
    colors = np.array([PAINTS["red"], PAINTS["green"]], float)
    poses = np.stack([look_at([1.0, 1.0, 1.5], [3.0, 2.0, 0.45]), look_at([7.0, 5.0, 1.5], [5.0, 4.0, 0.45])])
    write_frames(tmp_path / "f", scene, colors, pinhole_camera(160, 120), poses, room=ROOM)
    new, _ = caption_scene(scene, load_frames(tmp_path / "f"))
    assert new.color_names == [["red"], ["green"]]
    assert ground(new, "the green chair").to_dict()["target_id"] == 2
    assert ground(new, "the red chair").to_dict()["target_id"] == 1


def test_two_colour_object(tmp_path: Path) -> None:
    # one scene object rendered as a white top over a blue bottom (equal heights)
    scene = make_scene("two", [{"id": 5, "label": "cabinet", "center": [4.0, 3.0, 0.5], "size": [0.8, 0.8, 1.0]}])
    geo = (np.array([[4.0, 3.0, 0.25], [4.0, 3.0, 0.75]]), np.array([[0.8, 0.8, 0.5]] * 2), np.zeros(2),
           np.array([PAINTS["blue"], PAINTS["white"]], float))
    poses = np.stack([look_at([2.0, 3.0, 0.6], [4.0, 3.0, 0.5]), look_at([4.0, 5.0, 0.6], [4.0, 3.0, 0.5])])
    write_frames(tmp_path / "f", scene, np.zeros((1, 3)), pinhole_camera(160, 120), poses, room=ROOM, geometry=geo)
    _, rep = caption_scene(scene, load_frames(tmp_path / "f"))
    o = rep["objects"][0]
    assert set(o["color_names"]) == {"blue", "white"}
    assert "blue" in o["caption"] and "white" in o["caption"]


def test_dominant_colors_exact() -> None:
    red, blue = np.array(PAINTS["red"]), np.array(PAINTS["blue"])
    px = np.array([red] * 700 + [blue] * 300)
    s = dominant_colors(px)
    assert s.names == ["red", "blue"] and s.shares == pytest.approx([0.7, 0.3], abs=0.01)
    assert dominant_colors(np.array([red] * 90 + [blue] * 10)).names == ["red"]
    empty = dominant_colors(np.zeros((0, 3)))
    assert empty.names == [] and empty.rgb is None
    dark = dominant_colors(np.array([[62, 48, 40]] * 50))
    assert dark.names == ["dark brown"] and dark.bases == ["brown"]
    assert base_name("light gray") == "gray" and base_name("maroon") == "maroon"


def test_caption_text_and_box_words() -> None:
    scene = make_scene("s", [
        {"id": 1, "label": "table", "center": [0, 0, 0.4], "size": [2.0, 1.0, 0.8]},
        {"id": 2, "label": "table", "center": [3, 0, 0.3], "size": [0.6, 0.6, 0.6]},
    ])
    a = object_attributes(scene)
    assert a[0]["size"] == "big" and a[1]["size"] == "small"
    assert box_words(scene, 0)[0] == "big" and box_words(scene, 1)[0] == "small"
    s = dominant_colors(np.array([PAINTS["red"]] * 10))
    assert offline_caption("table", s, ["big", "tall"]) == "The table is red, big and tall."
    assert offline_caption("table", dominant_colors(np.zeros((0, 3))), ["small"]) == "The table is small."


def test_caption_colours_parser() -> None:
    assert caption_colors("The sofa is dark grey and tan, fabric, with light blue cushions.") == ["gray", "beige", "blue"]
    assert caption_colors("The lamp is light, metal.") == []


def test_subset_and_keep_existing(painted) -> None:
    scene, names, fs, _ = painted
    ids = [int(scene.ids[0]), int(scene.ids[3])]
    new, rep = caption_scene(scene, fs, ids)
    assert [o["id"] for o in rep["objects"]] == ids
    assert all(c is None for k, c in enumerate(new.captions) if int(scene.ids[k]) not in ids)
    pre = apply_captions(scene, [])
    pre.captions[0] = "The chair is old."
    kept, _ = caption_scene(pre, fs, ids, options=CaptionOptions(overwrite=False))
    assert kept.captions[0] == "The chair is old."
    with pytest.raises(CaptionError, match=r"\[999\] are not in scene"):
        caption_scene(scene, fs, [999])


def test_crops_on_disk(painted, tmp_path: Path) -> None:
    scene, names, fs, _ = painted
    _, rep = caption_scene(scene, fs, crops_dir=tmp_path / "crops")
    o = next(o for o in rep["objects"] if o["caption"])
    d = tmp_path / "crops" / f"{o['id']}_{scene.labels[scene.index_of(o['id'])]}"
    files = sorted(p.name for p in d.glob("*.jpg"))
    assert len(files) == 3 * len(o["views"])
    assert {f.rsplit("_", 1)[1] for f in files} == {"tight.jpg", "context.jpg", "wide.jpg"}
    assert (d / "caption.json").exists()
