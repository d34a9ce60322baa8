"""`sort3d serve` as a real uvicorn process on loopback: start-up rules, security, sqlite restarts and
workers, two instances sharing a real redis-server, consistency under concurrent updates, the bench."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("fastapi")
pytest.importorskip("uvicorn")
httpx = pytest.importorskip("httpx")

from typer.testing import CliRunner  # noqa: E402

from sort3d.cli import app  # noqa: E402
from sort3d.scene.io import load_demo_scene, scene_to_dict  # noqa: E402
from sort3d.service.app import StartupError, is_loopback, resolve_token  # noqa: E402
from sort3d.service.procs import sort3d_server  # noqa: E402

runner = CliRunner()
TOKEN = "srv-token-6c1f0e9a4b2d"
REDIS_REQUIRED = os.environ.get("SORT3D_REQUIRE_REDIS") == "1"


@pytest.fixture(scope="module")
def demo_doc() -> dict:
    return scene_to_dict(load_demo_scene(), include_free_space=False)


def _auth() -> dict[str, str]:
    return {"Authorization": f"Bearer {TOKEN}"}


# --------------------------------------------------------------------------------------- start-up rules
def test_loopback_detection():
    for h in ("127.0.0.1", "127.0.0.2", "localhost", "::1", "[::1]"):
        assert is_loopback(h), h
    for h in ("0.0.0.0", "192.168.1.4", "::", "example.org", "10.0.0.1"):
        assert not is_loopback(h), h


def test_token_rules():
    assert resolve_token("127.0.0.1", None, False, {}) is None
    with pytest.raises(StartupError, match="--token-env NAME"):
        resolve_token("0.0.0.0", None, False, {})
    assert resolve_token("0.0.0.0", None, True, {}) is None  # --insecure
    assert resolve_token("0.0.0.0", "T", False, {"T": TOKEN}) == TOKEN
    with pytest.raises(StartupError, match="T is not set") as e:
        resolve_token("127.0.0.1", "T", False, {})
    with pytest.raises(StartupError, match="at least 8") as e:
        resolve_token("127.0.0.1", "T", False, {"T": "short"})
    assert "short" not in str(e.value)


@pytest.mark.parametrize("args,msg", [
    (["--host", "0.0.0.0"], "--token-env NAME"),
    (["--host", "192.168.0.10", "--token-env", "SORT3D_TEST_NO_SUCH_VAR"], "SORT3D_TEST_NO_SUCH_VAR is not set"),
    (["--workers", "2"], "needs a shared store"),
    (["--store", "/tmp/x.db", "--redis", "redis://127.0.0.1:1/0"], "not both"),
    (["--store", "/no/such/folder/x.db"], "does not exist"),
    (["--engine", "magic"], "unknown engine"),
    (["--port", "0"], "--port"),
    (["--max-objects", "0"], "--max-objects"),
])
def test_serve_refuses_bad_start_up(args, msg):
    r = runner.invoke(app, ["serve", *args])
    assert r.exit_code == 2, r.output
    assert msg in r.output
    assert "Traceback" not in r.output


def test_serve_help_lists_the_flags():
    r = runner.invoke(app, ["serve", "--help"])
    assert r.exit_code == 0
    for flag in ("--host", "--port", "--store", "--redis", "--workers", "--token-env", "--insecure",
                 "--max-body-bytes", "--max-utterance-chars", "--max-objects"):
        assert flag in r.output, flag


# ------------------------------------------------------------------------------------- real servers
def test_sqlite_store_survives_a_restart_and_logs_hold_no_token(tmp_path, demo_doc):
    db = tmp_path / "scenes.db"
    env = {"SORT3D_TEST_TOKEN": TOKEN}
    args = ["--store", str(db), "--token-env", "SORT3D_TEST_TOKEN", "--log-level", "info"]
    sid = demo_doc["scene_id"]
    with sort3d_server(args, env=env, logdir=tmp_path) as srv:
        with httpx.Client(base_url=srv.url, timeout=30) as c:
            assert c.get("/health").status_code == 200
            assert c.get("/scenes").status_code == 401
            assert c.put(f"/scenes/{sid}", json=demo_doc, headers=_auth()).status_code == 201
            oid = demo_doc["objects"][0]["id"]
            assert c.patch(f"/scenes/{sid}/objects", json={"delete": [oid]}, headers=_auth()).json()["revision"] == 2
            a = c.post(f"/scenes/{sid}/ground", json={"utterance": "the largest plant"}, headers=_auth()).json()
            c.get("/scenes", headers={"Authorization": "Bearer not-the-token"})
        log1 = srv.log.read_text()
    with sort3d_server(args, env=env, logdir=tmp_path) as srv:  # a restart on the same file
        with httpx.Client(base_url=srv.url, timeout=30) as c:
            got = c.get(f"/scenes/{sid}", headers=_auth()).json()
            assert got["revision"] == 2 and got["n_objects"] == len(demo_doc["objects"]) - 1
            b = c.post(f"/scenes/{sid}/ground", json={"utterance": "the largest plant"}, headers=_auth()).json()
            assert (b["target_id"], b["revision"]) == (a["target_id"], 2)
        log2 = srv.log.read_text()
    assert "sort3d serve: http://127.0.0.1" in log1 and "bearer token from $SORT3D_TEST_TOKEN" in log1
    assert "401" in log1  # the access log is on, and still holds no secret
    assert TOKEN not in log1 and TOKEN not in log2


def test_two_workers_share_the_sqlite_store(tmp_path, demo_doc):
    sid = demo_doc["scene_id"]
    with sort3d_server(["--store", str(tmp_path / "w.db"), "--workers", "2", "--no-access-log"]) as srv:
        clients = [httpx.Client(base_url=srv.url, timeout=30) for _ in range(6)]  # connections spread over workers
        try:
            assert clients[0].put(f"/scenes/{sid}", json=demo_doc).status_code == 201
            ids = [o["id"] for o in demo_doc["objects"] if o["label"] == "plant"]
            for k, oid in enumerate(ids):
                r = clients[k % len(clients)].patch(f"/scenes/{sid}/objects", json={"delete": [oid]})
                assert r.status_code == 200
                rev = r.json()["revision"]
                for c in clients:  # every worker sees the update at once
                    res = c.post(f"/scenes/{sid}/ground", json={"utterance": "the largest plant"}).json()
                    assert res["revision"] == rev
                    assert res["target_id"] not in ids[: k + 1]
            _converse(clients)  # a conversation whose turns land on different workers
        finally:
            for c in clients:
                c.close()


def _converse(clients: list, sid: str = "demo_studio") -> None:
    """Turn k of one session goes to clients[k % len(clients)]: each follow-up must read the turn before."""
    def turn(k: int, utt: str) -> dict:
        r = clients[k % len(clients)].post(f"/scenes/{sid}/ground", json={"utterance": utt, "session_id": "conv-1"})
        assert r.status_code == 200, r.text
        return r.json()

    a = turn(0, "the chair")
    b = turn(1, "no, the other one")
    c = turn(2, "no, the other one")
    d = turn(3, "yes")
    assert a["status"] == "ambiguous" and b["context"]["previous_target_id"] == a["target_id"]
    assert c["context"]["previous_target_id"] == b["target_id"]
    assert len({a["target_id"], b["target_id"], c["target_id"]}) == 3  # the rejected chairs stay rejected
    assert d["status"] == "found" and d["target_id"] == c["target_id"]


def test_two_instances_share_one_map_through_redis(redis_url, demo_doc):
    sid = demo_doc["scene_id"]
    utt = "the chair closest to the closet door"
    args = ["--redis", redis_url, "--no-access-log"]
    with sort3d_server(args) as a, sort3d_server(args) as b:
        with httpx.Client(base_url=a.url, timeout=30) as ca, httpx.Client(base_url=b.url, timeout=30) as cb:
            assert ca.put(f"/scenes/{sid}", json=demo_doc).status_code == 201
            first = cb.post(f"/scenes/{sid}/ground", json={"utterance": utt}).json()  # the other instance
            assert first["revision"] == 1 and first["target_id"] is not None
            r = cb.patch(f"/scenes/{sid}/objects", json={"delete": [first["target_id"]]})
            assert r.json()["revision"] == 2
            second = ca.post(f"/scenes/{sid}/ground", json={"utterance": utt}).json()
            assert second["revision"] == 2 and second["target_id"] not in (None, first["target_id"])
            assert [s["scene_id"] for s in ca.get("/scenes").json()["scenes"]] == [sid]
            _converse([ca, cb], sid)  # turn 1 on one instance, the follow-up on the other
            assert cb.delete(f"/scenes/{sid}").status_code == 200
            assert ca.get(f"/scenes/{sid}").status_code == 404


def test_a_query_sees_one_revision_never_half_an_update(tmp_path):
    """A writer swaps the only lamp for a new one (one PATCH: upsert the new, delete the old) while
    readers ask for "the lamp": every answer is the lamp of the revision it reports."""
    base = [{"id": 1, "label": "table", "center": [0, 0, 0.4], "size": [1.2, 0.8, 0.8]},
            {"id": 2, "label": "chair", "center": [1.5, 0, 0.45], "size": [0.5, 0.5, 0.9]},
            {"id": 100, "label": "lamp", "center": [0, 0, 1.0], "size": [0.2, 0.2, 0.4]}]
    lamp_of = {1: 100}
    errors: list[str] = []
    done = threading.Event()
    with sort3d_server(["--store", str(tmp_path / "c.db"), "--no-access-log"]) as srv:
        with httpx.Client(base_url=srv.url, timeout=30) as c:
            assert c.put("/scenes/room", json={"scene_id": "room", "objects": base}).status_code == 201

        def writer() -> None:
            with httpx.Client(base_url=srv.url, timeout=30) as w:
                old = 100
                for k in range(40):
                    new = 101 + k
                    lamp = {"id": new, "label": "lamp", "center": [0.1 * k - 2, 1.0, 1.0], "size": [0.2, 0.2, 0.4]}
                    r = w.patch("/scenes/room/objects", json={"upsert": [lamp], "delete": [old]})
                    if r.status_code != 200:
                        errors.append(f"patch {r.status_code} {r.text}")
                        break
                    lamp_of[r.json()["revision"]] = new
                    old = new
                    time.sleep(0.03)  # let the readers catch several revisions
            done.set()

        seen: list[tuple[int, int]] = []

        def reader() -> None:
            with httpx.Client(base_url=srv.url, timeout=30) as rd:
                while not done.is_set():
                    r = rd.post("/scenes/room/ground", json={"utterance": "the lamp"})
                    if r.status_code != 200:
                        errors.append(f"ground {r.status_code} {r.text}")
                        return
                    body = r.json()
                    lamps = [x["id"] for x in body["candidates"] if x.get("label") == "lamp"]
                    if len(lamps) != 1:
                        errors.append(f"revision {body['revision']}: {len(lamps)} lamps {lamps}")
                    seen.append((body["revision"], body["target_id"]))

        threads = [threading.Thread(target=writer)] + [threading.Thread(target=reader) for _ in range(3)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=120)
    assert not errors, errors[:5]
    assert len(seen) >= 6 and len({rev for rev, _ in seen}) >= 3  # the readers saw several revisions
    wrong = [(rev, tid) for rev, tid in seen if lamp_of.get(rev) != tid]
    assert not wrong, wrong[:5]


def test_bench_serve_runs_and_checks_itself(tmp_path):
    """The benchmark's own checks on a short run (the figures are in docs/results.md, not asserted)."""
    from sort3d.service.bench import format_report, run_bench_serve

    res = run_bench_serve(data=tmp_path / "absent", requests=24, levels=[1, 4], store_kind="sqlite",
                          soak_seconds=3.0, soak_clients=2, log=lambda m: None)
    assert res["source"].startswith("the bundled demo scene")
    assert [r["concurrency"] for r in res["service"]] == [1, 4]
    assert all(r["errors"] == 0 and r["requests"] == 24 for r in res["service"])
    soak = res["soak"]
    assert soak["errors"] == 0 and soak["stale_reads"] == 0 and soak["lost_updates"] == 0
    assert soak["queries"] > 0 and soak["final_revision"] == 1 + soak["upserts"]
    text = format_report(res)
    assert "in-process engine" in text and "| soak | value |" in text
    r = runner.invoke(app, ["bench", "serve", "--data", str(tmp_path / "absent"), "--scene", "scene0000_00"])
    assert r.exit_code == 2 and "is absent" in r.output


