"""Frames folders: the ScanNet layout loads; every bad file gets an error naming it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from captions_support import occlusion_poses, occlusion_scene
from sort3d.captions.errors import CaptionError
from sort3d.captions.frames import load_frames
from sort3d.captions.synthetic import pinhole_camera, write_frames


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("frames") / "good"
    scene, colors = occlusion_scene()
    write_frames(root, scene, colors, pinhole_camera(64, 48), occlusion_poses(), room=(np.zeros(3), np.array([8, 6, 3.0])))
    return root


def _copy(good: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "f"
    shutil.copytree(good, dst)
    return dst


def test_loads_the_scannet_layout(good: Path) -> None:
    fs = load_frames(good)
    assert len(fs) == 3 and fs.frame_ids == [0, 1, 2]
    assert fs.camera.model == "pinhole" and (fs.camera.width, fs.camera.height) == (64, 48)
    assert fs.has_depth.all() and fs.depth_camera is not None
    assert fs.color(0).shape == (48, 64, 3) and fs.color(0).dtype == np.uint8
    d = fs.depth(1)
    assert d is not None and d.dtype == np.float32 and 0.5 < float(d[d > 0].min()) < 10
    assert np.allclose(fs.poses[0], np.loadtxt(good / "pose" / "0.txt"))


def test_stride_and_max_frames(good: Path) -> None:
    assert load_frames(good, stride=2).frame_ids == [0, 2]
    assert load_frames(good, max_frames=1).frame_ids == [0]


def test_camera_flag_overrides_camera_json(good: Path) -> None:
    assert load_frames(good, camera="equirectangular").camera.model == "equirectangular"


def test_depth_optional(good: Path, tmp_path: Path) -> None:
    d = _copy(good, tmp_path)
    shutil.rmtree(d / "depth")
    fs = load_frames(d)
    assert not fs.has_depth.any() and fs.depth(0) is None
    (d / "depth").mkdir()
    shutil.copy(good / "depth" / "1.png", d / "depth" / "1.png")
    assert load_frames(d).has_depth.tolist() == [False, True, False]


def test_non_finite_pose_is_skipped(good: Path, tmp_path: Path) -> None:
    d = _copy(good, tmp_path)
    (d / "pose" / "1.txt").write_text("-inf -inf -inf -inf\n" * 4)
    fs = load_frames(d)
    assert fs.frame_ids == [0, 2] and "1.txt" in fs.skipped[0]


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: shutil.rmtree(d / "color"), r"color: missing"),
        (lambda d: (d / "pose" / "2.txt").unlink(), r"pose/2\.txt: missing"),
        (lambda d: (d / "pose" / "0.txt").write_text("1 0 0\n0 1 0\n0 0 1\n"), r"0\.txt: pose must be a 4x4"),
        (lambda d: (d / "pose" / "0.txt").write_text("1 0 0 0\n0 1 0 0\n0 0 1 x\n0 0 0 1\n"), r"numbers only"),
        (lambda d: (d / "pose" / "0.txt").write_text("2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n"), r"not a rotation"),
        (lambda d: (d / "pose" / "0.txt").write_text("1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n"), r"last row"),
        (lambda d: (d / "intrinsic" / "intrinsic_color.txt").unlink(), r"intrinsic_color\.txt: missing"),
        (lambda d: (d / "intrinsic" / "intrinsic_color.txt").write_text("0 0 1\n0 1 1\n0 0 1\n"), r"fx, fy > 0"),
        (lambda d: (d / "color" / "1.jpg").write_bytes(b"not a jpeg"), r"1\.jpg: not a readable image"),
        (lambda d: Image.new("RGB", (10, 10)).save(d / "color" / "2.jpg"), r"2\.jpg: image is 10x10"),
        (lambda d: Image.new("RGB", (64, 48)).save(d / "depth" / "0.png"), r"0\.png: depth must be a single-channel 16-bit"),
        (lambda d: (d / "color" / "0.jpg").rename(d / "color" / "first.jpg"), r"first\.jpg: frame files must be named"),
        (lambda d: (d / "camera.json").write_text("{nope"), r"camera\.json: not valid JSON"),
        (lambda d: (d / "camera.json").write_text(json.dumps({"model": "fisheye"})), r"model must be one of"),
        (lambda d: (d / "camera.json").write_text(json.dumps({"lens": 1})), r"unknown field"),
        (lambda d: (d / "camera.json").write_text(json.dumps({"depth_scale": -1})), r"depth_scale must be a positive"),
    ],
)
def test_bad_files_name_the_file(good: Path, tmp_path: Path, mutate, match: str) -> None:
    d = _copy(good, tmp_path)
    mutate(d)
    with pytest.raises(CaptionError, match=match):
        load_frames(d)


def test_depth_size_mismatch_needs_depth_intrinsics(good: Path, tmp_path: Path) -> None:
    d = _copy(good, tmp_path)
    (d / "intrinsic" / "intrinsic_depth.txt").unlink()
    for i in range(3):
        Image.fromarray(np.full((24, 32), 1000, np.uint16)).save(d / "depth" / f"{i}.png")
    with pytest.raises(CaptionError, match=r"intrinsic_depth\.txt: missing"):
        load_frames(d)


def test_missing_folder() -> None:
    with pytest.raises(CaptionError, match="does not exist"):
        load_frames("/nonexistent/frames")


def test_all_poses_invalid(good: Path, tmp_path: Path) -> None:
    d = _copy(good, tmp_path)
    for i in range(3):
        (d / "pose" / f"{i}.txt").write_text("nan nan nan nan\n" * 4)
    with pytest.raises(CaptionError, match="no usable frames"):
        load_frames(d)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.text(max_size=120), which=st.sampled_from(["pose/0.txt", "intrinsic/intrinsic_color.txt", "camera.json"]))
def test_garbage_files_give_clear_errors(good: Path, tmp_path_factory, text: str, which: str) -> None:
    d = tmp_path_factory.mktemp("fuzz") / "f"
    shutil.copytree(good, d)
    (d / which).write_text(text, encoding="utf-8")
    try:
        fs = load_frames(d)
    except CaptionError as e:
        assert str(e)  # a message, never another exception type
    else:
        assert len(fs) >= 2
