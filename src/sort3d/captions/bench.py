"""``sort3d bench caption``: the offline captioner on synthetic painted scenes.

For each seed: a room with ``n_objects`` painted boxes, ``n_frames`` rendered frames (colour JPEG,
uint16 depth, poses; rendering is setup and not timed; with ``work`` the frames are kept and reused
by a later run with the same settings), then ``caption_scene`` (timed: wall clock and process CPU
time, offline backend, no CLIP). Agreement = share of objects whose first colour name is the
painted colour.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .camera import Camera
from .frames import load_frames
from .pipeline import caption_scene
from .synthetic import PAINTS, orbit_poses, pinhole_camera, room_bounds, synthetic_scene, write_frames


def render_bench_scene(root: Path, seed: int, n_objects: int, n_frames: int, camera: str, width: int, height: int,
                       depth: bool) -> tuple[Any, list[str], Path, float]:
    """Synthetic scene ``seed`` and its frames under ``root/scene_<seed>`` (kept and reused when a
    previous run wrote them with the same settings): (scene, painted colour names, folder, render s)."""
    scene, painted, room = synthetic_scene(n_objects, seed)
    cam = pinhole_camera(width, height) if camera == "pinhole" else Camera("equirectangular", 2 * height, height)
    d = root / f"scene_{seed}"
    spec = {"objects": n_objects, "frames": n_frames, "camera": cam.to_dict(), "depth": depth, "seed": seed}
    t0 = time.perf_counter()
    stamp = d / "bench_spec.json"
    if stamp.exists() and json.loads(stamp.read_text(encoding="utf-8")) == spec:
        return scene, painted, d, 0.0  # frames of a previous run with the same settings (--work)
    if d.exists():
        shutil.rmtree(d)
    poses = orbit_poses(scene, n_frames, room, seed=seed, model=camera)
    write_frames(d, scene, np.array([PAINTS[p] for p in painted], float), cam, poses, room=room_bounds(room), depth=depth)
    stamp.write_text(json.dumps(spec), encoding="utf-8")
    return scene, painted, d, time.perf_counter() - t0


def run_caption_bench(
    n_objects: int = 20,
    n_frames: int = 60,
    n_scenes: int = 5,
    camera: str = "pinhole",
    width: int = 320,
    height: int = 240,
    depth: bool = True,
    work: str | Path | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    tmp = None
    if work is None:
        tmp = tempfile.TemporaryDirectory(prefix="sort3d_caption_bench_")
        work = tmp.name
    root = Path(work)
    per_scene = []
    agree = total = 0
    t_caption = 0.0
    t_views = 0.0
    cpu = 0.0
    try:
        for seed in range(n_scenes):
            scene, painted, d, t_render = render_bench_scene(root, seed, n_objects, n_frames, camera, width, height,
                                                              depth)
            fs = load_frames(d)
            t1 = time.perf_counter()
            c1 = time.process_time()
            _, rep = caption_scene(scene, fs)
            dt = time.perf_counter() - t1
            cpu += time.process_time() - c1
            hits = [bool(o["color_names"][:1] == [p]) for o, p in zip(rep["objects"], painted, strict=True)]
            agree += sum(hits)
            total += len(hits)
            t_caption += dt
            t_views += rep["timings_s"]["views_s"]
            misses = [
                {"id": o["id"], "painted": p, "got": o["color_names"], "note": o["note"]}
                for o, p, h in zip(rep["objects"], painted, hits, strict=True) if not h
            ]
            per_scene.append({"seed": seed, "agreement": round(sum(hits) / len(hits), 4), "caption_s": round(dt, 3),
                              "views_s": rep["timings_s"]["views_s"],
                              "render_s": round(t_render, 2), "misses": misses})
            if log:
                log(f"scene {seed}: {sum(hits)}/{len(hits)} colours right, {dt:.2f} s to caption "
                    f"({len(fs)} frames, rendered in {t_render:.1f} s)")
    finally:
        if tmp is not None:
            tmp.cleanup()
    return {
        "camera": camera,
        "image": [2 * height if camera == "equirectangular" else width, height],
        "depth": depth,
        "scenes": n_scenes,
        "objects_per_scene": n_objects,
        "frames_per_scene": n_frames,
        "color_agreement": round(agree / max(total, 1), 4),
        "objects": total,
        "caption_s_per_scene": round(t_caption / n_scenes, 3),
        "caption_cpu_s_per_scene": round(cpu / n_scenes, 3),
        "ms_cpu_per_object": round(1000 * cpu / max(total, 1), 2),
        "ms_per_object": round(1000 * t_caption / max(total, 1), 2),
        "ms_per_frame_visibility": round(1000 * t_views / (n_scenes * n_frames), 3),
        "ms_per_frame": round(1000 * t_caption / (n_scenes * n_frames), 3),
        "cores": os.cpu_count(),
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "python": platform.python_version(),
        "per_scene": per_scene,
    }
