"""The viewer page: a standalone HTML file (assets and data inlined) or the served index page.

The page is plain HTML + JavaScript (``static/viewer.js``) drawing with a vendored three.js bundle
(``static/three.bundle.min.js``, MIT, licence in ``static/LICENSE-three.txt``); it needs no Python at
view time and no network. Data goes in one ``<script type="application/json">`` block:
``{"mode": "standalone", "scene": <native scene document>, "answers": [<result dicts>], ...}`` or
``{"mode": "served", "api": "<base url>"}``.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..errors import Sort3DError

STATIC = Path(__file__).with_name("static")
ASSETS = ("three.bundle.min.js", "viewer.js", "viewer.css")
# a standalone file keeps at most this many free-space points (evenly thinned; the page only draws them)
MAX_FREE_POINTS = 20000


class ViewerError(Sort3DError):
    """The viewer was given something it cannot draw (the message names the problem)."""


def static_dir() -> Path:
    """The folder of the viewer's static assets (three.js bundle, viewer.js, viewer.css, licence)."""
    return STATIC


@lru_cache(maxsize=8)
def _asset(name: str) -> str:
    path = STATIC / name
    try:
        return path.read_text(encoding="utf-8")
    except OSError as e:  # a broken install, not a user error
        raise ViewerError(f"viewer asset {path} is missing ({e}); reinstall sort3d") from None


