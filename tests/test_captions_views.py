"""Visibility, occlusion, best views, crops and object pixels against rendered ground truth."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from captions_support import occlusion_poses, occlusion_scene, painted_frames
from sort3d.captions.boxes import scene_boxes
from sort3d.captions.camera import Camera, look_at
from sort3d.captions.frames import load_frames
from sort3d.captions.synthetic import pinhole_camera, render, write_frames
from sort3d.captions.views import crops, cut, level_boxes, object_mask, view_stats
from sort3d.scene.model import make_scene

ROOM = (np.zeros(3), np.array([8.0, 6.0, 3.0]))


@pytest.fixture(scope="module")
def occl(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("occl") / "frames"
    scene, colors = occlusion_scene()
    write_frames(root, scene, colors, pinhole_camera(160, 120), occlusion_poses(), room=ROOM)
    return root


def test_occluded_view_scores_zero_and_best_view_is_the_closest(occl: Path) -> None:
    scene, _ = occlusion_scene()
    fs = load_frames(occl)
    st = view_stats(fs, *scene_boxes(scene))
    assert st.visible[0, 0] < 0.05 and st.score[0, 0] == 0  # the box behind the panel
    assert st.in_image[0, 0] > 0.9  # ... although it projects inside the image
    assert st.visible[0, 1] > 0.95 and st.visible[0, 2] > 0.95
    assert st.area[0, 1] > st.area[0, 2]  # closer view is bigger
    assert st.best(0, 3) == [1, 2]
    assert st.unoccluded[1, 0] == 1.0  # the panel itself is in plain view ...
    assert st.in_image[1, 0] < 0.6  # ... but wider than the image


def test_without_depth_occlusion_is_unknown(occl: Path, tmp_path: Path) -> None:
    d = tmp_path / "f"
    shutil.copytree(occl, d)
    shutil.rmtree(d / "depth")
    scene, _ = occlusion_scene()
    st = view_stats(load_frames(d), *scene_boxes(scene))
    assert st.visible[0, 0] > 0.9  # no depth: nothing can be called hidden


@pytest.mark.parametrize("model", ["pinhole", "equirectangular"])
def test_visible_fraction_matches_rendered_pixels(tmp_path: Path, model: str) -> None:
    scene, painted, colors, cam, poses, rendered = painted_frames(tmp_path / "f", 10, 8, model=model, seed=2)
    fs = load_frames(tmp_path / "f")
    st = view_stats(fs, *scene_boxes(scene))
    # the whole projection, also outside the image: the same camera on a 3x larger canvas whose
    # centre is the real image
    if model == "pinhole":
        K = cam.K.copy()
        K[0, 2] += cam.width
        K[1, 2] += cam.height
        big = Camera("pinhole", 3 * cam.width, 3 * cam.height, K)
    else:
        big = cam
    checked = 0
    for f, r in enumerate(rendered):
        for k in range(scene.n):
            one = (scene.obb_center[k:k + 1], scene.obb_size[k:k + 1], scene.obb_heading[k:k + 1], colors[k:k + 1])
            canvas = render(big, poses[f], *one, noise=0).ids == 0
            alone = canvas[cam.height:2 * cam.height, cam.width:2 * cam.width] if model == "pinhole" else canvas
            whole = canvas.sum()
            if whole < 300:
                continue
            truth = (r.ids == k).sum() / whole
            assert st.visible[k, f] == pytest.approx(truth, abs=0.15), (k, f)
            assert st.in_image[k, f] == pytest.approx(alone.sum() / whole, abs=0.15), (k, f)
            checked += 1
            if truth > 0.98 and model == "pinhole":
                ys, xs = np.nonzero(alone)
                x0, y0, x1, y1 = st.bbox[k, f]
                assert abs(x0 - xs.min()) <= 2 and abs(x1 - 1 - xs.max()) <= 2
                assert abs(y0 - ys.min()) <= 2 and abs(y1 - 1 - ys.max()) <= 2
    assert checked >= 10


def test_equirect_object_across_the_seam(tmp_path: Path) -> None:
    # the camera looks along +x; a box straight behind it sits on the left / right image edge
    scene = make_scene("seam", [{"id": 7, "label": "box", "center": [1.0, 3.0, 1.0], "size": [0.6, 0.8, 0.8]}])
    cam = Camera("equirectangular", 360, 180)
    T = look_at([4.0, 3.0, 1.2], [6.0, 3.0, 1.2])
    write_frames(tmp_path / "f", scene, np.array([[200, 35, 35]], float), cam, T[None], room=ROOM)
    fs = load_frames(tmp_path / "f")
    st = view_stats(fs, *scene_boxes(scene))
    x0, y0, x1, y1 = st.bbox[0, 0]
    r = render(cam, T, scene.obb_center, scene.obb_size, scene.obb_heading, np.array([[200, 35, 35.0]]), noise=0)
    cols = np.nonzero((r.ids == 0).any(0))[0]
    assert cols.min() == 0 and cols.max() == 359  # really split by the seam
    width = len(cols)
    assert abs((x1 - x0) - width) <= 3
    assert x0 < 0 < x1 or x0 < 360 < x1
    tight = crops(fs, 0, st.bbox[0, 0])[0]
    assert tight.shape[1] == x1 - x0
    red = (tight[..., 0] > 150) & (tight[..., 1] < 90)
    assert abs(int(red.sum()) - int((r.ids == 0).sum())) <= 0.05 * (r.ids == 0).sum()  # all of it, wrapped
    mask, used_depth = object_mask(fs, 0, st.bbox[0, 0], scene.obb_center[0], scene.obb_size[0], 0.0)
    truth = cut(r.ids, tuple(int(v) for v in st.bbox[0, 0]), True) == 0
    # a subset of the object's pixels, most of them (the 1-pixel erosion costs ~20 % of a 260-pixel object)
    assert used_depth and mask.sum() >= 0.7 * truth.sum() and not (mask & ~truth).any()


def test_crop_levels_nest_and_are_clamped(occl: Path) -> None:
    scene, _ = occlusion_scene()
    fs = load_frames(occl)
    st = view_stats(fs, *scene_boxes(scene))
    boxes = level_boxes(st.bbox[0, 1], fs.camera)
    for (a0, b0, a1, b1), (c0, d0, c1, d1) in zip(boxes, boxes[1:], strict=False):
        assert c0 <= a0 and d0 <= b0 and c1 >= a1 and d1 >= b1
    for x0, y0, x1, y1 in boxes:
        assert 0 <= x0 < x1 <= fs.camera.width and 0 <= y0 < y1 <= fs.camera.height
    cs = crops(fs, 1, st.bbox[0, 1])
    assert [c.shape[:2] for c in cs] == [(y1 - y0, x1 - x0) for x0, y0, x1, y1 in boxes]
    # a box at the image border: the wide level is clamped, not shifted
    edge = level_boxes(np.array([0, 0, 20, 10]), fs.camera)
    assert edge[2][:2] == (0, 0) and edge[2][2:] == (30, 15)


def test_object_mask_excludes_the_occluder(tmp_path: Path) -> None:
    # a red box partly hidden by a blue post: depth keeps only the red pixels; the silhouette takes both
    scene = make_scene("post", [
        {"id": 1, "label": "box", "center": [4.0, 3.0, 0.5], "size": [1.0, 1.0, 1.0]},
        {"id": 2, "label": "post", "center": [2.6, 3.0, 0.6], "size": [0.2, 0.3, 1.2]},
    ])
    colors = np.array([[200, 35, 35], [45, 90, 200]], float)
    T = look_at([1.0, 3.0, 1.0], [4.0, 3.0, 0.5])
    write_frames(tmp_path / "d", scene, colors, pinhole_camera(160, 120), T[None], room=ROOM)
    write_frames(tmp_path / "n", scene, colors, pinhole_camera(160, 120), T[None], room=ROOM, depth=False)
    for sub, want_blue in (("d", False), ("n", True)):
        fs = load_frames(tmp_path / sub)
        st = view_stats(fs, *scene_boxes(scene))
        assert 0.3 < st.visible[0, 0] < 0.95 or sub == "n"
        m, used = object_mask(fs, 0, st.bbox[0, 0], scene.obb_center[0], scene.obb_size[0], 0.0)
        assert used is (sub == "d")
        x0, y0, x1, y1 = st.bbox[0, 0]
        px = fs.color(0)[y0:y1, x0:x1][m].astype(int)
        blue = ((px[:, 2] > 150) & (px[:, 0] < 100)).mean()
        assert bool(blue > 0.05) == want_blue, (sub, blue)
