"""The HTTP service's endpoints through FastAPI's TestClient (memory and sqlite stores)."""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator

import pytest

pytest.importorskip("fastapi")
from fastapi.testclient import TestClient  # noqa: E402

from sort3d.engine import ground  # noqa: E402
from sort3d.scene.io import load_demo_scene, scene_to_dict  # noqa: E402
from sort3d.scene.io_native import scene_from_dict  # noqa: E402
from sort3d.service.app import ServiceConfig, create_app  # noqa: E402
from sort3d.service.store import MemoryStore, SqliteStore  # noqa: E402

SENTENCE = "the chair closest to the closet door"
VOLATILE = ("latency_ms", "timing_ms", "elapsed_ms")


@pytest.fixture(scope="module")
def demo_doc() -> dict:
    return scene_to_dict(load_demo_scene(), include_free_space=False)


def _client(cfg: ServiceConfig | None = None, store=None) -> TestClient:
    return TestClient(create_app(cfg or ServiceConfig(), store or MemoryStore()), raise_server_exceptions=False)


@pytest.fixture(params=["memory", "sqlite"])
def client(request, tmp_path) -> Iterator[TestClient]:
    store = MemoryStore() if request.param == "memory" else SqliteStore(tmp_path / "s.db")
    with _client(ServiceConfig(), store) as c:
        yield c
    store.close()


def _stable(d):
    """The result without its timings (at any depth)."""
    if isinstance(d, dict):
        return {k: _stable(v) for k, v in d.items() if k not in VOLATILE}
    if isinstance(d, list):
        return [_stable(v) for v in d]
    return d


def _put(c: TestClient, doc: dict) -> dict:
    r = c.put(f"/scenes/{doc['scene_id']}", json=doc)
    assert r.status_code in (200, 201), r.text
    return r.json()


def test_health_and_openapi(client):
    r = client.get("/health")
    assert r.status_code == 200 and r.json()["status"] == "ok" and r.json()["version"]
    spec = client.get("/openapi.json").json()
    for path in ("/health", "/scenes", "/scenes/{scene_id}", "/scenes/{scene_id}/objects",
                 "/scenes/{scene_id}/ground", "/ground", "/tools"):
        assert path in spec["paths"], path
    assert client.get("/docs").status_code == 200


def test_scene_lifecycle(client, demo_doc):
    sid = demo_doc["scene_id"]
    r = client.put(f"/scenes/{sid}", json=demo_doc)
    assert r.status_code == 201 and r.json() == {"scene_id": sid, "n_objects": len(demo_doc["objects"]), "revision": 1}
    assert r.headers["etag"] == '"1"'
    r = client.put(f"/scenes/{sid}", json=demo_doc)
    assert r.status_code == 200 and r.json()["revision"] == 2
    got = client.get(f"/scenes/{sid}").json()
    assert got["revision"] == 2 and got["scene"] == demo_doc and got["n_objects"] == len(demo_doc["objects"])
    assert client.get("/scenes").json() == {"scenes": [{"scene_id": sid, "revision": 2,
                                                        "n_objects": len(demo_doc["objects"])}]}
    r = client.delete(f"/scenes/{sid}")
    assert r.status_code == 200 and r.json() == {"scene_id": sid, "deleted": True, "revision": 2}
    for method in ("get", "delete"):
        r = getattr(client, method)(f"/scenes/{sid}")
        assert r.status_code == 404 and sid in r.json()["detail"]
    r = client.post(f"/scenes/{sid}/ground", json={"utterance": SENTENCE})
    assert r.status_code == 404 and "PUT /scenes" in r.json()["detail"]
    r = client.put(f"/scenes/{sid}", json=demo_doc)
    assert r.status_code == 201 and r.json()["revision"] == 3  # created again; revisions never reused


