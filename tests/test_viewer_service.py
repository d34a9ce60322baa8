"""The served viewer against the real `sort3d serve` app (FastAPI + uvicorn on 127.0.0.1, a free
port, memory store): the page at /, its assets, a typed request answered end to end in Chromium,
and a PATCH of the map redrawn through the revision poll. Skipped while the service package or its
extra is not installed (tests/test_viewer_browser.py covers the same page against a test-only server)."""

from __future__ import annotations

import json
import socket
import threading
import time
import urllib.request

import pytest

from sort3d.engine import ground
from sort3d.scene.io import load_demo_scene, scene_to_dict
from viewer_support import box_pixel, browser_or_skip, close_to, hex_rgb, pixels_near, wait_ready

REFER = "the chair closest to the closet door"


def _service_app():

    try:
        import uvicorn  # noqa: F401

        from sort3d.service.app import ServiceConfig, create_app
        from sort3d.service.store import MemoryStore
    except ImportError as e:
        pytest.skip(f"the service extra is not installed ({e}): pip install 'sort3d[service]'")
    return create_app(ServiceConfig(), MemoryStore())


@pytest.fixture
def service():
    import uvicorn

    app = _service_app()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", access_log=False))
    th = threading.Thread(target=server.run, daemon=True)
    th.start()
    deadline = time.time() + 20
    while not server.started and time.time() < deadline:
        time.sleep(0.05)
    assert server.started, "uvicorn did not start"
    yield f"http://127.0.0.1:{port}"
    server.should_exit = True
    th.join(timeout=10)


def _call(method: str, url: str, body: dict | None = None) -> dict:
    req = urllib.request.Request(url, method=method, data=None if body is None else json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=20) as r:
        return json.loads(r.read())


@pytest.fixture
def page():
    holder: list = []
    browser = browser_or_skip(holder)
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    yield pg
    ctx.close()
    browser.close()
    for pw in holder:
        pw.stop()
    assert not errors, f"page errors: {errors}"


def test_real_service_serves_the_viewer_end_to_end(service, page):
    scene = load_demo_scene()
    _call("PUT", f"{service}/scenes/{scene.scene_id}", scene_to_dict(scene))
    page.goto(service + "/")
    st = wait_ready(page)
    assert st["scene_id"] == scene.scene_id and st["n_boxes"] == scene.n and st["revision"] == 1
    page.fill("#utterance", REFER)
    page.click("#ask button[type=submit]")
    page.wait_for_function("sort3dView.state().target_id !== null && sort3dView.state().ready")
    expected = ground(scene, REFER).to_dict()["target_id"]
    assert page.evaluate("sort3dView.state().target_id") == expected
    target_rgb = hex_rgb(page.evaluate("sort3dView.colors().target"))
    px = pixels_near(page, box_pixel(page, expected))
    assert sum(close_to(p, target_rgb) for p in px) >= len(px) // 2, f"target pixels {px}"
    rev = _call("PATCH", f"{service}/scenes/{scene.scene_id}/objects", {"delete": [expected]})["revision"]
    page.wait_for_function(f"sort3dView.state().revision === {rev} && sort3dView.state().ready", timeout=30_000)
    page.wait_for_function(f"sort3dView.state().target_id !== {expected} && sort3dView.state().target_id !== null",
                           timeout=30_000)
    assert page.evaluate("sort3dView.state().n_boxes") == scene.n - 1
