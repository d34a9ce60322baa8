"""Shared pieces of the viewer tests: the browser (Playwright + Debian's Chromium, skipped with a
reason when missing unless SORT3D_REQUIRE_BROWSER=1), pixel checks, and a test-only HTTP server
implementing the service endpoints the served page uses, backed by the real engine."""

from __future__ import annotations

import io
import json
import os
import re
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import pytest

CHROMIUM = os.environ.get("SORT3D_CHROMIUM", "/usr/bin/chromium")
SHARED = Path(os.environ.get("SORT3D_SHARED_DATA") or Path(__file__).resolve().parents[1].parent / "shared" / "data")


def browser_or_skip(playwright_ctx: list) -> Any:
    """A headless Chromium (software WebGL); skip (or fail under SORT3D_REQUIRE_BROWSER=1) when missing."""
    required = os.environ.get("SORT3D_REQUIRE_BROWSER") == "1"

    def missing(why: str) -> None:
        if required:
            pytest.fail(f"SORT3D_REQUIRE_BROWSER=1 but {why}")
        pytest.skip(why)

    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        missing("playwright is not installed (pip install 'sort3d[viz]')")
    if not Path(CHROMIUM).exists():
        missing(f"no Chromium at {CHROMIUM} (apt-get install -y chromium)")
    from sort3d.viewer.timing import CHROMIUM_ARGS

    pw = sync_playwright().start()
    playwright_ctx.append(pw)
    return pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)


def wait_ready(page: Any, timeout: int = 60_000) -> dict:
    page.wait_for_function("window.sort3dView && window.sort3dView.state().ready", timeout=timeout)
    return page.evaluate("window.sort3dView.state()")


def hex_rgb(v: int) -> tuple[int, int, int]:
    return (v >> 16) & 255, (v >> 8) & 255, v & 255


_UNPAINTED = {(255, 255, 255), (233, 235, 239)}  # no canvas drawn there yet: white, or the page's background


def pixels_near(page: Any, xy: tuple[float, float], radius: int = 4) -> list[tuple[int, int, int]]:
    """RGB pixels of a real screenshot in a (2r+1)^2 window around a client point.

    The canvas clears to #f4f5f7, never pure white nor the page's #e9ebef: a window that is all
    (255, 255, 255) or all (233, 235, 239) is the page behind a canvas the compositor has not painted yet
    (both seen on a loaded machine with SwiftShader), so the screenshot is taken again, up to 2 s, before
    the pixels are returned."""
    out: list[tuple[int, int, int]] = []
    for _ in range(10):
        out = _screenshot_pixels(page, xy, radius)
        if any(p not in _UNPAINTED for p in out):
            break
        page.wait_for_timeout(200)
    return out


def _screenshot_pixels(page: Any, xy: tuple[float, float], radius: int) -> list[tuple[int, int, int]]:
    from PIL import Image

    page.evaluate("sort3dView.renderNow()")  # draw the current state right before the screenshot
    png = page.screenshot()
    img = Image.open(io.BytesIO(png)).convert("RGB")
    dpr = float(page.evaluate("window.devicePixelRatio || 1"))
    cx, cy = int(round(xy[0] * dpr)), int(round(xy[1] * dpr))
    out: list[tuple[int, int, int]] = []
    for dx in range(-radius, radius + 1, 2):
        for dy in range(-radius, radius + 1, 2):
            x, y = cx + dx, cy + dy
            if 0 <= x < img.width and 0 <= y < img.height:
                r, g, b = img.getpixel((x, y))  # type: ignore[misc]
                out.append((int(r), int(g), int(b)))
    return out


def close_to(px: tuple[int, int, int], rgb: tuple[int, int, int], tol: float = 70.0) -> bool:
    return sum((a - b) ** 2 for a, b in zip(px, rgb, strict=True)) ** 0.5 <= tol


def box_pixel(page: Any, oid: int) -> tuple[float, float]:
    """Client coordinates where the centre of object ``oid`` projects, with the page's own camera."""
    p = page.evaluate("(id) => { const b = sort3dView.box(id); return b && sort3dView.project(b.center); }", oid)
    assert p is not None, f"object {oid} is not drawn"
    assert p["inside"], f"object {oid} projects outside the view: {p}"
    return p["x"], p["y"]