def test_ground_is_exactly_the_cli_json_plus_revision(client, demo_doc):
    sid = demo_doc["scene_id"]
    _put(client, demo_doc)
    scene = scene_from_dict(demo_doc)
    for utt in (SENTENCE, "go to the table next to the bookshelf, then to the chair next to the plant",
                "the unicorn on the moon"):
        want = ground(scene, utt).to_dict()
        r = client.post(f"/scenes/{sid}/ground", json={"utterance": utt})
        assert r.status_code == 200, r.text
        got = r.json()
        assert got.pop("revision") == 1
        assert set(got) == set(want)
        assert _stable(got) == json.loads(json.dumps(_stable(want)))
        # stateless: nothing stored, same answer
        r2 = client.post("/ground", json={"scene": demo_doc, "utterance": utt})
        assert r2.status_code == 200
        got2 = r2.json()
        assert got2.pop("revision") is None and _stable(got2) == _stable(got)
    assert [s["scene_id"] for s in client.get("/scenes").json()["scenes"]] == [sid]


def test_robot_pose_forms(client, demo_doc):
    sid = demo_doc["scene_id"]
    _put(client, demo_doc)
    utt = "go to the table next to the bookshelf"
    want = ground(scene_from_dict(demo_doc), utt, robot_position=[0.5, 0.5]).to_dict()
    for pose in ({"x": 0.5, "y": 0.5}, {"x": 0.5, "y": 0.5, "yaw": 1.0}, [0.5, 0.5]):
        r = client.post(f"/scenes/{sid}/ground", json={"utterance": utt, "robot_pose": pose})
        assert r.status_code == 200, r.text
        assert r.json()["steps"] == json.loads(json.dumps(want["steps"]))
    for bad in ([1.0], [1, 2, 3, 4], {"x": 1}, {"x": 1, "y": 2, "w": 3}, "here"):
        r = client.post(f"/scenes/{sid}/ground", json={"utterance": utt, "robot_pose": bad})
        assert r.status_code == 422 and "robot_pose" in r.json()["detail"], (bad, r.text)


def test_patch_objects_new_revision_and_answer(client, demo_doc):
    sid = demo_doc["scene_id"]
    _put(client, demo_doc)
    first = client.post(f"/scenes/{sid}/ground", json={"utterance": SENTENCE}).json()
    r = client.patch(f"/scenes/{sid}/objects", json={"delete": [first["target_id"]]})
    assert r.status_code == 200 and r.json()["revision"] == 2
    assert r.json()["n_objects"] == len(demo_doc["objects"]) - 1
    second = client.post(f"/scenes/{sid}/ground", json={"utterance": SENTENCE}).json()
    assert second["revision"] == 2 and second["target_id"] not in (None, first["target_id"])
    chair = next(o for o in demo_doc["objects"] if o["id"] == first["target_id"])
    r = client.patch(f"/scenes/{sid}/objects", json={"upsert": [chair]})
    assert r.json()["revision"] == 3
    third = client.post(f"/scenes/{sid}/ground", json={"utterance": SENTENCE}).json()
    assert (third["revision"], third["target_id"]) == (3, first["target_id"])
    # patch errors name the problem and change nothing
    r = client.patch(f"/scenes/{sid}/objects", json={"delete": [424242, 434343]})
    assert r.status_code == 422 and "424242" in r.json()["detail"] and "434343" in r.json()["detail"]
    bad = {**chair, "id": 5555, "size": [1, -1, 1]}
    r = client.patch(f"/scenes/{sid}/objects", json={"upsert": [bad]})
    assert r.status_code == 422 and "id 5555" in r.json()["detail"] and "negative" in r.json()["detail"]
    assert client.get(f"/scenes/{sid}").json()["revision"] == 3
    r = client.patch("/scenes/nope/objects", json={"delete": [1]})
    assert r.status_code == 404


def test_optimistic_concurrency(client, demo_doc):
    sid = demo_doc["scene_id"]
    r = client.put(f"/scenes/{sid}", json=demo_doc, headers={"If-None-Match": "*"})
    assert r.status_code == 201
    r = client.put(f"/scenes/{sid}", json=demo_doc, headers={"If-None-Match": "*"})
    assert r.status_code == 409 and "revision 1" in r.json()["detail"]
    oid = demo_doc["objects"][0]["id"]
    r = client.patch(f"/scenes/{sid}/objects", json={"delete": [oid]}, headers={"If-Match": '"1"'})
    assert r.status_code == 200 and r.headers["etag"] == '"2"'
    r = client.patch(f"/scenes/{sid}/objects", json={"delete": [demo_doc["objects"][1]["id"]]},
                     headers={"If-Match": '"1"'})
    assert r.status_code == 409 and "is at revision 2" in r.json()["detail"]
    assert client.put(f"/scenes/{sid}", json=demo_doc, headers={"If-Match": "W/\"2\""}).status_code == 200
    assert client.delete(f"/scenes/{sid}", headers={"If-Match": '"2"'}).status_code == 409
    r = client.delete(f"/scenes/{sid}", headers={"If-Match": "abc"})
    assert r.status_code == 400 and "If-Match" in r.json()["detail"]
    assert client.delete(f"/scenes/{sid}", headers={"If-Match": "*"}).status_code == 200
    assert client.put("/scenes/zz", json={"objects": []}, headers={"If-Match": "*"}).status_code == 409


