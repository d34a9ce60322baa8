"""The shared sqlite JSON store behind the LLM request cache and the caption cache."""

from __future__ import annotations

import sqlite3
import threading

import pytest

from sort3d.captions.cache import CaptionCache
from sort3d.captions.errors import CaptionError
from sort3d.llm.cache import RequestCache
from sort3d.util.jsonstore import JsonStore


def test_round_trip_counts_and_reopen(tmp_path):
    path = tmp_path / "s.sqlite"
    store = JsonStore(path)
    assert store.get("a") is None and store.misses == 1
    store.put("a", {"x": [1, 2], "t": "é"})
    store.put("a", {"x": 3})  # replaces
    assert store.get("a") == {"x": 3} and store.hits == 1 and len(store) == 1
    store.close()
    again = JsonStore(path)
    assert again.get("a") == {"x": 3}
    again.close()


def test_each_cache_keeps_its_own_table(tmp_path):
    path = tmp_path / "both.sqlite"
    req, cap = RequestCache(path), CaptionCache(path)
    req.put("k", {"from": "llm"})
    assert cap.get("k") is None and req.get("k") == {"from": "llm"}
    tables = {r[0] for r in sqlite3.connect(path).execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert {"responses", "captions"} <= tables
    req.close()
    cap.close()


def test_damaged_value_reads_as_absent(tmp_path):
    store = CaptionCache(tmp_path / "c.sqlite")
    with store._lock:
        store._conn.execute("INSERT INTO captions (key, value, created) VALUES ('bad', '{not json', 0)")
        store._conn.execute("INSERT INTO captions (key, value, created) VALUES ('list', '[1]', 0)")
    assert store.get("bad") is None and store.get("list") is None
    store.close()


def test_open_errors_name_the_cache(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(CaptionError, match="cannot open the caption cache"):
        CaptionCache(blocker / "sub" / "c.sqlite")
    with pytest.raises(ValueError, match="cannot open the LLM cache"):
        RequestCache(blocker / "sub" / "c.sqlite")


def test_threads_share_one_store(tmp_path):
    store = JsonStore(tmp_path / "t.sqlite")

    def work(k: int) -> None:
        for j in range(20):
            store.put(f"{k}-{j}", {"v": j})
            assert store.get(f"{k}-{j}") == {"v": j}

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(store) == 80 and store.hits == 80
    store.close()
