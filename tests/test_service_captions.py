"""Lazy captions in the HTTP service (``sort3d serve --frames DIR``): per stored scene, only the
objects a request needs, once; TestClient and a real uvicorn process."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

pytest.importorskip("fastapi")
httpx = pytest.importorskip("httpx")
from fastapi.testclient import TestClient  # noqa: E402

from captions_support import fake_vlm_server, painted_frames  # noqa: E402
from sort3d.captions.config import CaptionerConfig  # noqa: E402
from sort3d.scene.io import scene_to_dict  # noqa: E402
from sort3d.service.app import ServiceConfig, create_app  # noqa: E402
from sort3d.service.procs import sort3d_server  # noqa: E402
from test_service_api import _stable  # noqa: E402  (the result without its timings)


@pytest.fixture(scope="module")
def painted(tmp_path_factory):
    root = tmp_path_factory.mktemp("svc_frames")
    scene, names, *_ = painted_frames(root / "synthetic_1", 12, 14, seed=1)
    return root, scene, names


def _chairs(scene, names):
    rows = [k for k, lab in enumerate(scene.labels) if lab == "chair"]
    return rows, [int(scene.ids[k]) for k in rows]


def _client(root: Path | None) -> TestClient:
    caps = None if root is None else CaptionerConfig(frames=str(root)).to_dict()  # a dict, as in the spec
    return TestClient(create_app(ServiceConfig(captions=caps)), raise_server_exceptions=False)


def test_stored_scene_is_captioned_lazily_once(painted) -> None:
    root, scene, names = painted
    rows, chairs = _chairs(scene, names)
    doc = scene_to_dict(scene, include_free_space=False)
    sid = scene.scene_id
    with _client(root) as c:
        assert c.put(f"/scenes/{sid}", json=doc).status_code == 201
        assert c.get(f"/scenes/{sid}/captions").json()["captioned"] == []
        a = c.post(f"/scenes/{sid}/ground", json={"utterance": f"the {names[rows[1]]} chair"}).json()
        assert a["target_id"] == chairs[1]
        assert a["captions"]["captioned"] == sorted(chairs) and a["captions"]["stages"] == ["utterance"]
        assert a["timing_ms"]["caption"] > 0
        b = c.post(f"/scenes/{sid}/ground", json={"utterance": f"the {names[rows[0]]} chair"}).json()
        assert b["target_id"] == chairs[0]
        assert b["captions"]["captioned"] == [] and b["captions"]["reused"] == sorted(chairs)
        rep = c.get(f"/scenes/{sid}/captions").json()
        assert rep["frames"] is True and rep["n_frames"] == 14 and rep["camera"] == "pinhole"
        assert [o["id"] for o in rep["captioned"]] == sorted(chairs)
        assert all(o["caption"].startswith("The chair is ") for o in rep["captioned"])
        # the stored document is not changed by captioning
        assert all("caption" not in o for o in c.get(f"/scenes/{sid}").json()["scene"]["objects"])
        # moving a chair (a new revision): that chair only is captioned again
        moved = next(o for o in doc["objects"] if o["id"] == chairs[0])
        moved = {k: v for k, v in moved.items() if not k.startswith("aabb")}
        moved["center"] = [moved["center"][0] + 0.03, *moved["center"][1:]]
        assert c.patch(f"/scenes/{sid}/objects", json={"upsert": [moved]}).status_code == 200
        d = c.post(f"/scenes/{sid}/ground", json={"utterance": "the chair"}).json()
        assert d["captions"]["captioned"] == [chairs[0]] and d["captions"]["reused"] == [chairs[1]]


def test_scenes_without_frames_answer_as_before(painted) -> None:
    root, scene, names = painted
    doc = {**scene_to_dict(scene, include_free_space=False), "scene_id": "no_frames_here"}
    utter = {"utterance": "the chair next to the table"}
    outs = []
    for r in (root, None):
        with _client(r) as c:
            assert c.put("/scenes/no_frames_here", json=doc).status_code == 201
            outs.append(_stable(c.post("/scenes/no_frames_here/ground", json=utter).json()))
    assert "captions" not in outs[0] and outs[0] == outs[1]
    with _client(None) as c:
        c.put("/scenes/no_frames_here", json=doc)
        assert c.get("/scenes/no_frames_here/captions").status_code == 404
    with _client(root) as c:
        assert c.get("/scenes/missing/captions").status_code == 404


def test_a_bad_frames_folder_is_named_in_the_answer(painted, tmp_path) -> None:
    root, scene, names = painted
    shutil.copytree(root / scene.scene_id, tmp_path / scene.scene_id)
    (tmp_path / scene.scene_id / "pose" / "0.txt").write_text("1 2 3\n")
    with _client(tmp_path) as c:
        c.put(f"/scenes/{scene.scene_id}", json=scene_to_dict(scene, include_free_space=False))
        r = c.post(f"/scenes/{scene.scene_id}/ground", json={"utterance": "the chair"})
        assert r.status_code == 200
        out = r.json()
        assert out["target_id"] is not None and "captions" not in out
        assert any(e.startswith("captions: ") and "pose/0.txt" in e for e in out["errors"])
        assert "pose/0.txt" in c.get(f"/scenes/{scene.scene_id}/captions").json()["error"]


def test_serve_frames_flags_are_checked(tmp_path) -> None:
    from typer.testing import CliRunner

    from sort3d.cli import app

    runner = CliRunner()
    r = runner.invoke(app, ["serve", "--vlm-model", "x"])
    assert r.exit_code == 2 and "needs --frames" in r.output
    r = runner.invoke(app, ["serve", "--frames", str(tmp_path / "nope")])
    assert r.exit_code == 2 and "is not a folder" in r.output
    r = runner.invoke(app, ["serve", "--frames", str(tmp_path), "--vlm-model", "x"])
    assert r.exit_code == 2 and "--vlm-base-url and --vlm-model go together" in r.output
    assert "--frames" in runner.invoke(app, ["serve", "--help"]).output


def test_real_server_with_a_vlm_and_its_cache(painted, tmp_path) -> None:
    root, scene, names = painted
    rows, chairs = _chairs(scene, names)
    sid = scene.scene_id
    doc = scene_to_dict(scene, include_free_space=False)
    cache = tmp_path / "captions.sqlite"
    with fake_vlm_server() as (url, state):
        args = ["--frames", str(root), "--vlm-base-url", url, "--vlm-model", "fake-vl", "--vlm-cache", str(cache),
                "--vlm-api-key-env", "SORT3D_TEST_VLM_KEY", "--no-access-log"]
        env = {"SORT3D_TEST_VLM_KEY": "vlm-key-0d9e8f7a6b"}
        for _ in range(2):  # the second server process starts cold and reads the sqlite cache
            with sort3d_server(args, env=env, logdir=tmp_path) as srv, httpx.Client(base_url=srv.url, timeout=60) as c:
                assert c.put(f"/scenes/{sid}", json=doc).status_code == 201
                out = c.post(f"/scenes/{sid}/ground", json={"utterance": f"the {names[rows[1]]} chair"}).json()
                assert out["captions"]["backend"] == "vlm" and out["captions"]["captioned"] == sorted(chairs)
                assert out["target_id"] == chairs[1], out
                assert len(state.requests) == len(chairs)  # one request per chair, in the first run only
                again = c.post(f"/scenes/{sid}/ground", json={"utterance": "the chair"}).json()
                assert again["captions"]["reused"] == sorted(chairs) and len(state.requests) == len(chairs)
            assert "vlm-key-0d9e8f7a6b" not in srv.log.read_text()
        assert all(r["auth"] == "Bearer vlm-key-0d9e8f7a6b" for r in state.requests)