def test_tools_match_the_cli_schema(client):
    from sort3d.toolbox.registry import all_tools

    r = client.get("/tools")
    assert r.status_code == 200
    assert r.json() == json.loads(json.dumps([s.openai_tool() for s in all_tools().values()]))


def test_limits(demo_doc):
    c = _client(ServiceConfig(max_body_bytes=5_000, max_utterance_chars=50, max_objects=10))
    small = {"scene_id": "s", "objects": demo_doc["objects"][:5]}
    assert len(json.dumps(small)) < 5_000 < len(json.dumps(demo_doc))
    assert c.put("/scenes/s", json=small).status_code == 201
    r = c.put("/scenes/big", json={**demo_doc, "scene_id": "big"})  # over the body limit (Content-Length)
    assert r.status_code == 413 and "limit is 5000" in r.json()["detail"]

    def chunks():
        yield b'{"objects": ['
        for _ in range(400):
            yield b'{"id": 1, "label": "chair", "center": [0, 0, 0], "size": [1, 1, 1]},'
        yield b"]}"

    r = c.put("/scenes/big", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413, r.text
    r = c.put("/scenes/many", json={"objects": [{"id": k, "label": "box", "center": [k, 0, 0], "size": [1, 1, 1]}
                                                for k in range(11)]})
    assert r.status_code == 413 and "11 objects" in r.json()["detail"] and "--max-objects" in r.json()["detail"]
    more = [{"id": 1000 + k, "label": "box", "center": [k, 0, 0], "size": [1, 1, 1]} for k in range(6)]
    r = c.patch("/scenes/s/objects", json={"upsert": more})
    assert r.status_code == 413 and "11 objects" in r.json()["detail"]
    r = c.post("/scenes/s/ground", json={"utterance": "the chair " * 10})
    assert r.status_code == 422 and "limit is 50" in r.json()["detail"]
    assert c.post("/scenes/s/ground", json={"utterance": "the chair"}).status_code == 200


BAD_REQUESTS = [
    ("put", "/scenes/x", {"content": b"{not json", "headers": {"content-type": "application/json"}}, 400),
    ("put", "/scenes/x", {"json": [1, 2, 3]}, 422),
    ("put", "/scenes/x", {"json": {"objects": "chairs"}}, 422),
    ("put", "/scenes/x", {"json": {"objects": [{"id": 1}]}}, 422),
    ("put", "/scenes/x", {"json": {"objects": [{"id": 1, "label": "a", "center": [0, 0], "size": [1, 1, 1]}]}}, 422),
    ("put", "/scenes/x", {"json": {"objects": [{"id": 1, "label": "a", "center": [0, 0, 0], "size": [1, 1, 1]},
                                               {"id": 1, "label": "b", "center": [0, 0, 0], "size": [1, 1, 1]}]}}, 422),
    ("put", "/scenes/x", {"content": b'{"objects": [], "extra": NaN}', "headers": {"content-type": "application/json"}}, 422),
    ("put", "/scenes/x", {"content": b'{"objects": [{"id": 1, "label": "a", "center": [0, 0, Infinity], "size": [1, 1, 1]}]}',
                          "headers": {"content-type": "application/json"}}, 422),
    ("put", "/scenes/x", {"content": b"[" * 100_000 + b"]" * 100_000, "headers": {"content-type": "application/json"}}, 400),
    ("put", "/scenes/x", {"json": {"scene_id": "other", "objects": []}}, 422),
    ("put", "/scenes/bad%20id!", {"json": {"objects": []}}, 400),
    ("put", "/scenes/" + "a" * 200, {"json": {"objects": []}}, 400),
    ("put", "/scenes/x", {"json": {"objects": [], "free_space": [[0, 0]]}}, 422),
    ("put", "/scenes/x", {"json": {"objects": [], "regions": [{"id": 1}]}}, 422),
    ("patch", "/scenes/demo/objects", {"json": {"upsert": "x"}}, 422),
    ("patch", "/scenes/demo/objects", {"json": {"delete": ["1"]}}, 422),
    ("patch", "/scenes/demo/objects", {"json": {"delete": [1.5]}}, 422),
    ("patch", "/scenes/demo/objects", {"json": {"nope": []}}, 422),
    ("patch", "/scenes/demo/objects", {"json": {"upsert": [{"label": "chair"}]}}, 422),
    ("patch", "/scenes/demo/objects", {"content": b'{"upsert": [{"id": 1, "label": "a", "center": [0, 0, 0], '
                                                  b'"size": [1, 1, 1], "junk": -Infinity}]}',
                                       "headers": {"content-type": "application/json"}}, 422),
    ("post", "/scenes/demo/ground", {"json": {}}, 422),
    ("post", "/scenes/demo/ground", {"json": {"utterance": ""}}, 422),
    ("post", "/scenes/demo/ground", {"json": {"utterance": "   "}}, 422),
    ("post", "/scenes/demo/ground", {"json": {"utterance": 42}}, 422),
    ("post", "/scenes/demo/ground", {"json": {"utterance": "the chair", "engine": "magic"}}, 422),
    ("post", "/scenes/demo/ground", {"json": {"utterance": "the chair", "robot_pose": {"x": "a", "y": 1}}}, 422),
    ("post", "/scenes/demo/ground", {"content": b'{"utterance": "the chair", "robot_pose": [NaN, 1]}',
                                     "headers": {"content-type": "application/json"}}, 422),
    ("post", "/scenes/demo/ground", {"content": b"\xff\xfe\x00garbage", "headers": {"content-type": "application/json"}}, 400),
    ("post", "/scenes/missing/ground", {"json": {"utterance": "the chair"}}, 404),
    ("post", "/ground", {"json": {"utterance": "the chair"}}, 422),
    ("post", "/ground", {"json": {"utterance": "the chair", "scene": {"objects": [{"id": "x"}]}}}, 422),
    ("post", "/ground", {"json": {"utterance": "the chair", "scene": []}}, 422),
    ("get", "/scenes/missing", {}, 404),
    ("get", "/nowhere", {}, 404),
    ("post", "/health", {}, 405),
    ("delete", "/scenes", {}, 405),
]


@pytest.mark.parametrize("method,path,kwargs,status", BAD_REQUESTS)
def test_bad_input_gets_a_named_4xx_never_a_500(method, path, kwargs, status, demo_doc):
    c = _client()
    doc = {**demo_doc, "scene_id": "demo"}
    assert c.put("/scenes/demo", json=doc).status_code == 201
    if method in ("get", "delete"):
        r = getattr(c, method)(path, **kwargs)
    else:
        r = c.request(method.upper(), path, **kwargs)
    assert r.status_code == status, (r.status_code, r.text[:300])
    body = r.json()
    assert isinstance(body["detail"], str) and len(body["detail"]) > 5
    assert "Traceback" not in r.text and 'File "' not in r.text
    assert c.get("/scenes/demo").json()["revision"] == 1  # nothing half-applied


def test_non_finite_numbers_in_an_answer_become_null(monkeypatch, demo_doc):
    import numpy as np

    import sort3d.engine

    class Odd:  # any result object: the service only calls to_dict()
        def to_dict(self) -> dict:
            return {"target_id": np.int64(3), "score": float("nan"), "candidates": [{"d": np.float32(1.5)}]}

    def odd(*a, **k):
        return Odd()

    monkeypatch.setattr(sort3d.engine, "ground", odd)
    c = _client()
    c.put(f"/scenes/{demo_doc['scene_id']}", json=demo_doc)
    r = c.post(f"/scenes/{demo_doc['scene_id']}/ground", json={"utterance": "the chair"})
    assert r.status_code == 200
    assert r.json() == {"target_id": 3, "score": None, "candidates": [{"d": 1.5}], "revision": 1}


def test_unexpected_errors_are_generic_500_and_logged(monkeypatch, caplog, demo_doc):
    import sort3d.engine

    def broken(*a, **k):
        raise RuntimeError("boom /secret/internal/path")

    monkeypatch.setattr(sort3d.engine, "ground", broken)
    c = _client()
    c.put(f"/scenes/{demo_doc['scene_id']}", json=demo_doc)
    with caplog.at_level(logging.ERROR, logger="sort3d.service"):
        r = c.post(f"/scenes/{demo_doc['scene_id']}/ground", json={"utterance": "the chair"})
    assert r.status_code == 500
    assert r.json() == {"detail": "internal error (logged on the server)"}
    assert "boom" not in r.text and "Traceback" not in r.text
    assert "boom /secret/internal/path" in caplog.text  # the operator sees it


TOKEN = "tok-3f9a1c77e2d54b08"


def test_bearer_token(demo_doc):
    c = _client(ServiceConfig(token=TOKEN))
    assert c.get("/health").status_code == 200  # liveness probes need no token
    for headers in ({}, {"Authorization": "Bearer wrong-token"}, {"Authorization": f"Basic {TOKEN}"},
                    {"Authorization": TOKEN}):
        r = c.get("/scenes", headers=headers)
        assert r.status_code == 401, headers
        assert r.headers.get("www-authenticate") == "Bearer"
        assert TOKEN not in r.text and "wrong-token" not in r.text
    ok = {"Authorization": f"Bearer {TOKEN}"}
    assert c.put(f"/scenes/{demo_doc['scene_id']}", json=demo_doc).status_code == 401
    assert c.put(f"/scenes/{demo_doc['scene_id']}", json=demo_doc, headers=ok).status_code == 201
    r = c.post(f"/scenes/{demo_doc['scene_id']}/ground", json={"utterance": SENTENCE}, headers=ok)
    assert r.status_code == 200 and r.json()["target_id"] is not None
    assert c.post("/ground", json={"scene": demo_doc, "utterance": SENTENCE}).status_code == 401
    assert c.get("/tools").status_code == 401
    # a client that echoes the token into a field does not get it back
    r = c.post(f"/scenes/{demo_doc['scene_id']}/ground", json={"utterance": TOKEN, "oops": TOKEN}, headers=ok)
    assert r.status_code == 422 and TOKEN not in r.text


def test_llm_key_and_token_never_in_responses_or_logs(monkeypatch, caplog, demo_doc):
    pytest.importorskip("openai")
    from sort3d.llm.config import LLMConfig
    from sort3d.service.procs import free_port

    key = "sk-test-8d1e0b7c55aa4f2d9e6b"
    monkeypatch.setenv("SORT3D_TEST_LLM_KEY", key)
    llm = LLMConfig(base_url=f"http://127.0.0.1:{free_port()}/v1", api_key_env="SORT3D_TEST_LLM_KEY",
                    max_retries=0, timeout=2.0, filter="none")
    c = _client(ServiceConfig(token=TOKEN, llm_config=llm))
    ok = {"Authorization": f"Bearer {TOKEN}"}
    c.put(f"/scenes/{demo_doc['scene_id']}", json=demo_doc, headers=ok)
    with caplog.at_level(logging.DEBUG):
        r = c.post(f"/scenes/{demo_doc['scene_id']}/ground",
                   json={"utterance": f"the chair {key}", "engine": "llm"}, headers=ok)
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["engine"] == "llm"
        logging.getLogger("sort3d.service").warning("a request mentioned %s and %s", key, TOKEN)
        r2 = c.get("/scenes", headers={"Authorization": f"Bearer {key}"})
    assert key not in r.text and TOKEN not in r.text and "***" in r.text  # the echoed utterance is redacted
    assert r2.status_code == 401 and key not in r2.text
    assert key not in caplog.text and TOKEN not in caplog.text
    assert "a request mentioned *** and ***" in caplog.text


def test_root_points_to_docs_without_a_viewer(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "sort3d.viewer", None)  # the viewer is not installed
    r = _client().get("/")
    assert r.status_code == 200
    assert r.json()["docs"] == "/docs"


def test_root_serves_the_viewer_when_installed(client):
    r = client.get("/")
    assert r.status_code == 200 and "<title>sort3d viewer</title>" in r.text


def test_viewer_hook_serves_a_static_package(tmp_path, monkeypatch):
    """A module with static_dir() (as sort3d.viewer will provide) is served at /."""
    import sys
    import types

    from sort3d.service.viewer import find_viewer_static

    static = tmp_path / "static"
    static.mkdir()
    (static / "index.html").write_text("<html><body>sort3d viewer test page</body></html>")
    (static / "app.js").write_text("console.log('hi')")
    mod = types.ModuleType("fake_sort3d_viewer")
    mod.static_dir = lambda: static  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "fake_sort3d_viewer", mod)
    assert find_viewer_static("fake_sort3d_viewer") == static
    assert find_viewer_static("no_such_module_xyz") is None

    import sort3d.service.viewer as sv

    real = sv.mount_viewer
    monkeypatch.setattr(sv, "mount_viewer", lambda app: real(app, "fake_sort3d_viewer"))
    c = _client()
    r = c.get("/")
    assert r.status_code == 200 and "sort3d viewer test page" in r.text
    assert c.get("/app.js").status_code == 200
    assert c.get("/health").json()["status"] == "ok"  # the API still wins over the static mount
    r = c.get("/no-such-file.js")
    assert r.status_code == 404


