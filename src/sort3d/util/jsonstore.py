"""A sqlite key -> JSON object store (no pickle), safe to share between threads.

The on-disk caches of the LLM requests (``sort3d.llm.cache``) and of the captions
(``sort3d.captions.cache``) are both one of these, each in its own table. One connection in WAL mode
guarded by a lock; ``hits`` / ``misses`` count the lookups.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any


class JsonStore:
    """key -> JSON object, in table ``table`` of the sqlite file at ``path`` (created when missing).

    A row whose value is not a JSON object (a damaged file) reads as absent. Subclasses name the
    table and say, in ``open_error``, which error a file that cannot be opened raises."""

    table = "entries"

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path).expanduser()
        if not self.table.isidentifier():
            raise ValueError(f"bad table name {self.table!r}")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._conn = sqlite3.connect(str(self.path), check_same_thread=False, timeout=30.0)
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._conn.execute(
                f"CREATE TABLE IF NOT EXISTS {self.table} (key TEXT PRIMARY KEY, value TEXT NOT NULL, created REAL)"
            )
            self._conn.commit()
        except (OSError, sqlite3.Error) as e:
            raise self.open_error(e) from None
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def open_error(self, e: Exception) -> Exception:
        """The error raised when the file cannot be opened or created."""
        return ValueError(f"cannot open {self.path}: {e}")

    def get(self, key: str) -> dict[str, Any] | None:
        with self._lock:
            row = self._conn.execute(f"SELECT value FROM {self.table} WHERE key = ?", (key,)).fetchone()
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
                f"INSERT OR REPLACE INTO {self.table} (key, value, created) VALUES (?, ?, ?)", (key, blob, time.time())
            )
            self._conn.commit()

    def __len__(self) -> int:
        with self._lock:
            return int(self._conn.execute(f"SELECT COUNT(*) FROM {self.table}").fetchone()[0])

    def close(self) -> None:
        with self._lock:
            self._conn.close()
