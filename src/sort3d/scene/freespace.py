"""Free (traversable) space: read from a file when the dataset has it, otherwise estimated from the boxes.

Estimation (``estimate_free_space``; method in docs/freespace.md):
1. floor height: the lowest floor-box bottom; without a floor, the 5th percentile of the bottoms of the
   other objects;
2. room polygon: the union of the floor footprints (ignored when it covers less than 35 % of the
   objects' xy bounding box: a partial floor segment), tightened by the convex hull of the walls when
   that keeps at least half of it; without a (usable) floor the wall hull; without walls the objects'
   bounding box;
   the polygon is eroded by the robot radius (wall clearance) unless that would leave almost nothing;
3. grid: cell centres on a ``resolution`` grid inside the polygon (``shapely.contains_xy``);
4. occupancy: every object that stands in the robot's way blocks the cells within ``robot_radius`` of its
   oriented footprint (exact point-to-rectangle distance, vectorised per object window). Floors,
   ceilings, flat floor coverings (rug, carpet, mat...; any box lower than 0.2 m covering more than
   2 m²), boxes thinner than 3 cm, objects whose bottom
   is more than ``max_bottom`` above the floor, and wall boxes that are not thin (diagonal walls whose
   axis-aligned box spans the room) do not block;
5. points: the free cell centres at ``z = floor height + z_offset`` (default 0).

Cramped rooms where nothing is free relax the clearance step by step: half the radius, then no wall
erosion, then no dilation (cells outside every footprint); only then the result is empty.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import shapely

from .geometry import footprint_polygons, footprints, to_box_local_xy
from .labels import normalize
from .model import Scene, Slot

FLOOR_WORDS = frozenset({"floor", "floor surface", "ground"})
CEILING_WORDS = frozenset({"ceiling"})
WALL_WORDS = frozenset({"wall", "wall panel", "partition", "glass wall"})
FLAT_WORDS = frozenset(
    {
        "rug",
        "carpet",
        "mat",
        "doormat",
        "door mat",
        "floor mat",
        "bath mat",
        "yoga mat",
        "rug mat",
        "bathmat",
        "area rug",
        "exercise mat",
        "mat floor",
    }
)

MAX_CELLS = 2_000_000
MIN_FLOOR_SHARE = 0.35  # floor union below this share of the objects' xy extent is ignored


_SURFACE_CLASSES: Slot[dict[str, np.ndarray]] = Slot("floor / ceiling / wall / flat masks")
_FLOOR_AREA: Slot[Any] = Slot("room floor polygon")


def _classify(scene: Scene) -> dict[str, np.ndarray]:
    """Boolean masks: floor, ceiling, wall, flat (floor covering) rows."""

    def mk() -> dict[str, np.ndarray]:
        norm = [normalize(lb) for lb in scene.labels]
        nyu = [normalize(x) if x else "" for x in scene.nyu_labels] if scene.nyu_labels else [""] * scene.n

        def mask(words: frozenset[str]) -> np.ndarray:
            return np.array([a in words or b in words for a, b in zip(norm, nyu, strict=True)], dtype=bool).reshape(
                scene.n
            )

        flat = mask(FLAT_WORDS) | np.array([n.endswith((" rug", " mat", " carpet")) for n in norm], dtype=bool).reshape(
            scene.n
        )
        wall = mask(WALL_WORDS) | np.array([n.endswith(" wall") for n in norm], dtype=bool).reshape(scene.n)
        return {"floor": mask(FLOOR_WORDS), "ceiling": mask(CEILING_WORDS), "wall": wall, "flat": flat}

    return scene.cache.slot(_SURFACE_CLASSES, mk)


def floor_height(scene: Scene) -> float:
    """Height of the floor plane (see module doc)."""
    if scene.n == 0:
        return 0.0
    cls = _classify(scene)
    if cls["floor"].any():
        return float(scene.aabb_min[cls["floor"], 2].min())
    others = ~cls["ceiling"]
    bottoms = scene.aabb_min[others, 2] if others.any() else scene.aabb_min[:, 2]
    return float(np.percentile(bottoms, 5))


def room_polygon(scene: Scene) -> Any:
    """The room's floor area as a shapely geometry (see module doc); None for an empty scene."""

    def mk() -> Any:
        if scene.n == 0:
            return None
        cls = _classify(scene)
        polys = footprint_polygons(scene, "obb")
        keep = ~cls["ceiling"] if (~cls["ceiling"]).any() else np.ones(scene.n, dtype=bool)
        lo = scene.aabb_min[keep, :2].min(axis=0)
        hi = scene.aabb_max[keep, :2].max(axis=0)
        extent_area = float(np.prod(hi - lo))
        room = None
        if cls["floor"].any():
            room = shapely.union_all(polys[cls["floor"]])
            # a partial floor segment (a fraction of the scanned area) does not give the room
            if room.area <= 1e-6 or room.area < MIN_FLOOR_SHARE * extent_area:
                room = None
        walls = cls["wall"]
        if walls.sum() >= 2:
            pts = footprints(scene, "obb")[walls].reshape(-1, 2)
            hull = shapely.convex_hull(shapely.multipoints(pts))
            if hull.area > 0.5:
                if room is None:
                    room = hull
                else:
                    inter = shapely.intersection(room, hull)
                    if inter.area >= 0.5 * room.area:
                        room = inter
        if room is None:
            if hi[0] - lo[0] < 0.2 or hi[1] - lo[1] < 0.2:
                lo, hi = lo - 0.5, hi + 0.5
            room = shapely.box(lo[0], lo[1], hi[0], hi[1])
        return shapely.make_valid(room) if not room.is_valid else room

    return scene.cache.slot(_FLOOR_AREA, mk)