# ------------------------------------------------------------------------------ test-only service
class FakeService:
    """The endpoints of ``sort3d serve`` the viewer uses, with the service's response shapes, on
    127.0.0.1 with a free port: GET / (the served page) and /viewer/static/* (its assets),
    GET /scenes -> {scenes: [{scene_id, revision, n_objects}]}, GET /scenes/{id} -> {scene_id,
    revision, n_objects, scene}, POST /scenes/{id}/ground (the real engine) -> result + revision,
    PATCH /scenes/{id}/objects {upsert, delete} -> {revision}."""

    def __init__(self, scenes: dict[str, dict], token: str | None = None):
        from sort3d.viewer import served_index_html

        self.docs = {k: json.loads(json.dumps(v)) for k, v in scenes.items()}
        self.revisions = dict.fromkeys(self.docs, 1)
        self.lock = threading.Lock()
        # as sort3d serve mounts it: the page at /, its assets linked under /viewer/static/
        self.index = served_index_html("", static_url="/viewer/static/", poll_ms=300)
        self.requests: list[str] = []
        self.token = token
        svc = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *a: Any) -> None:  # quiet
                pass

            def _send(self, code: int, body: Any, ctype: str = "application/json") -> None:
                data = body.encode() if isinstance(body, str) else json.dumps(body).encode()
                self.send_response(code)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def _body(self) -> Any:
                n = int(self.headers.get("Content-Length") or 0)
                return json.loads(self.rfile.read(n) or b"{}")

            def _denied(self) -> bool:
                if svc.token is None or self.headers.get("Authorization") == f"Bearer {svc.token}":
                    return False
                self._send(401, {"detail": "missing or wrong bearer token"})
                return True

            def do_GET(self) -> None:  # noqa: N802
                svc.requests.append(f"GET {self.path}")
                if self.path.startswith("/scenes") and self._denied():
                    return None
                if self.path == "/":
                    return self._send(200, svc.index, "text/html; charset=utf-8")
                if self.path.startswith("/viewer/static/"):
                    from sort3d.viewer import static_dir

                    f = static_dir() / self.path.rsplit("/", 1)[1]
                    if f.is_file():
                        ctype = {"js": "text/javascript", "css": "text/css"}.get(f.suffix[1:], "text/plain")
                        return self._send(200, f.read_text(encoding="utf-8"), ctype)
                if self.path == "/scenes":
                    with svc.lock:
                        return self._send(200, {"scenes": [{"scene_id": k, "revision": svc.revisions[k],
                                                            "n_objects": len(d["objects"])} for k, d in svc.docs.items()]})
                m = re.fullmatch(r"/scenes/([^/]+)", self.path)
                if m and m.group(1) in svc.docs:
                    with svc.lock:
                        doc = svc.docs[m.group(1)]
                        return self._send(200, {"scene_id": m.group(1), "revision": svc.revisions[m.group(1)],
                                                "n_objects": len(doc["objects"]), "scene": doc})
                return self._send(404, {"detail": f"no such path {self.path}"})

            def do_POST(self) -> None:  # noqa: N802
                svc.requests.append(f"POST {self.path}")
                if self._denied():
                    return None
                m = re.fullmatch(r"/scenes/([^/]+)/ground", self.path)
                if not m or m.group(1) not in svc.docs:
                    return self._send(404, {"detail": "no such scene"})
                from sort3d.engine import GroundingError, ground
                from sort3d.scene.io import scene_from_dict

                body = self._body()
                with svc.lock:
                    doc, rev = svc.docs[m.group(1)], svc.revisions[m.group(1)]
                pose = body.get("robot_pose")
                pos = [pose["x"], pose["y"]] if isinstance(pose, dict) else pose
                try:
                    r = ground(scene_from_dict(doc), body.get("utterance"), engine=body.get("engine") or "offline",
                               robot_position=pos).to_dict()
                except GroundingError as e:
                    return self._send(422, {"detail": str(e)})
                return self._send(200, {**r, "revision": rev})

            def do_PATCH(self) -> None:  # noqa: N802
                m = re.fullmatch(r"/scenes/([^/]+)/objects", self.path)
                if not m or m.group(1) not in svc.docs:
                    return self._send(404, {"detail": "no such scene"})
                body = self._body()
                with svc.lock:
                    doc = svc.docs[m.group(1)]
                    gone = {int(i) for i in body.get("delete") or []}
                    new = {int(o["id"]): o for o in body.get("upsert") or []}
                    objs = [o for o in doc["objects"] if o["id"] not in gone and o["id"] not in new]
                    doc["objects"] = objs + list(new.values())
                    svc.revisions[m.group(1)] += 1
                    return self._send(200, {"revision": svc.revisions[m.group(1)]})

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    def __enter__(self) -> FakeService:
        self.thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(timeout=5)

    def patch(self, scene_id: str, upsert: list[dict] | None = None, delete: list[int] | None = None) -> int:
        import urllib.request

        req = urllib.request.Request(f"{self.url}/scenes/{scene_id}/objects", method="PATCH",
                                     data=json.dumps({"upsert": upsert or [], "delete": delete or []}).encode(),
                                     headers={"Content-Type": "application/json"})
        with urllib.request.urlopen(req, timeout=10) as resp:
            return int(json.loads(resp.read())["revision"])