def test_viewer_hook_serves_a_page_function(tmp_path, monkeypatch):
    """The sort3d.viewer layout: served_index_html(api, static_url=...) + static_dir() with the assets."""
    import sys
    import types

    import sort3d.service.viewer as sv

    static = tmp_path / "assets"
    static.mkdir()
    (static / "viewer.js").write_text("// viewer code")
    calls = []

    def served_index_html(api: str = "", *, static_url: str | None = None, poll_ms: int = 2000) -> str:
        calls.append((api, static_url))
        return f'<html><script src="{static_url}viewer.js"></script>served page</html>'

    mod = types.ModuleType("fake_viewer_pkg")
    mod.served_index_html = served_index_html  # type: ignore[attr-defined]
    mod.static_dir = lambda: static  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "fake_viewer_pkg", mod)
    real = sv.mount_viewer
    monkeypatch.setattr(sv, "mount_viewer", lambda app: real(app, "fake_viewer_pkg"))
    c = _client(ServiceConfig(token=TOKEN))
    r = c.get("/")  # the page itself needs no token; its API calls do
    assert r.status_code == 200 and "served page" in r.text and r.headers["content-type"].startswith("text/html")
    assert calls == [("", "/viewer/static/")]
    js = c.get("/viewer/static/viewer.js")
    assert js.status_code == 200 and js.text == "// viewer code"
    assert c.get("/scenes").status_code == 401


