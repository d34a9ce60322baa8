"""sqlite caption cache: key = sha256(crop bytes) + model + prompt -> caption (JSON values, no pickle).

The store is ``sort3d.util.jsonstore.JsonStore`` (shared with the LLM request cache), table ``captions``.
"""

from __future__ import annotations

import hashlib

from ..util.jsonstore import JsonStore
from .errors import CaptionError


def crop_key(image_bytes: bytes, model: str, prompt: str) -> str:
    h = hashlib.sha256()
    for part in (model.encode(), b"\0", prompt.encode(), b"\0", image_bytes):
        h.update(part)
    return h.hexdigest()


class CaptionCache(JsonStore):
    """key -> caption JSON; one connection guarded by a lock (shared by the worker threads)."""

    table = "captions"

    def open_error(self, e: Exception) -> Exception:
        return CaptionError(f"{self.path}: cannot open the caption cache ({e})")