def obstacle_mask(scene: Scene, floor_z: float | None = None, max_bottom: float = 1.8) -> np.ndarray:
    """Rows that block the robot (see module doc)."""
    if scene.n == 0:
        return np.zeros(0, dtype=bool)
    fz = floor_height(scene) if floor_z is None else floor_z
    cls = _classify(scene)
    height = scene.aabb_max[:, 2] - scene.aabb_min[:, 2]
    xy = np.sort(scene.obb_size[:, :2], axis=1)
    thin_wall = cls["wall"] & (xy[:, 0] <= 0.35)
    block = ~(cls["floor"] | cls["ceiling"] | cls["flat"] | cls["wall"]) | thin_wall
    block &= height >= 0.03
    # a low box covering a large area is a floor covering (or a mislabelled floor), not an obstacle
    area = scene.obb_size[:, 0] * scene.obb_size[:, 1]
    block &= ~((height < 0.2) & (area > 2.0))
    block &= scene.aabb_min[:, 2] <= fz + max_bottom
    block &= scene.aabb_max[:, 2] > fz + 0.02
    return block


def _grid(room: Any, resolution: float) -> tuple[np.ndarray, np.ndarray, float]:
    x0, y0, x1, y1 = room.bounds
    res = resolution
    nx = max(1, int(np.ceil((x1 - x0) / res)))
    ny = max(1, int(np.ceil((y1 - y0) / res)))
    while nx * ny > MAX_CELLS:  # keep huge scenes bounded
        res *= 1.5
        nx = max(1, int(np.ceil((x1 - x0) / res)))
        ny = max(1, int(np.ceil((y1 - y0) / res)))
    xs = x0 + res * (np.arange(nx) + 0.5)
    ys = y0 + res * (np.arange(ny) + 0.5)
    return xs, ys, res