def test_the_real_viewer_when_installed():
    """Runs once sort3d.viewer is merged: its served page is at / and its assets load."""
    viewer = pytest.importorskip("sort3d.viewer")
    c = _client()
    r = c.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    for name in ("viewer.js", "viewer.css"):
        if (viewer.static_dir() / name).is_file():
            assert c.get(f"/viewer/static/{name}").status_code == 200


def test_writes_warm_the_cache_and_old_revisions_leave_it(demo_doc):
    c = _client()
    cache = c.app.state.cache
    sid = demo_doc["scene_id"]
    assert _put(c, demo_doc)["revision"] == 1 and cache.peek((sid, 1))
    r = c.patch(f"/scenes/{sid}/objects", json={"delete": [demo_doc["objects"][0]["id"]]}).json()
    assert cache.peek((sid, r["revision"])) and not cache.peek((sid, 1))
    hits = cache.hits
    assert c.post(f"/scenes/{sid}/ground", json={"utterance": SENTENCE}).json()["revision"] == 2
    assert cache.hits == hits + 1  # the query found the parsed revision ready
    c.delete(f"/scenes/{sid}")
    assert len(cache) == 0


def test_session_follow_ups(client, demo_doc):
    """A session_id carries the conversation: 'no, the other one' and 'yes' read the previous answer."""
    assert client.put("/scenes/demo_studio", json=demo_doc).status_code in (200, 201)
    a = client.post("/scenes/demo_studio/ground", json={"utterance": "the chair", "session_id": "s1"}).json()
    b = client.post("/scenes/demo_studio/ground", json={"utterance": "no, the other one", "session_id": "s1"}).json()
    c = client.post("/scenes/demo_studio/ground", json={"utterance": "yes", "session_id": "s1"}).json()
    assert a["status"] == "ambiguous" and b["label"] == "chair" and b["target_id"] != a["target_id"]
    assert c["status"] == "found" and c["target_id"] == b["target_id"] and c["session_id"] == "s1"
    # another session starts afresh; a bad session id is a 422 naming the field
    d = client.post("/scenes/demo_studio/ground", json={"utterance": "no, the other one", "session_id": "s2"}).json()
    assert d.get("context") is None
    r = client.post("/scenes/demo_studio/ground", json={"utterance": "the chair", "session_id": "bad id!"})
    assert r.status_code == 422 and "session_id" in r.text


