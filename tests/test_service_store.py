"""The service's scene stores: memory, sqlite (WAL) and a real redis-server started here."""

from __future__ import annotations

import os
import shutil
import sqlite3
import threading
import uuid
from collections.abc import Iterator

import pytest

from sort3d.service.store import (
    MemoryStore,
    RevisionConflict,
    SceneNotFound,
    SceneStore,
    SqliteStore,
    StoreError,
    _safe_url,
    open_store,
)

REDIS_REQUIRED = os.environ.get("SORT3D_REQUIRE_REDIS") == "1"


def _doc(n: int = 2, sid: str = "s") -> dict:
    return {"scene_id": sid, "objects": [{"id": i, "label": "box", "center": [i, 0, 0], "size": [1, 1, 1]}
                                          for i in range(n)]}


@pytest.fixture(params=["memory", "sqlite", "redis"])
def store(request, tmp_path) -> Iterator[SceneStore]:
    if request.param == "memory":
        s: SceneStore = MemoryStore()
    elif request.param == "sqlite":
        s = SqliteStore(tmp_path / "scenes.db")
    else:
        from sort3d.service.store import RedisStore

        s = RedisStore(request.getfixturevalue("redis_url"), prefix=f"t{uuid.uuid4().hex}:")  # unique: id() values are reused
    yield s
    s.close()


def test_put_get_list_delete(store):
    assert store.get("a") is None and store.revision("a") is None and store.list() == []
    s1 = store.put("a", _doc(2, "a"))
    assert (s1.revision, s1.n_objects) == (1, 2)
    got = store.get("a")
    assert got is not None and got.doc == _doc(2, "a") and got.revision == 1
    got.doc["objects"].clear()  # the caller's copy: the stored document is not affected
    assert store.get("a").n_objects == 2
    s2 = store.put("a", _doc(3, "a"))
    assert s2.revision == 2 and store.revision("a") == 2
    store.put("b", _doc(1, "b"))
    assert [(i.scene_id, i.revision, i.n_objects) for i in store.list()] == [("a", 2, 3), ("b", 1, 1)]
    assert store.delete("a") == 2
    assert store.get("a") is None
    with pytest.raises(SceneNotFound):
        store.delete("a")
    # a re-created scene never reuses a revision (caches keyed by (id, revision) stay correct)
    assert store.put("a", _doc(1, "a")).revision == 3


def test_update_and_conflicts(store):
    store.put("a", _doc(1, "a"))

    def add(doc: dict) -> dict:
        return {**doc, "objects": [*doc["objects"], {"id": 99, "label": "x", "center": [0, 0, 0], "size": [1, 1, 1]}]}

    s = store.update("a", add)
    assert s.revision == 2 and s.n_objects == 2
    with pytest.raises(SceneNotFound):
        store.update("missing", add)
    with pytest.raises(RevisionConflict, match="is at revision 2, the request expected revision 1"):
        store.update("a", add, expected=1)
    with pytest.raises(RevisionConflict):
        store.put("a", _doc(1, "a"), expected=0)  # must not exist
    with pytest.raises(RevisionConflict, match="does not exist"):
        store.put("new", _doc(1, "new"), expected=4)
    with pytest.raises(RevisionConflict):
        store.delete("a", expected=7)
    assert store.put("a", _doc(5, "a"), expected=2).revision == 3

    def boom(doc: dict) -> dict:
        raise ValueError("bad patch")

    with pytest.raises(ValueError, match="bad patch"):
        store.update("a", boom)
    assert store.revision("a") == 3 and store.get("a").n_objects == 5  # unchanged


def test_concurrent_updates_lose_nothing(store):
    store.put("c", {"scene_id": "c", "objects": []})
    n_threads, per_thread = 4, 10
    errors: list[BaseException] = []

    def worker(t: int) -> None:
        try:
            for k in range(per_thread):
                oid = t * 100 + k

                def add(doc: dict, oid: int = oid) -> dict:
                    return {**doc, "objects": [*doc["objects"], {"id": oid, "label": "b", "center": [0, 0, 0],
                                                                 "size": [1, 1, 1]}]}

                store.update("c", add)
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=worker, args=(t,)) for t in range(n_threads)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    got = store.get("c")
    assert got.n_objects == n_threads * per_thread
    assert got.revision == 1 + n_threads * per_thread
    assert len({o["id"] for o in got.doc["objects"]}) == n_threads * per_thread


def test_sqlite_survives_reopen_and_uses_wal(tmp_path):
    p = tmp_path / "s.db"
    a = SqliteStore(p)
    a.put("x", _doc(2, "x"))
    a.put("x", _doc(3, "x"))
    b = SqliteStore(p)  # a second worker / a restart
    assert b.revision("x") == 2 and b.get("x").n_objects == 3
    b.delete("x")
    assert a.get("x") is None and a.put("x", _doc(1, "x")).revision == 3
    a.close()
    b.close()
    with sqlite3.connect(p) as con:
        assert con.execute("PRAGMA journal_mode").fetchone()[0].lower() == "wal"


