"""``sort3d bench lazy-caption``: lazy captions per request against captioning the whole scene first.

For each synthetic painted scene (``sort3d.captions.bench.render_bench_scene``): ``queries`` requests
"the <painted colour> <label>" for random objects, grounded offline with a fresh
``LazyCaptioner`` (each request captions the objects whose label it names, once); then, in the same
run, ``caption_scene`` on every object from a freshly loaded frame set (the eager alternative). Figures: caption time of the
requests that captioned something and of those that only reused captions, objects captioned per
request, share of the scene captioned after all requests, and accuracy on the requests whose colour
+ label pair names exactly one object.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..captions.bench import render_bench_scene
from ..captions.frames import load_frames
from ..captions.pipeline import LazyCaptioner, caption_scene
from ..engine import ground


def _p50(xs: list[float]) -> float | None:
    return round(float(np.median(xs)), 2) if xs else None


def run_lazy_caption_bench(n_objects: int = 50, n_frames: int = 300, n_scenes: int = 1, queries: int = 20,
                           camera: str = "pinhole", width: int = 320, height: int = 240,
                           work: str | Path | None = None, frame_cache: int = 16,
                           log: Callable[[str], None] | None = None) -> dict[str, Any]:
    tmp = tempfile.TemporaryDirectory(prefix="sort3d_lazy_bench_") if work is None else None
    root = Path(tmp.name if tmp is not None else work)  # type: ignore[arg-type]
    first_ms: list[float] = []
    reuse_ms: list[float] = []
    per_request: list[int] = []
    eager_s: list[float] = []
    covered: list[float] = []
    hits = asked = 0
    try:
        for seed in range(n_scenes):
            scene, painted, d, _ = render_bench_scene(root, seed, n_objects, n_frames, camera, width, height, True)
            fs = dataclasses.replace(load_frames(d), cache_size=frame_cache)
            lazy = LazyCaptioner(fs)
            rng = np.random.default_rng(seed)
            pairs = list(zip(painted, scene.labels, strict=True))
            for row in rng.integers(0, scene.n, size=queries):
                res = ground(scene, f"the {painted[row]} {scene.labels[row]}", captioner=lazy)
                block = res.captions or {}
                ms = res.timing_ms.get("caption", 0.0)
                (first_ms if block.get("captioned") else reuse_ms).append(ms)
                per_request.append(len(block.get("captioned") or []))
                if pairs.count(pairs[row]) == 1:
                    asked += 1
                    hits += int(res.target_id == int(scene.ids[row]))
            covered.append(lazy.captioned / scene.n)
            t0 = time.perf_counter()
            caption_scene(scene, load_frames(d))  # fresh frames: nothing read by the requests is reused
            eager_s.append(time.perf_counter() - t0)
            if log:
                log(f"scene {seed}: {queries} requests captioned {lazy.captioned}/{scene.n} objects; "
                    f"whole scene captioned in {eager_s[-1]:.2f} s")
    finally:
        if tmp is not None:
            tmp.cleanup()
    return {
        "camera": camera, "scenes": n_scenes, "objects_per_scene": n_objects, "frames_per_scene": n_frames,
        "queries_per_scene": queries, "frame_cache": frame_cache,
        "requests_that_captioned": len(first_ms), "requests_that_reused": len(reuse_ms),
        "caption_ms_p50_captioning_requests": _p50(first_ms),
        "caption_ms_p50_reusing_requests": _p50(reuse_ms),
        "objects_captioned_per_request_mean": round(float(np.mean(per_request)), 2) if per_request else None,
        "share_of_scene_captioned": round(float(np.mean(covered)), 3) if covered else None,
        "eager_caption_scene_s": round(float(np.mean(eager_s)), 3) if eager_s else None,
        "accuracy_unique_colour_label": round(hits / asked, 4) if asked else None,
        "unique_requests": asked,
        "cores": os.cpu_count(), "load_avg_1min": round(os.getloadavg()[0], 2),
    }


__all__ = ["run_lazy_caption_bench"]
