"""Toolbox speed benchmark: median / p95 milliseconds per call of every registered tool on a
synthetic scene (default 1,000 objects). Not a test; run it with ``sort3d bench speed``."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..scene.model import Scene, make_scene
from ..toolbox.registry import ToolError, all_tools, call_tool

_LABELS = [
    "chair", "table", "sofa", "bed", "lamp", "cabinet", "shelf", "desk", "monitor", "pillow", "book",
    "box", "trash can", "plant", "picture", "window", "door", "toilet", "sink", "television", "bag",
    "bottle", "cup", "keyboard", "stool", "dresser", "nightstand", "whiteboard", "radiator", "bench",
]


def synthetic_scene(n_objects: int = 1000, seed: int = 0) -> Scene:
    """A deterministic random scene: a 30 x 30 m floor with walls, n objects of 30 labels (some on top of
    others, some rotated, some with a front), and a free-space grid."""
    if n_objects < 10:
        raise ValueError(f"n_objects must be at least 10, got {n_objects}")
    rng = np.random.default_rng(seed)
    side = 30.0
    objs: list[dict[str, Any]] = [
        {"id": 0, "label": "floor", "center": [side / 2, side / 2, -0.05], "size": [side, side, 0.1]},
        {"id": 1, "label": "wall", "center": [side / 2, 0.0, 1.5], "size": [side, 0.2, 3.0]},
        {"id": 2, "label": "wall", "center": [side / 2, side, 1.5], "size": [side, 0.2, 3.0]},
        {"id": 3, "label": "wall", "center": [0.0, side / 2, 1.5], "size": [0.2, side, 3.0]},
        {"id": 4, "label": "wall", "center": [side, side / 2, 1.5], "size": [0.2, side, 3.0]},
    ]
    for i in range(5, n_objects):
        size = rng.uniform(0.1, 1.5, 3)
        xy = rng.uniform(1.0, side - 1.0, 2)
        z = size[2] / 2 if rng.random() < 0.7 else rng.uniform(0.5, 2.0)
        o: dict[str, Any] = {"id": i, "label": _LABELS[i % len(_LABELS)], "center": [xy[0], xy[1], z],
                             "size": size.tolist()}
        if rng.random() < 0.5:
            o["heading"] = float(rng.uniform(-np.pi, np.pi))
        if rng.random() < 0.3:
            a = rng.uniform(-np.pi, np.pi)
            o["front"] = [float(np.cos(a)), float(np.sin(a))]
        objs.append(o)
    g = np.arange(0.5, side, 0.5)
    gx, gy = np.meshgrid(g, g)
    free = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.4)], 1)
    return make_scene("synthetic", objs, free_space=free)


def _args_for(spec, scene: Scene) -> dict[str, Any] | None:
    """Typical arguments for a tool: a 33-object target class and a single anchor id."""
    table = int(scene.ids[scene.labels.index("table")])
    bed = int(scene.ids[scene.labels.index("bed")])
    known: dict[str, Any] = {
        "target": "chair", "anchor": [table], "anchor_a": [table], "anchor_b": [bed], "remove": "chair",
        "other": "chair", "metric": "volume", "order": "closest", "attributes": ["big"], "relation": "isolated",
        "facing": None, "standing_at": None, "frame": "auto", "max_distance": None,
    }
    fields = spec.args_model.model_fields
    args = {}
    for fname, f in fields.items():
        if fname in known:
            if known[fname] is not None or not f.is_required():
                args[fname] = known[fname]
        elif f.is_required():
            return None
    if spec.name == "exclude":
        args["remove"] = [int(scene.ids[scene.labels.index("chair")])]
    return args


def run_speed_bench(n_objects: int = 1000, repeats: int = 20) -> dict:
    """Time every registered tool; returns {tool: {"median_ms", "p95_ms"}} (plus "error" when a tool
    cannot be called with typical arguments)."""
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    scene = synthetic_scene(n_objects)
    out: dict[str, dict[str, Any]] = {}
    for name, spec in sorted(all_tools().items()):
        args = _args_for(spec, scene)
        if args is None:
            out[name] = {"median_ms": None, "p95_ms": None, "error": "needs arguments the bench cannot supply"}
            continue
        try:
            call_tool(scene, name, args)  # warm-up: builds the scene's cached polygons / corners
        except ToolError as e:
            out[name] = {"median_ms": None, "p95_ms": None, "error": str(e)}
            continue
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            call_tool(scene, name, args)
            times.append((time.perf_counter() - t0) * 1000.0)
        out[name] = {"median_ms": round(float(np.median(times)), 3),
                     "p95_ms": round(float(np.percentile(times, 95)), 3)}
    return out


def format_table(res: dict) -> str:
    lines = [f"{'tool':34s} {'median ms':>10s} {'p95 ms':>10s}"]
    for k, v in res.items():
        if v.get("median_ms") is None:
            lines.append(f"{k:34s} {'-':>10s} {'-':>10s}  {v.get('error', '')}")
        else:
            lines.append(f"{k:34s} {v['median_ms']:10.3f} {v['p95_ms']:10.3f}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(format_table(run_speed_bench()))