def estimate_free_space(
    scene: Scene,
    resolution: float = 0.1,
    robot_radius: float = 0.25,
    max_bottom: float = 1.8,
    z_offset: float = 0.0,
) -> np.ndarray:
    """Estimated traversable points (M, 3) of a scene from its boxes. Deterministic, vectorised."""
    if not (np.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution must be a positive number, got {resolution}")
    if not (np.isfinite(robot_radius) and robot_radius >= 0):
        raise ValueError(f"robot_radius must be >= 0, got {robot_radius}")
    room = room_polygon(scene)
    if room is None or room.is_empty:
        return np.zeros((0, 3))
    fz = floor_height(scene)
    xs, ys, res = _grid(room, resolution)
    gx, gy = np.meshgrid(xs, ys)  # (ny, nx)
    full = shapely.contains_xy(room, gx, gy)
    inside = full
    if robot_radius > 0:
        eroded = shapely.buffer(room, -robot_radius)
        if not eroded.is_empty and eroded.area >= 0.1 * room.area:
            inside = shapely.contains_xy(eroded, gx, gy)
            if not inside.any():
                inside = full
    rows = np.flatnonzero(obstacle_mask(scene, fz, max_bottom))
    # cramped rooms: relax the clearance step by step rather than return nothing
    attempts = [(inside, robot_radius), (inside, robot_radius / 2), (full, robot_radius / 2), (full, 0.0)]
    for cells, radius in attempts:
        free = cells & ~_blocked(scene, rows, xs, ys, res, radius)
        if free.any():
            break
    jy, jx = np.nonzero(free)
    pts = np.empty((len(jx), 3))
    pts[:, 0] = xs[jx]
    pts[:, 1] = ys[jy]
    pts[:, 2] = fz + z_offset
    return pts


def _blocked(scene: Scene, rows: np.ndarray, xs: np.ndarray, ys: np.ndarray, res: float, r: float) -> np.ndarray:
    """Cells within distance r of any of the rows' oriented footprints."""
    blocked = np.zeros((len(ys), len(xs)), dtype=bool)
    if len(rows) == 0:
        return blocked
    x0, y0 = xs[0] - res / 2, ys[0] - res / 2
    lo = scene.aabb_min[rows, :2] - r
    hi = scene.aabb_max[rows, :2] + r
    ix0 = np.clip(np.floor((lo[:, 0] - x0) / res).astype(int), 0, len(xs))
    ix1 = np.clip(np.ceil((hi[:, 0] - x0) / res).astype(int), 0, len(xs))
    iy0 = np.clip(np.floor((lo[:, 1] - y0) / res).astype(int), 0, len(ys))
    iy1 = np.clip(np.ceil((hi[:, 1] - y0) / res).astype(int), 0, len(ys))
    cen = scene.obb_center[rows, :2]
    half = scene.obb_size[rows, :2] / 2
    head = scene.obb_heading[rows]
    r2 = r * r
    for k in range(len(rows)):
        if ix1[k] <= ix0[k] or iy1[k] <= iy0[k]:
            continue
        lx, ly = to_box_local_xy(xs[ix0[k] : ix1[k]][None, :], ys[iy0[k] : iy1[k]][:, None], cen[k], head[k])
        u = np.maximum(np.abs(lx) - half[k, 0], 0.0)
        v = np.maximum(np.abs(ly) - half[k, 1], 0.0)
        hit = (u * u + v * v) <= r2 if r > 0 else (u <= 0) & (v <= 0)
        blocked[iy0[k] : iy1[k], ix0[k] : ix1[k]] |= hit
    return blocked


def attach_estimated_free_space(scene: Scene, resolution: float = 0.1, robot_radius: float = 0.25) -> Scene:
    """Estimate free space and store it on the scene (``free_space_source = "estimated"``)."""
    scene.free_space = estimate_free_space(scene, resolution=resolution, robot_radius=robot_radius)
    scene.free_space_source = "estimated"
    return scene


def read_free_space_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Points (M, 3) and per-point region ids (or None) from an IRef-VLA free-space PLY.

    Raises ValueError with a clear message when the file is not a PLY with x, y, z vertex properties.
    """
    from plyfile import PlyData

    from .limits import MAX_COORD_M, MAX_FREE_POINTS, check_regular_file

    problem = check_regular_file(path)
    if problem is not None:
        raise ValueError(f"{path}: {problem}")
    try:
        ply = PlyData.read(str(path))
    except Exception as e:  # plyfile raises several exception types for malformed files
        raise ValueError(f"{path}: not a readable PLY file ({type(e).__name__}: {e})") from None
    try:
        v = ply["vertex"]
    except KeyError:
        raise ValueError(f"{path}: PLY has no 'vertex' element") from None
    names = {p.name for p in v.properties}
    missing = [c for c in ("x", "y", "z") if c not in names]
    if missing:
        raise ValueError(f"{path}: PLY vertex element lacks propert{'y' if len(missing) == 1 else 'ies'} {missing}")
    data = v.data
    pts = np.stack([np.asarray(data[c], dtype=float) for c in ("x", "y", "z")], axis=1).reshape(-1, 3)
    if not np.isfinite(pts).all():
        bad = int(np.flatnonzero(~np.isfinite(pts).all(axis=1))[0])
        raise ValueError(f"{path}: vertex {bad} has a non-finite coordinate")
    if len(pts) > MAX_FREE_POINTS:
        raise ValueError(f"{path}: {len(pts)} free-space points, more than the {MAX_FREE_POINTS} accepted")
    far = (np.abs(pts) > MAX_COORD_M).any(axis=1)
    if far.any():
        raise ValueError(
            f"{path}: vertex {int(np.flatnonzero(far)[0])} is outside the accepted coordinate range ±{MAX_COORD_M:g} m"
        )
    reg = np.asarray(data["region_id"], dtype=np.int64) if "region_id" in names else None
    return pts, reg
