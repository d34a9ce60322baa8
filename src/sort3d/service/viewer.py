"""The hook that serves the browser viewer (``sort3d.viewer``) at ``/`` when it is installed.

The viewer is a static page that talks to this service's endpoints. ``mount_viewer(app)`` looks for
it in this order and mounts the first folder that holds an ``index.html``:

1. ``sort3d.viewer.static_dir()`` (a function returning the folder);
2. ``sort3d.viewer.STATIC_DIR`` (a path);
3. the package folder ``sort3d/viewer/static``.

Without a viewer, ``GET /`` answers a small JSON pointer to ``/docs`` and ``/health`` instead.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any


def find_viewer_static(module_name: str = "sort3d.viewer") -> Path | None:
    """The viewer's static folder (with an index.html), or None when the viewer is not available."""
    try:
        mod = importlib.import_module(module_name)
    except ImportError:
        return None
    candidates: list[Any] = []
    fn = getattr(mod, "static_dir", None)
    if callable(fn):
        try:
            candidates.append(fn())
        except Exception:  # noqa: BLE001 - a broken viewer must not stop the service
            pass
    if getattr(mod, "STATIC_DIR", None) is not None:
        candidates.append(mod.STATIC_DIR)
    for base in getattr(mod, "__path__", []) or []:
        candidates.append(Path(base) / "static")
    for c in candidates:
        try:
            p = Path(c)
        except TypeError:
            continue
        if (p / "index.html").is_file():
            return p
    return None


def mount_viewer(app: Any, module_name: str = "sort3d.viewer") -> str | None:
    """Serve the viewer at ``/`` if it is there (returns its folder), else a JSON pointer at ``/``."""
    from fastapi.responses import JSONResponse
    from fastapi.staticfiles import StaticFiles

    static = find_viewer_static(module_name)
    if static is None:

        @app.get("/", include_in_schema=False)
        def root() -> JSONResponse:
            return JSONResponse(
                {
                    "service": "sort3d",
                    "docs": "/docs",
                    "health": "/health",
                    "viewer": None,
                    "hint": "the browser viewer is served here when the sort3d.viewer package is installed",
                }
            )

        return None
    app.mount("/", StaticFiles(directory=str(static), html=True), name="viewer")
    return str(static)
