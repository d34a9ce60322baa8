"""The HTTP grounding service (``sort3d serve``; extra ``service``: FastAPI, uvicorn, redis-py).

``create_app(ServiceConfig(...), store)`` builds the FastAPI app; stores are in ``.store``
(memory, sqlite, Redis). FastAPI is imported only when an app is built, so importing this package
works without the extra. See ``docs/service.md``.
"""

from __future__ import annotations

from typing import Any

from .store import MemoryStore, RedisStore, SceneStore, SqliteStore, StoreError, open_store


def create_app(*args: Any, **kwargs: Any) -> Any:
    """See ``sort3d.service.app.create_app``."""
    from .app import create_app as _create

    return _create(*args, **kwargs)


__all__ = ["MemoryStore", "RedisStore", "SceneStore", "SqliteStore", "StoreError", "create_app", "open_store"]