def test_a_follow_up_on_another_instance_reads_the_session(tmp_path, demo_doc):
    """Two app instances (two workers) on one sqlite file: turn 1 on one, the follow-ups on the other."""
    path = tmp_path / "shared.db"
    one, two = _client(store=SqliteStore(path)), _client(store=SqliteStore(path))
    sid = demo_doc["scene_id"]
    assert one.put(f"/scenes/{sid}", json=demo_doc).status_code == 201
    a = one.post(f"/scenes/{sid}/ground", json={"utterance": "the chair", "session_id": "k1"}).json()
    b = two.post(f"/scenes/{sid}/ground", json={"utterance": "no, the other one", "session_id": "k1"}).json()
    assert a["status"] == "ambiguous" and b["context"]["previous_target_id"] == a["target_id"]
    assert b["label"] == "chair" and b["target_id"] not in (None, a["target_id"])
    c = one.post(f"/scenes/{sid}/ground", json={"utterance": "yes", "session_id": "k1"}).json()
    assert c["status"] == "found" and c["target_id"] == b["target_id"]
    # deleting the scene (on either instance) drops its sessions: a re-created scene starts afresh
    assert two.delete(f"/scenes/{sid}").status_code == 200
    assert one.put(f"/scenes/{sid}", json=demo_doc).status_code == 201
    d = two.post(f"/scenes/{sid}/ground", json={"utterance": "yes", "session_id": "k1"}).json()
    assert d.get("context") is None


