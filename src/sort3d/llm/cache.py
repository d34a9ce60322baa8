"""On-disk request cache: sqlite3 with JSON values (no pickle), safe to share between threads.

Key = sha256 of the canonical JSON of (model, messages, tools, tool_choice, response_format, sampling
parameters). A rerun of the same statements with the same settings makes no requests and gives the
same numbers (the cached usage counts are replayed). The store is ``sort3d.util.jsonstore.JsonStore``
(shared with the caption cache), table ``responses``.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from ..util.jsonstore import JsonStore


def request_key(payload: dict[str, Any]) -> str:
    blob = json.dumps(payload, sort_keys=True, separators=(",", ":"), ensure_ascii=False, default=str)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


class RequestCache(JsonStore):
    """A tiny key -> JSON store of model replies. One connection guarded by a lock (sqlite is fine with that)."""

    table = "responses"

    def open_error(self, e: Exception) -> Exception:
        return ValueError(f"cannot open the LLM cache at {self.path}: {e}")
