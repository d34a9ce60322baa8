"""Shared test helpers: one box / scene factory for every test module.

``box(id, label, center, size, **extra)`` is the object dict that ``make_scene`` and the native scene
format read (``heading`` makes it an oriented box; ``color``, ``front``, ``caption``, ``nyu_label``...
pass through); ``aabb=True`` also writes ``aabb_min`` / ``aabb_max`` (scene files on disk).
``scene_of(*boxes, scene_id=..., **scene_fields)`` builds the Scene.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import pytest

from sort3d.scene.model import Scene, make_scene


def box(i: int, label: str, c: Sequence[float], s: Sequence[float], *, aabb: bool = False,
        **kw: Any) -> dict[str, Any]:
    o: dict[str, Any] = {"id": i, "label": label, "center": list(c), "size": list(s), **kw}
    if aabb:
        o["aabb_min"] = [c[k] - s[k] / 2 for k in range(3)]
        o["aabb_max"] = [c[k] + s[k] / 2 for k in range(3)]
    return o


def scene_of(*objects: dict[str, Any], scene_id: str = "test", free_space: np.ndarray | None = None,
             **kw: Any) -> Scene:
    return make_scene(scene_id, list(objects), free_space=free_space, **kw)


@pytest.fixture(scope="module")
def redis_url(tmp_path_factory: Any) -> Iterator[str]:
    """A real redis-server on a free loopback port with a temp folder, for one test module (skips when
    redis-server or redis-py is missing; ``SORT3D_REQUIRE_REDIS=1`` turns the missing server into a failure)."""
    if shutil.which("redis-server") is None:
        if os.environ.get("SORT3D_REQUIRE_REDIS") == "1":
            pytest.fail("SORT3D_REQUIRE_REDIS=1 but redis-server is not installed")
        pytest.skip("redis-server is not installed (apt-get install -y redis-server)")
    pytest.importorskip("redis")
    from sort3d.service.procs import redis_server

    with redis_server(tmp_path_factory.mktemp("redis")) as rs:
        yield rs.url
