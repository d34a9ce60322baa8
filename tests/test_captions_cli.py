"""``sort3d caption`` and ``sort3d bench caption`` end to end."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from captions_support import painted_frames
from sort3d.cli import app
from sort3d.scene.io_native import load_native, save_native

runner = CliRunner()


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    scene, names, colors, cam, poses, rendered = painted_frames(root / "frames", 8, 10, seed=6)
    save_native(scene, root / "scene.json")
    return root, scene, names


def test_caption_writes_the_scene(setup, tmp_path: Path) -> None:
    root, scene, names = setup
    out = tmp_path / "out.json"
    r = runner.invoke(app, ["caption", "--scene", str(root / "scene.json"), "--frames", str(root / "frames"),
                            "--out", str(out), "--report", str(tmp_path / "rep.json"), "--crops", str(tmp_path / "crops")])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert summary["captioned"] >= 6 and summary["camera"] == "pinhole"
    new = load_native(out, estimate_free=False)
    got = {int(i): (c, n) for i, c, n in zip(new.ids, new.captions, new.color_names, strict=True)}
    hits = sum(got[int(i)][1][:1] == [names[k]] for k, i in enumerate(scene.ids) if got[int(i)][0])
    assert hits >= summary["captioned"] - 1
    raw = json.loads(out.read_text())
    assert any("caption" in o and "color_names" in o for o in raw["objects"])
    rep = json.loads((tmp_path / "rep.json").read_text())
    assert rep["frames"] == 10 and len(rep["objects"]) == 8
    assert any((tmp_path / "crops").glob("*/view0_*_tight.jpg"))


def test_caption_subset_and_camera_flag(setup, tmp_path: Path) -> None:
    root, scene, _ = setup
    ids = f"{int(scene.ids[0])},{int(scene.ids[1])}"
    r = runner.invoke(app, ["caption", "--scene", str(root / "scene.json"), "--frames", str(root / "frames"),
                            "--objects", ids, "--camera", "pinhole", "--out", str(tmp_path / "o.json")])
    assert r.exit_code == 0, r.output
    new = load_native(tmp_path / "o.json", estimate_free=False)
    assert all(c is None for c in new.captions[2:])


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--objects", "1,x"], "comma-separated integer ids"),
        (["--objects", "999"], "are not in scene"),
        (["--vlm-base-url", "http://127.0.0.1:9/v1"], "go together"),
        (["--clip-model", "ViT-S-32-alt"], "go together"),
        (["--camera", "fisheye"], "unknown camera model"),
    ],
)
def test_caption_bad_input(setup, tmp_path: Path, extra, match) -> None:
    root, _, _ = setup
    r = runner.invoke(app, ["caption", "--scene", str(root / "scene.json"), "--frames", str(root / "frames"),
                            "--out", str(tmp_path / "o.json"), *extra])
    assert r.exit_code == 2 and match in r.output, r.output


def test_caption_bad_frames_folder(setup, tmp_path: Path) -> None:
    root, _, _ = setup
    (tmp_path / "empty" / "color").mkdir(parents=True)
    r = runner.invoke(app, ["caption", "--scene", str(root / "scene.json"), "--frames", str(tmp_path / "empty"),
                            "--out", str(tmp_path / "o.json")])
    assert r.exit_code == 2 and "no colour frames" in r.output


def test_bench_caption_small(tmp_path: Path) -> None:
    r = runner.invoke(app, ["bench", "caption", "--scenes", "1", "--objects", "6", "--frames", "8", "--width", "120",
                            "--height", "90", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["objects"] == 6 and 0.0 <= s["color_agreement"] <= 1.0 and s["ms_per_object"] > 0
    assert len(s["per_scene"]) == 1
