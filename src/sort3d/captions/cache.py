"""sqlite caption cache: key = sha256(crop bytes) + model + prompt -> caption (JSON values, no pickle).

Same idea as the LLM request cache (``sort3d.llm.cache``) but self-contained: the captions package
sits beside ``sort3d.llm`` in the layer stack and does not import it.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any

from .errors import CaptionError


def crop_key(image_bytes: bytes, model: str, prompt: str) -> str:
    h = hashlib.sha256()
    for part in (model.encode(), b"\0", prompt.encode(), b"\0", image_bytes):
        h.update(part)
    return h.hexdigest()


class CaptionCache:
    """key -> JSON store; one connection guarded by a lock (shared by the worker threads)."""

    def __init__(self, path: str | Path):
        self.path = Path(path).expanduser()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._conn = sqlite3.connect(str(self.path), check_same_thread=False, timeout=30.0)
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._conn.execute(
                "CREATE TABLE IF NOT EXISTS captions (key TEXT PRIMARY KEY, value TEXT NOT NULL, created REAL)"
            )
            self._conn.commit()
        except (OSError, sqlite3.Error) as e:
            raise CaptionError(f"{self.path}: cannot open the caption cache ({e})") from None
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def get(self, key: str) -> dict[str, Any] | None:
        with self._lock:
            row = self._conn.execute("SELECT value FROM captions WHERE key = ?", (key,)).fetchone()
            if row is None:
                self.misses += 1
                return None
            self.hits += 1
        try:
            v = json.loads(row[0])
        except json.JSONDecodeError:
            return None
        return v if isinstance(v, dict) else None

    def put(self, key: str, value: dict[str, Any]) -> None:
        blob = json.dumps(value, ensure_ascii=False)
        with self._lock:
            self._conn.execute(
                "INSERT OR REPLACE INTO captions (key, value, created) VALUES (?, ?, ?)", (key, blob, time.time())
            )
            self._conn.commit()

    def __len__(self) -> int:
        with self._lock:
            return int(self._conn.execute("SELECT COUNT(*) FROM captions").fetchone()[0])

    def close(self) -> None:
        with self._lock:
            self._conn.close()