@pytest.mark.parametrize("value", ["not json {", "[1, 2]", json.dumps({"target_id": "seven", "candidates": []}),
                                   json.dumps({"target_id": 20, "candidates": [{"id": "x"}]}),
                                   json.dumps({"target_id": 20, "candidates": [], "steps": [{"ids": ["a"]}]}),
                                   json.dumps({"target_id": 20, "candidates": [], "context": {"excluded": 3}})])
def test_a_damaged_session_reads_as_no_session(tmp_path, demo_doc, value):
    import sqlite3

    path = tmp_path / "s.db"
    c = _client(store=SqliteStore(path))
    sid = demo_doc["scene_id"]
    assert c.put(f"/scenes/{sid}", json=demo_doc).status_code == 201
    assert c.post(f"/scenes/{sid}/ground", json={"utterance": "the chair", "session_id": "z"}).status_code == 200
    with sqlite3.connect(path) as con:
        assert con.execute("UPDATE sessions SET value=? WHERE session_id='z'", (value,)).rowcount == 1
    r = c.post(f"/scenes/{sid}/ground", json={"utterance": "no, the other one", "session_id": "z"})
    assert r.status_code == 200 and r.json().get("context") is None
    # the damaged turn is replaced by this answer: the conversation goes on from here
    r2 = c.post(f"/scenes/{sid}/ground", json={"utterance": "the chair", "session_id": "z"}).json()
    r3 = c.post(f"/scenes/{sid}/ground", json={"utterance": "no, the other one", "session_id": "z"}).json()
    assert r3["context"]["previous_target_id"] == r2["target_id"] != r3["target_id"]