def test_store_errors_are_clear(tmp_path):
    with pytest.raises(StoreError, match="is a folder"):
        SqliteStore(tmp_path)
    with pytest.raises(StoreError, match="does not exist"):
        SqliteStore(tmp_path / "no" / "such" / "s.db")
    junk = tmp_path / "junk.db"
    junk.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(StoreError, match="not a usable sqlite database"):
        SqliteStore(junk)
    with pytest.raises(StoreError, match="not both"):
        open_store(tmp_path / "a.db", "redis://127.0.0.1:1/0")
    assert isinstance(open_store(), MemoryStore)
    pytest.importorskip("redis")
    from sort3d.service.procs import free_port

    with pytest.raises(StoreError, match="cannot reach the Redis server") as e:
        open_store(None, f"redis://user:hunter2secret@127.0.0.1:{free_port()}/0")
    assert "hunter2secret" not in str(e.value)
    assert _safe_url("redis://:pw@h:1/0") == "redis://:***@h:1/0"


def test_redis_two_clients_share_one_map(redis_url):
    from sort3d.service.store import RedisStore

    a, b = RedisStore(redis_url, prefix="share:"), RedisStore(redis_url, prefix="share:")
    a.put("m", _doc(2, "m"))
    assert b.revision("m") == 1 and b.get("m").n_objects == 2
    b.update("m", lambda d: {**d, "objects": d["objects"][:1]})
    assert a.get("m").n_objects == 1 and a.revision("m") == 2
    assert [i.scene_id for i in a.list()] == ["m"]
    a.close()
    b.close()


def test_redis_going_away_is_a_503_not_a_500(tmp_path):
    if shutil.which("redis-server") is None:
        if REDIS_REQUIRED:
            pytest.fail("SORT3D_REQUIRE_REDIS=1 but redis-server is not installed")
        pytest.skip("redis-server is not installed (apt-get install -y redis-server)")
    pytest.importorskip("fastapi")
    from fastapi.testclient import TestClient

    from sort3d.service.app import ServiceConfig, create_app
    from sort3d.service.procs import redis_server
    from sort3d.service.store import RedisStore

    with redis_server(tmp_path) as rs:
        s = RedisStore(rs.url)
        s.put("a", _doc(1, "a"))
    # the server is stopped now
    with pytest.raises(StoreError, match="the Redis store failed"):
        s.revision("a")
    c = TestClient(create_app(ServiceConfig(), s), raise_server_exceptions=False)
    for r in (c.get("/scenes"), c.post("/scenes/a/ground", json={"utterance": "the box"}),
              c.patch("/scenes/a/objects", json={"delete": [0]})):
        assert r.status_code == 503, r.text
        assert r.json()["detail"].startswith("the scene store is unavailable")
    r = c.get("/health")  # a load balancer takes this instance out
    assert r.status_code == 503 and r.json()["status"] == "unavailable"
    s.close()


def test_sessions_keyed_bounded_and_dropped_with_the_scene(store):
    store.put("a", _doc(1, "a"))
    store.put("b", _doc(1, "b"))
    assert store.get_session("a", "s") is None
    store.put_session("a", "s", {"target_id": 1, "label": "box"})
    store.put_session("b", "s", {"target_id": 2})
    store.put_session("a", "t:x", {"target_id": 3})
    assert store.get_session("a", "s") == {"target_id": 1, "label": "box"}
    assert store.get_session("b", "s") == {"target_id": 2} and store.get_session("a", "t:x") == {"target_id": 3}
    got = store.get_session("a", "s")
    got["target_id"] = 99  # the caller's copy
    assert store.get_session("a", "s")["target_id"] == 1
    store.put_session("a", "s", {"target_id": 4})  # a new turn replaces the previous one
    assert store.get_session("a", "s") == {"target_id": 4}
    store.delete("a")
    assert store.get_session("a", "s") is None and store.get_session("a", "t:x") is None
    assert store.get_session("b", "s") == {"target_id": 2}  # another scene's session stays


def test_sessions_are_bounded_in_number_and_time(store):
    store.max_sessions = 3
    for k in range(5):
        store.put_session("a", f"s{k}", {"k": k})
    assert [store.get_session("a", f"s{k}") for k in range(5)] == [None, None, {"k": 2}, {"k": 3}, {"k": 4}]
    store.put_session("a", "s2", {"k": 22})  # written again: now the newest, s3 is the oldest
    store.put_session("a", "s5", {"k": 5})
    assert store.get_session("a", "s3") is None and store.get_session("a", "s2") == {"k": 22}
    store.max_sessions, store.session_ttl_s = 1000, 0.2
    store.put_session("a", "short", {"k": 0})
    assert store.get_session("a", "short") == {"k": 0}
    import time

    time.sleep(0.5)
    assert store.get_session("a", "short") is None


def test_a_damaged_stored_session_reads_as_none(tmp_path):
    s = SqliteStore(tmp_path / "d.db")
    s.put_session("a", "s", {"ok": 1})
    with sqlite3.connect(tmp_path / "d.db") as con:
        con.execute("UPDATE sessions SET value='{broken'")
    assert s.get_session("a", "s") is None
    with sqlite3.connect(tmp_path / "d.db") as con:
        con.execute("UPDATE sessions SET value='[1]'")
    assert s.get_session("a", "s") is None
    s.close()
