"""The hook that serves the browser viewer (``sort3d.viewer``) at ``/`` when it is installed.

The viewer is a page that talks to this service's endpoints (``GET /scenes``, ``GET /scenes/{id}``,
``POST /scenes/{id}/ground``). ``mount_viewer(app)`` looks for it in this order:

1. ``sort3d.viewer.served_index_html(api, static_url=...)`` and ``sort3d.viewer.static_dir()``: ``GET /``
   answers that page, the assets are mounted at ``/viewer/static/``;
2. a static folder with an ``index.html`` (``static_dir()``, ``STATIC_DIR`` or ``sort3d/viewer/static``):
   mounted at ``/``.

Without a viewer, ``GET /`` answers a small JSON pointer to ``/docs`` and ``/health`` instead.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

STATIC_URL = "/viewer/static"


def _module(module_name: str) -> Any:
    try:
        return importlib.import_module(module_name)
    except ImportError:
        return None


def _static_candidates(mod: Any) -> list[Path]:
    out: list[Path] = []
    fn = getattr(mod, "static_dir", None)
    if callable(fn):
        try:
            out.append(Path(fn()))
        except Exception:  # noqa: BLE001 - a broken viewer must not stop the service
            pass
    if getattr(mod, "STATIC_DIR", None) is not None:
        try:
            out.append(Path(mod.STATIC_DIR))
        except TypeError:
            pass
    for base in getattr(mod, "__path__", []) or []:
        out.append(Path(base) / "static")
    return [p for p in out if p.is_dir()]


def find_viewer_static(module_name: str = "sort3d.viewer") -> Path | None:
    """The viewer's static folder holding an index.html, or None."""
    mod = _module(module_name)
    if mod is None:
        return None
    for p in _static_candidates(mod):
        if (p / "index.html").is_file():
            return p
    return None


def mount_viewer(app: Any, module_name: str = "sort3d.viewer") -> str | None:
    """Serve the viewer at ``/`` if it is there (returns what was mounted), else a JSON pointer."""
    from fastapi.responses import HTMLResponse, JSONResponse
    from fastapi.staticfiles import StaticFiles

    mod = _module(module_name)
    page_fn = getattr(mod, "served_index_html", None) if mod is not None else None
    statics = _static_candidates(mod) if mod is not None else []
    if callable(page_fn) and statics:
        try:
            page = str(page_fn("", static_url=STATIC_URL + "/"))
        except Exception:  # noqa: BLE001 - a broken viewer must not stop the service
            page = None
        if page is not None:
            app.mount(STATIC_URL, StaticFiles(directory=str(statics[0])), name="viewer-static")

            @app.get("/", include_in_schema=False)
            def viewer_page() -> HTMLResponse:
                return HTMLResponse(page)

            return f"{module_name}.served_index_html + {statics[0]}"
    static = find_viewer_static(module_name)
    if static is not None:
        app.mount("/", StaticFiles(directory=str(static), html=True), name="viewer")
        return str(static)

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