def test_procs_report_a_server_that_cannot_start(tmp_path):
    from sort3d.service.procs import ProcessError

    with pytest.raises(ProcessError, match="exited with code"):
        with sort3d_server(["--store", str(Path(tmp_path) / "missing" / "x.db")], timeout=30):
            pass


def test_app_from_spec_and_the_worker_factory(tmp_path, monkeypatch):
    import json as _json

    from sort3d.service.app import SPEC_ENV, app_from_env, app_from_spec

    spec = {"host": "127.0.0.1", "store": str(tmp_path / "f.db"), "max_objects": 7, "max_utterance_chars": 30,
            "token_env": "SORT3D_TEST_TOKEN", "llm_overrides": {"model": "local-model", "base_url": "http://127.0.0.1:9/v1"}}
    built = app_from_spec(spec, {"SORT3D_TEST_TOKEN": TOKEN})
    cfg = built.state.config
    assert (cfg.max_objects, cfg.max_utterance_chars, cfg.token) == (7, 30, TOKEN)
    assert cfg.llm_config.model == "local-model" and built.state.store.kind == "sqlite"
    assert TOKEN not in repr(cfg)  # the dataclass repr hides the secrets
    built.state.store.close()
    monkeypatch.delenv(SPEC_ENV, raising=False)
    with pytest.raises(StartupError, match=SPEC_ENV):
        app_from_env()
    monkeypatch.setenv("SORT3D_TEST_TOKEN", TOKEN)
    monkeypatch.setenv(SPEC_ENV, _json.dumps(spec))
    worker_app = app_from_env()
    assert worker_app.state.config.token == TOKEN and worker_app.state.store.kind == "sqlite"
    worker_app.state.store.close()
