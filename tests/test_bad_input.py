"""Bad input end to end, with the real offline compiler: the CLI and the Python API
(`sort3d.engine.ground`) answer clearly or fail with a clear error, never with a traceback."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from sort3d.cli import app
from sort3d.engine import GroundingError, ground
from sort3d.scene.io import SceneFormatError, load_demo_scene, load_scene, save_scene
from sort3d.scene.model import make_scene

runner = CliRunner()

ODD = {
    "10kB": ("the chair next to the window and " * 320)[:10_000],
    "10kB-one-word": "x" * 10_000,
    "french": "la chaise près de la fenêtre",
    "chinese": "窗户旁边的椅子",
    "word-soup": "left the between ,,, second not of of facing !!",
    "digits": "12345 678",
}


@pytest.fixture(scope="module")
def demo_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("scene") / "demo.json"
    save_scene(load_demo_scene(), p)
    return p


@pytest.fixture(scope="module")
def no_chair_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("scene") / "nochair.json"
    p.write_text(json.dumps({"scene_id": "nochair", "objects": [
        {"id": 1, "label": "table", "center": [0, 0, 0.4], "size": [1, 1, 0.8]},
        {"id": 2, "label": "window", "center": [0, 2, 1.5], "size": [1, 0.1, 1]},
    ]}))
    return p


def _cli(*args):
    r = runner.invoke(app, list(args))
    # typer's runner catches exceptions: an uncaught one would be a traceback for the user
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in r.output
    return r


@pytest.mark.parametrize("name", sorted(ODD))
def test_cli_odd_utterances_give_json(demo_path, name):
    r = _cli("ground", "--scene", str(demo_path), ODD[name])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["target_id"] is None or isinstance(out["target_id"], int)
    if out["target_id"] is None:
        assert out["errors"], "no answer must come with a reason"
    assert isinstance(out["ignored_words"], list)


def test_cli_non_english_words_are_listed_whole(demo_path):
    out = json.loads(_cli("ground", "--scene", str(demo_path), ODD["french"]).stdout)
    assert out["target_id"] is None
    assert {"chaise", "près", "fenêtre"} <= set(out["ignored_words"])


@pytest.mark.parametrize("text", ["", "  ", "\n\t"])
def test_cli_empty_utterance_is_an_error(demo_path, text):
    r = _cli("ground", "--scene", str(demo_path), text)
    assert r.exit_code == 2 and "empty" in r.output


def test_cli_unknown_scene_paths(tmp_path):
    for p in (tmp_path / "nope.json", tmp_path / "nope_folder", tmp_path):
        r = _cli("ground", "--scene", str(p), "the chair")
        assert r.exit_code == 2
        assert str(p.name) in r.output or "does not exist" in r.output


def test_cli_scene_without_the_class(no_chair_path):
    out = json.loads(_cli("ground", "--scene", str(no_chair_path), "the chair next to the window").stdout)
    assert out["target_id"] is None
    assert any("no object labelled 'chair'" in e for e in out["errors"])
    r = _cli("ground", "--scene", str(no_chair_path), "--explain", "the chair next to the window")
    assert r.exit_code == 0 and "chair" in r.stdout


def test_cli_navigation_to_an_absent_class(no_chair_path):
    out = json.loads(_cli("ground", "--scene", str(no_chair_path), "go to the chair").stdout)
    assert not out.get("steps")
    assert any("chair" in e for e in out["errors"])


@pytest.mark.parametrize("name", sorted(ODD))
def test_api_odd_utterances(name):
    d = ground(load_demo_scene(), ODD[name]).to_dict()
    assert d["target_id"] is None or isinstance(d["target_id"], int)
    if d["target_id"] is None:
        assert d["errors"]
    json.dumps(d)  # plain JSON
    assert all(len(e) < 1000 for e in d["errors"])  # a 10 kB word is not echoed back whole


def test_api_errors_and_absent_class(no_chair_path):
    scene = load_scene(no_chair_path)
    d = ground(scene, "the chair").to_dict()
    assert d["target_id"] is None and any("no object labelled 'chair'" in e for e in d["errors"])
    for bad in ("", "   ", None, 3):
        with pytest.raises(GroundingError):
            ground(scene, bad)
    with pytest.raises(GroundingError):
        ground("scene.json", "the chair")
    d = ground(make_scene("empty", []), "the chair").to_dict()
    assert d["target_id"] is None and d["errors"]
    with pytest.raises(SceneFormatError, match="no such file"):
        load_scene(no_chair_path.parent / "missing.json")