def _json_for_script(data: Any) -> str:
    """JSON that is safe inside a <script> element: '<' only occurs in strings, where \\u003c is equal."""
    try:
        text = json.dumps(data, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    except ValueError as e:
        raise ViewerError(f"the viewer data is not valid JSON: {e} (NaN / Infinity are not allowed)") from None
    except TypeError as e:
        raise ViewerError(f"the viewer data is not JSON-serialisable: {e}") from None
    return text.replace("<", "\\u003c").replace("\u2028", "\\u2028").replace("\u2029", "\\u2029")


def _inline_script(code: str) -> str:
    if "</script" in code.lower():  # would end the element early
        code = code.replace("</script", "<\\/script").replace("</SCRIPT", "<\\/SCRIPT")
    return f"<script>\n{code}\n</script>"


def _page(title: str, data: dict[str, Any], assets: str | None) -> str:
    """assets=None: inline every asset; else a URL prefix (e.g. 'static/' or '../viewer/') to link them."""
    template = _asset("page.html")
    if assets is None:
        style = f"<style>\n{_asset('viewer.css')}\n</style>"
        scripts = "\n".join(_inline_script(_asset(n)) for n in ASSETS if n.endswith(".js"))
    else:
        base = html.escape(assets if assets.endswith("/") or not assets else assets + "/", quote=True)
        style = f'<link rel="stylesheet" href="{base}viewer.css">'
        scripts = "\n".join(f'<script src="{base}{n}"></script>' for n in ASSETS if n.endswith(".js"))
    return (
        template.replace("{{TITLE}}", html.escape(title))
        .replace("{{STYLE}}", style)
        .replace("{{DATA}}", _json_for_script(data))
        .replace("{{SCRIPTS}}", scripts)
    )


def check_scene_doc(doc: Any) -> dict[str, Any]:
    """A scene document the page can draw: a dict with an ``objects`` list (ViewerError otherwise)."""
    if not isinstance(doc, dict):
        raise ViewerError(f"the scene must be a native scene document (a dict), got {type(doc).__name__}")
    if not isinstance(doc.get("objects"), list):
        raise ViewerError("the scene document has no 'objects' list")
    return doc


def thin_scene_doc(doc: dict[str, Any], max_free_points: int = MAX_FREE_POINTS) -> dict[str, Any]:
    """A copy of ``doc`` with at most ``max_free_points`` free-space points (every k-th), rounded to mm."""
    doc = check_scene_doc(doc)
    out = dict(doc)
    fs = doc.get("free_space")
    if isinstance(fs, list) and fs:
        step = max(1, math.ceil(len(fs) / max(1, max_free_points)))
        pts = []
        for p in fs[::step]:
            if isinstance(p, list | tuple) and len(p) >= 3 and all(isinstance(x, int | float) and math.isfinite(x) for x in p[:3]):
                pts.append([round(float(x), 3) for x in p[:3]])
        out["free_space"] = pts
    return out


def _check_results(results: Sequence[Any]) -> list[dict[str, Any]]:
    if isinstance(results, dict) or not isinstance(results, Sequence):
        raise ViewerError("answers must be a list of result dicts (result.to_dict())")
    out = []
    for k, r in enumerate(results):
        d = r.to_dict() if hasattr(r, "to_dict") and callable(r.to_dict) else r
        if not isinstance(d, dict):
            raise ViewerError(f"answers[{k}] must be a result dict, got {type(d).__name__}")
        out.append(d)
    return out


def standalone_html(
    scene_doc: dict[str, Any],
    results: Sequence[Any] = (),
    *,
    title: str | None = None,
    robot_pose: Sequence[float] | None = None,
    assets: str | None = None,
    max_free_points: int = MAX_FREE_POINTS,
) -> str:
    """One self-contained HTML page showing ``scene_doc`` (native scene JSON) and the answers.

    ``results``: result dicts (``result.to_dict()``; objects with ``to_dict`` are converted), shown
    with a selector when there are several; ``#answer=N`` / ``#step=K`` in the URL pick one.
    ``robot_pose``: (x, y) where the drawn route starts. ``assets=None`` inlines the JavaScript and CSS
    (no network, no server); a URL prefix links them instead (bench failure files share one copy).
    """
    doc = thin_scene_doc(scene_doc, max_free_points)
    answers = _check_results(results)
    data: dict[str, Any] = {"mode": "standalone", "scene": doc, "answers": answers}
    if robot_pose is not None:
        p = [float(x) for x in robot_pose]
        if len(p) < 2 or not all(math.isfinite(x) for x in p):
            raise ViewerError(f"robot_pose must be 2 or 3 finite numbers, got {robot_pose!r}")
        data["robot_pose"] = {"x": p[0], "y": p[1]}
    name = title or f"sort3d · {doc.get('scene_id', 'scene')}"
    return _page(name, data, assets)


def served_index_html(api: str = "", *, static_url: str | None = None, poll_ms: int = 2000) -> str:
    """The page the service serves at ``/``: pick a stored scene, type a request, see the answer.

    It calls ``GET {api}/scenes``, ``GET {api}/scenes/{id}`` (polled every ``poll_ms`` to redraw when
    the revision changes) and ``POST {api}/scenes/{id}/ground``. ``static_url=None`` inlines the
    assets (nothing else to mount); else the assets are linked under that URL (mount
    ``static_dir()`` there).
    """
    if not isinstance(poll_ms, int) or poll_ms < 100:
        raise ViewerError(f"poll_ms must be an integer >= 100, got {poll_ms!r}")
    return _page("sort3d viewer", {"mode": "served", "api": api.rstrip("/"), "poll_ms": poll_ms}, static_url)


def write_standalone(path: str | Path, scene_doc: dict[str, Any], results: Sequence[Any] = (), **kw: Any) -> Path:
    """Write ``standalone_html(...)`` to ``path`` (parents created); returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(standalone_html(scene_doc, results, **kw), encoding="utf-8")
    return p


def copy_assets(dest: str | Path) -> Path:
    """Copy the page's assets (and the three.js licence) into ``dest``, for pages made with
    ``assets=<url of dest>``; returns ``dest``."""
    d = Path(dest)
    d.mkdir(parents=True, exist_ok=True)
    for name in (*ASSETS, "LICENSE-three.txt"):
        (d / name).write_text(_asset(name), encoding="utf-8")
    return d
