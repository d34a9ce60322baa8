"""Building-sized maps: load and query cost of 1,000 to 200,000 objects (``sort3d bench scale``).

A map is made by tiling a real-looking room (the demo studio: 48 objects with realistic labels, walls,
floor and free space) on a grid of rooms, each turned by a multiple of 90 degrees and mirrored by a
deterministic pattern so neighbouring rooms differ; at most ``ROOMS_PER_FLOOR`` rooms share a floor,
further floors are stacked ``FLOOR_HEIGHT`` apart (a building). The map is written as a scene JSON file
and then

- **load**: ``load_scene`` of that file (parse + validation + scene arrays);
- **first query**: each typical query right after loading (every derived value — box geometry,
  spatial indexes, the free-space graph — is built by whichever query needs it first);
- **warm query**: the median of ``repeats`` further calls of the same query on the same scene (the
  tool-result cache is cleared first, so this measures the tools, not the cache);
- **peak memory**: the peak resident set of the process that built, loaded and queried one map (each
  size runs in its own fresh process, so the sizes do not share a peak).

Process start-up costs (imports) are paid on a tiny scene before the clock starts. Not a test.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import resource
import statistics
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..scene.io import load_demo_scene, load_scene, scene_to_dict
from ..scene.model import Scene

ROOM_PITCH = 6.6  # metres between room centres (the demo room is 6.2 x 5.2 m with its walls)
ROOMS_PER_FLOOR = 256  # 16 x 16 rooms
FLOOR_HEIGHT = 3.0

# (name, utterance): the typical requests of a robot on a large map
QUERIES: tuple[tuple[str, str], ...] = (
    ("closest", "the chair closest to the table"),
    ("ordinal", "the second chair from the left"),
    ("between", "the coffee table between the sofa and the tv"),
    ("on", "the lamp on the nightstand"),
    ("navigation", "go to the table next to the bookshelf"),
)
SIZES = (1_000, 5_000, 20_000, 200_000)


def _turn(xy: np.ndarray, k: int, mirror: bool) -> np.ndarray:
    """Room-local xy (origin at the room centre) mirrored in x (optional), then turned by k * 90 deg."""
    p = np.array(xy, dtype=float)
    if mirror:
        p[..., 0] = -p[..., 0]
    for _ in range(k % 4):
        p = np.stack([-p[..., 1], p[..., 0]], axis=-1)
    return p


def tiled_map_document(n_objects: int, tile: Scene | None = None) -> dict[str, Any]:
    """The scene document (``scene_to_dict`` format) of a map of exactly ``n_objects`` objects."""
    if n_objects < 1:
        raise ValueError(f"n_objects must be at least 1, got {n_objects}")
    room = tile if tile is not None else load_demo_scene()
    doc = scene_to_dict(room)
    objs = doc["objects"]
    lo, hi = room.extent()
    mid = (lo[:2] + hi[:2]) / 2.0
    fs = np.asarray(room.free_space if room.free_space is not None else np.zeros((0, 3)), float)
    n_rooms = math.ceil(n_objects / len(objs))
    side = math.ceil(math.sqrt(min(n_rooms, ROOMS_PER_FLOOR)))
    out_objs: list[dict[str, Any]] = []
    out_free: list[np.ndarray] = []
    next_id = 0
    for r in range(n_rooms):
        floor, cell = divmod(r, ROOMS_PER_FLOOR)
        gy, gx = divmod(cell, side)
        k, mirror = (r * 7 + floor) % 4, bool((r // 3) % 2)
        offset = np.array([gx * ROOM_PITCH, gy * ROOM_PITCH])
        dz = floor * FLOOR_HEIGHT
        for o in objs:
            if len(out_objs) == n_objects:
                break
            new = {key: v for key, v in o.items() if key not in ("aabb_min", "aabb_max", "center", "size", "obb")}
            new["id"] = next_id
            next_id += 1
            if "obb" in o:
                c = np.asarray(o["obb"]["center"], float)
                heading = float(o["obb"]["heading"])
                heading = (math.pi - heading if mirror else heading) + k * math.pi / 2
                xy = _turn(c[:2] - mid, k, mirror) + offset
                new["obb"] = {"center": [round(float(xy[0]), 4), round(float(xy[1]), 4), round(float(c[2] + dz), 4)],
                              "size": list(o["obb"]["size"]),
                              "heading": round(math.atan2(math.sin(heading), math.cos(heading)), 6)}
            else:
                lo_, hi_ = np.asarray(o["aabb_min"], float), np.asarray(o["aabb_max"], float)
                c, size = (lo_ + hi_) / 2.0, hi_ - lo_
                if k % 2 == 1:  # an axis-aligned box turned by 90 deg: swap its extents
                    size[[0, 1]] = size[[1, 0]]
                xy = _turn(c[:2] - mid, k, mirror) + offset
                new["center"] = [round(float(xy[0]), 4), round(float(xy[1]), 4), round(float(c[2] + dz), 4)]
                new["size"] = [round(float(v), 4) for v in size]
            if o.get("front") is not None:
                f = _turn(np.asarray(o["front"], float)[:2], k, mirror)
                new["front"] = [round(float(f[0]), 6), round(float(f[1]), 6)]
            out_objs.append(new)
        if len(fs):
            p = fs.copy()
            p[:, :2] = _turn(fs[:, :2] - mid, k, mirror) + offset
            p[:, 2] += dz
            out_free.append(p)
    doc = {k: v for k, v in doc.items() if k not in ("objects", "free_space", "regions")}
    doc["scene_id"] = f"tiled_{n_objects}"
    doc["objects"] = out_objs
    if out_free:
        doc["free_space"] = np.round(np.concatenate(out_free), 4).tolist()
    return doc


@dataclass
class SizeResult:
    n_objects: int
    rooms: int
    floors: int
    free_points: int
    build_s: float
    load_s: float
    first_ms: dict[str, float] = field(default_factory=dict)
    warm_ms: dict[str, float] = field(default_factory=dict)
    answers: dict[str, Any] = field(default_factory=dict)
    peak_rss_mb: float = 0.0


def _answer(res: dict[str, Any]) -> Any:
    if res.get("steps"):
        return [[s["command"], s["ids"], s["status"]] for s in res["steps"]]
    return res.get("target_id")


def _peak_rss_mb() -> float:
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss / (1024.0 * 1024.0) if sys.platform == "darwin" else rss / 1024.0


def _warm_up() -> None:
    """Pay the import and first-call costs of every code path on a tiny scene."""
    from ..engine import ground

    scene = load_demo_scene()
    for _, q in QUERIES:
        ground(scene, q)


def measure_size(n_objects: int, repeats: int = 3, queries: tuple[tuple[str, str], ...] = QUERIES) -> SizeResult:
    """Build, load and query one map in this process (see the module doc)."""
    from ..engine import ground
    from ..program.interpreter import DEFAULT_CACHE

    _warm_up()
    t0 = time.perf_counter()
    doc = tiled_map_document(n_objects)
    with tempfile.TemporaryDirectory(prefix="sort3d-scale-") as tmp:
        path = Path(tmp) / f"tiled_{n_objects}.json"
        path.write_text(json.dumps(doc))
        build_s = time.perf_counter() - t0
        n_rooms = math.ceil(n_objects / load_demo_scene().n)
        del doc
        t1 = time.perf_counter()
        scene = load_scene(path)
        load_s = time.perf_counter() - t1
    out = SizeResult(n_objects=scene.n, rooms=n_rooms, floors=math.ceil(n_rooms / ROOMS_PER_FLOOR),
                     free_points=0 if scene.free_space is None else len(scene.free_space),
                     build_s=round(build_s, 3), load_s=round(load_s, 3))
    for name, q in queries:
        t = time.perf_counter()
        res = ground(scene, q).to_dict()
        out.first_ms[name] = round((time.perf_counter() - t) * 1000.0, 1)
        out.answers[name] = _answer(res)
    for name, q in queries:
        times = []
        for _ in range(repeats):
            DEFAULT_CACHE.clear()
            t = time.perf_counter()
            ground(scene, q)
            times.append((time.perf_counter() - t) * 1000.0)
        out.warm_ms[name] = round(statistics.median(times), 1) if times else float("nan")
    out.peak_rss_mb = round(_peak_rss_mb(), 1)
    return out


def _child(n_objects: int, repeats: int, conn: Any) -> None:
    try:
        conn.send(("ok", asdict(measure_size(n_objects, repeats))))
    except BaseException as e:  # report, do not hang the parent
        conn.send(("error", f"{type(e).__name__}: {e}"))
    finally:
        conn.close()


def run_scale(sizes: tuple[int, ...] = SIZES, repeats: int = 3, progress: Any = None) -> list[dict[str, Any]]:
    """Measure every size in its own fresh process; a failed size is reported with its error."""
    ctx = mp.get_context("spawn")
    results: list[dict[str, Any]] = []
    for n in sizes:
        if progress is not None:
            progress(f"{n:,} objects ...")
        parent, child = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_child, args=(int(n), int(repeats), child))
        proc.start()
        child.close()
        try:
            status, payload = parent.recv()
        except EOFError:
            status, payload = "error", f"the measuring process died (exit code {proc.exitcode})"
        proc.join()
        results.append(payload if status == "ok" else {"n_objects": n, "error": payload})
    return results


def markdown_table(results: list[dict[str, Any]]) -> str:
    """The results as a markdown table: one row per size, first / warm ms per query."""
    names = [n for n, _ in QUERIES]
    head = ["objects", "rooms / floors", "free pts", "load s"] + [f"{n} first / warm ms" for n in names] + ["peak RSS MB"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in results:
        if "error" in r:
            lines.append(f"| {r['n_objects']:,} | error: {r['error']} |" + " |" * (len(head) - 2))
            continue
        cells = [f"{r['n_objects']:,}", f"{r['rooms']} / {r['floors']}", f"{r['free_points']:,}", f"{r['load_s']:.2f}"]
        cells += [f"{r['first_ms'].get(n, float('nan')):.1f} / {r['warm_ms'].get(n, float('nan')):.1f}" for n in names]
        cells.append(f"{r['peak_rss_mb']:.0f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
