"""Shared helpers for the captions tests: synthetic frames folders with exact ground truth."""

from __future__ import annotations

import base64
import contextlib
import io
import json
import re
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from sort3d.captions.camera import Camera, look_at
from sort3d.captions.synthetic import (
    PAINTS,
    orbit_poses,
    pinhole_camera,
    room_bounds,
    synthetic_scene,
    write_frames,
)
from sort3d.scene.attributes import color_name
from sort3d.scene.model import Scene, make_scene


def painted_frames(root: Path, n_objects: int = 12, n_frames: int = 12, model: str = "pinhole", seed: int = 0,
                   depth: bool = True):
    scene, painted, room = synthetic_scene(n_objects, seed)
    cam = pinhole_camera(160, 120) if model == "pinhole" else Camera("equirectangular", 320, 160)
    poses = orbit_poses(scene, n_frames, room, seed=seed, model=model)
    colors = np.array([PAINTS[p] for p in painted], float)
    rendered = write_frames(root, scene, colors, cam, poses, room=room_bounds(room), depth=depth)
    return scene, painted, colors, cam, poses, rendered


def occlusion_scene() -> tuple[Scene, np.ndarray]:
    """A red box (id 1) hidden behind a blue panel (id 2) from camera 0; visible from cameras 1 and 2."""
    scene = make_scene("occl", [
        {"id": 1, "label": "box", "center": [4.0, 3.0, 0.5], "size": [1.0, 1.0, 1.0]},
        {"id": 2, "label": "panel", "center": [2.5, 3.0, 1.0], "size": [0.1, 3.0, 2.0]},
    ])
    colors = np.array([PAINTS["red"], PAINTS["blue"]], float)
    return scene, colors


def occlusion_poses() -> np.ndarray:
    return np.stack([
        look_at([1.0, 3.0, 1.0], [4.0, 3.0, 0.5]),  # behind the panel
        look_at([4.0, 0.8, 1.2], [4.0, 3.0, 0.5]),  # side view, 2.2 m
        look_at([7.2, 3.0, 1.2], [4.0, 3.0, 0.5]),  # far side, 3.2 m
    ])


class FakeVLM:
    """State shared with the handler: requests seen, failures to inject, concurrency reached."""

    def __init__(self) -> None:
        self.requests: list[dict[str, Any]] = []
        self.fail: list[int] = []  # HTTP statuses to answer with, one per request, before normal answers
        self.delay = 0.0
        self.active = 0
        self.max_active = 0
        self.raw: bytes | None = None
        self.lock = threading.Lock()


def _caption_from_pixels(payload: dict[str, Any]) -> str:
    user = payload["messages"][1]["content"]
    text = next(p["text"] for p in user if p["type"] == "text")
    url = next(p["image_url"]["url"] for p in user if p["type"] == "image_url")
    label = re.search(r"Describe the (.+?) in this image", text).group(1)
    assert url.startswith("data:image/jpeg;base64,")
    img = np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGB"))
    h, w = img.shape[:2]
    centre = img[int(0.4 * h): max(int(0.6 * h), int(0.4 * h) + 1), int(0.4 * w): max(int(0.6 * w), int(0.4 * w) + 1)]
    name = color_name(np.median(centre.reshape(-1, 3), axis=0))
    return f"**The {label} is {name}, plastic, boxy.** It has four corners."


@contextlib.contextmanager
def fake_vlm_server() -> Iterator[tuple[str, FakeVLM]]:
    """A local OpenAI-compatible chat server on loopback (no real VLM): it answers with a caption
    computed from the median colour of the crop's centre; yields (base URL, state)."""
    state = FakeVLM()

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args: Any) -> None:
            pass

        def do_POST(self) -> None:
            body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
            with state.lock:
                state.requests.append({"path": self.path, "body": body, "auth": self.headers.get("Authorization")})
                state.active += 1
                state.max_active = max(state.max_active, state.active)
                status = state.fail.pop(0) if state.fail else 200
            try:
                time.sleep(state.delay)
                if status != 200:
                    self.send_response(status)
                    self.end_headers()
                    self.wfile.write(b'{"error": "injected"}')
                    return
                if state.raw is not None:
                    out = state.raw
                else:
                    out = json.dumps({"choices": [{"message": {"role": "assistant",
                                                               "content": _caption_from_pixels(body)}}]}).encode()
                self.send_response(200)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(out)))
                self.end_headers()
                self.wfile.write(out)
            finally:
                with state.lock:
                    state.active -= 1

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    th = threading.Thread(target=httpd.serve_forever, daemon=True)
    th.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}/v1", state
    finally:
        httpd.shutdown()
        httpd.server_close()
        th.join(5)
