"""The one geometry implementation: box corners, footprints, box distances, overlaps, frames.

Everything here is vectorised over objects. Relations in ``sort3d.toolbox`` compose these
functions; nothing else re-derives geometry.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
import shapely
from numpy.typing import ArrayLike

from .model import Region, Scene, Slot

T = TypeVar("T")

# corner signs in the IRef-VLA order: 0..3 top face (-,+), (+,+), (+,-), (-,-); 4..7 bottom face
_CORNER_SIGNS = np.array(
    [
        [-1, 1, 1],
        [1, 1, 1],
        [1, -1, 1],
        [-1, -1, 1],
        [-1, 1, -1],
        [1, 1, -1],
        [1, -1, -1],
        [-1, -1, -1],
    ],
    dtype=float,
)


def rot2(theta: np.ndarray | float) -> np.ndarray:
    """2-D rotation matrices, shape (..., 2, 2), counter-clockwise by theta."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def safe_div(num: np.ndarray | float, den: np.ndarray | float, default: float = 0.0,
             eps: float = 0.0) -> np.ndarray:
    """``num / den`` where ``den > eps``, ``default`` elsewhere (no warnings, no inf / nan from 0 / 0)."""
    num = np.asarray(num, dtype=float)
    den = np.asarray(den, dtype=float)
    ok = den > eps
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return np.where(ok, num / np.where(ok, den, 1.0), default)


def to_box_local(xy: np.ndarray, center: np.ndarray, heading: np.ndarray | float) -> np.ndarray:
    """World xy -> the xy frame of yaw-rotated boxes (origin at the centre, +x along the heading).

    Broadcasts: ``xy`` (..., 2), ``center`` (..., 2 or 3), ``heading`` (...) — e.g. points (M, 1, 2)
    against boxes (K, 2) / (K,) gives (M, K, 2).
    """
    p, cen = np.asarray(xy, float), np.asarray(center, float)
    lx, ly = to_box_local_xy(p[..., 0], p[..., 1], cen[..., :2], heading)
    return np.stack([lx, ly], axis=-1)


def to_box_local_xy(x: np.ndarray, y: np.ndarray, center: np.ndarray, heading: np.ndarray | float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`to_box_local` on separate x and y arrays (they broadcast: a grid's (1, nx) columns and
    (ny, 1) rows need no (ny, nx, 2) stack); returns the local x and y."""
    cen = np.asarray(center, float)
    dx, dy = np.asarray(x, float) - cen[..., 0], np.asarray(y, float) - cen[..., 1]
    h = np.asarray(heading, float)
    c, s = np.cos(h), np.sin(h)
    return c * dx + s * dy, -s * dx + c * dy


def to_world(local: np.ndarray, center: np.ndarray, heading: np.ndarray | float) -> np.ndarray:
    """Box-local xy -> world xy (the inverse of :func:`to_box_local`, same broadcasting)."""
    lp = np.asarray(local, float)
    h = np.asarray(heading, float)
    c, s = np.cos(h), np.sin(h)
    rotated = np.stack([c * lp[..., 0] - s * lp[..., 1], s * lp[..., 0] + c * lp[..., 1]], axis=-1)
    return rotated + np.asarray(center, float)[..., :2]


def rect_gap(local: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Distance from box-local xy points to a centred rectangle of half extents ``half`` (0 inside)."""
    excess = np.maximum(np.abs(np.asarray(local, float)) - np.asarray(half, float), 0.0)
    return np.hypot(excess[..., 0], excess[..., 1])


def obb_corners(center: np.ndarray, size: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Corners of yaw-rotated boxes: (N, 8, 3)."""
    center = np.asarray(center, float).reshape(-1, 3)
    size = np.asarray(size, float).reshape(-1, 3)
    heading = np.asarray(heading, float).reshape(-1)
    local = _CORNER_SIGNS[None, :, :] * size[:, None, :] / 2.0  # (N,8,3)
    out = np.empty_like(local)
    out[:, :, :2] = to_world(local[:, :, :2], center[:, None, :2], heading[:, None])
    out[:, :, 2] = local[:, :, 2] + center[:, None, 2]
    return out


def scene_corners(scene: Scene) -> np.ndarray:
    return scene.cache.corners


def _per_box(box: str, obb: Callable[[], T], aabb: Callable[[], T]) -> T:
    """The value for a box kind ('obb' or 'aabb'); ValueError naming any other kind."""
    if box == "obb":
        return obb()
    if box == "aabb":
        return aabb()
    raise ValueError(f"unknown box kind {box!r}")


def footprints(scene: Scene, box: str = "obb") -> np.ndarray:
    """Footprint quadrilaterals (N, 4, 2), counter-clockwise. ``box`` is 'obb' or 'aabb'."""
    return _per_box(box, lambda: scene.cache.footprint_obb, lambda: scene.cache.footprint_aabb)


def footprint_rects(scene: Scene, box: str = "obb") -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) lower and upper corners of the bounding rectangle of each footprint."""
    return _per_box(box, lambda: scene.cache.rect_obb, lambda: (scene.aabb_min[:, :2], scene.aabb_max[:, :2]))


def footprint_polygons(scene: Scene, box: str = "obb") -> np.ndarray:
    """Shapely polygons of the footprints (object array of length N)."""
    return _per_box(box, lambda: scene.cache.polygons_obb, lambda: scene.cache.polygons_aabb)


def footprint_areas(scene: Scene, box: str = "obb") -> np.ndarray:
    if box == "obb":
        return scene.obb_size[:, 0] * scene.obb_size[:, 1]
    s = scene.aabb_size
    return s[:, 0] * s[:, 1]


def iom(inter: np.ndarray, area_a: np.ndarray, area_b: np.ndarray) -> np.ndarray:
    """Intersection over the minimum area (0 where the smaller area is 0)."""
    return safe_div(inter, np.minimum(area_a, area_b))


def aabb_distance(amin: np.ndarray, amax: np.ndarray, bmin: np.ndarray, bmax: np.ndarray) -> np.ndarray:
    """Euclidean gap between axis-aligned boxes (0 when they touch or overlap). Broadcasts over leading dims.

    Works in any dimension (use the xy slices for footprint distance).
    """
    gap = np.maximum(0.0, np.maximum(bmin - amax, amin - bmax))
    return np.sqrt((gap**2).sum(axis=-1))


def pairwise_aabb_distance(scene: Scene, rows_a: ArrayLike, rows_b: ArrayLike, dims: slice = slice(0, 3)) -> np.ndarray:
    """(len(a), len(b)) box-surface distances between AABBs, over the chosen dims (xyz by default)."""
    a, b = _outer(rows_a, rows_b)
    return aabb_distance_pairs(scene, a, b, dims)


# "pairs" kernels: row index arrays ``ia`` / ``ib`` that broadcast against each other — (A, 1) and
# (1, B) give the (A, B) matrix of the ``pairwise_*`` functions, two (P,) arrays give P chosen pairs with
# bit-identical values (the pruned relations rely on that).
def _outer(rows_a: ArrayLike, rows_b: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    return _rows(rows_a)[:, None], _rows(rows_b)[None, :]


def aabb_distance_pairs(scene: Scene, ia: np.ndarray, ib: np.ndarray, dims: slice = slice(0, 3)) -> np.ndarray:
    lo, hi = scene.aabb_min[:, dims], scene.aabb_max[:, dims]
    return aabb_distance(lo[ia], hi[ia], lo[ib], hi[ib])


def footprint_distance(scene: Scene, i: int, js: np.ndarray, box: str = "obb") -> np.ndarray:
    """2-D distance between footprint polygons (0 when overlapping)."""
    polys = footprint_polygons(scene, box)
    js = np.asarray(js, dtype=np.int64)
    if len(js) == 0:
        return np.zeros(0)
    return np.asarray(shapely.distance(polys[i], polys[js]), dtype=float)


def interval_overlap(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """Length of the overlap of intervals [a0, a1] and [b0, b1] (0 when disjoint)."""
    return np.clip(np.minimum(a1, b1) - np.maximum(a0, b0), 0.0, None)


def unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return safe_div(v, np.linalg.norm(v, axis=-1, keepdims=True), eps=1e-12)


# =====================================================================================================
# Relation geometry (toolbox): box kinds, surface distances, vertical gaps, overlaps, hulls, corners,
# size metrics. All functions take row indices into the scene arrays and are vectorised.
# =====================================================================================================

# Tolerance for threshold comparisons: a value must clear a threshold by EPS, so results do not flip
# under rounding noise (rigid motions of the scene, float32 inputs).
EPS = 1e-9


def measured_box(scene: Scene) -> str:
    """The box that tightly bounds the object's points (``scene.conventions.box``, see
    :mod:`sort3d.scene.conventions`)."""
    return scene.conv.box


def z_bounds(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """(zmin, zmax) per object. For yaw-only boxes the AABB and OBB share their z extent."""
    return scene.aabb_min[:, 2], scene.aabb_max[:, 2]


def _rows(r: ArrayLike) -> np.ndarray:
    return np.asarray(r, dtype=np.int64).reshape(-1)


def z_gap(scene: Scene, lower_rows: ArrayLike, upper_rows: ArrayLike) -> np.ndarray:
    """(len(lower), len(upper)) vertical gap: zmin(upper) - zmax(lower); negative = interpenetration."""
    lo, hi = z_bounds(scene)
    a, b = _outer(lower_rows, upper_rows)
    return lo[b] - hi[a]


def pairwise_intersection_areas(scene: Scene, rows_a: ArrayLike, rows_b: ArrayLike, box: str = "aabb") -> np.ndarray:
    """(len(a), len(b)) footprint intersection areas."""
    a, b = _outer(rows_a, rows_b)
    return intersection_area_pairs(scene, a, b, box)


def _no_pairs(ia: np.ndarray, ib: np.ndarray) -> np.ndarray | None:
    """Zeros of the broadcast shape when there are no pairs, else None."""
    return np.zeros(np.broadcast_shapes(ia.shape, ib.shape)) if ia.size == 0 or ib.size == 0 else None


def intersection_area_pairs(scene: Scene, ia: np.ndarray, ib: np.ndarray, box: str = "aabb") -> np.ndarray:
    if (empty := _no_pairs(ia, ib)) is not None:
        return empty
    if box == "aabb":
        lo, hi = scene.aabb_min[:, :2], scene.aabb_max[:, :2]
        w = interval_overlap(lo[ia, 0], hi[ia, 0], lo[ib, 0], hi[ib, 0])
        h = interval_overlap(lo[ia, 1], hi[ia, 1], lo[ib, 1], hi[ib, 1])
        return w * h
    # shapely only where the footprints' bounding rectangles meet: elsewhere the area is exactly 0
    lo, hi = footprint_rects(scene, box)
    ia, ib = np.broadcast_arrays(ia, ib)
    meet = ((np.minimum(hi[ia], hi[ib]) - np.maximum(lo[ia], lo[ib])) >= 0).all(-1)
    out = np.zeros(ia.shape)
    if meet.any():
        polys = footprint_polygons(scene, box)
        out[meet] = np.asarray(shapely.area(shapely.intersection(polys[ia[meet]], polys[ib[meet]])), dtype=float)
    return np.nan_to_num(out, nan=0.0)


def pairwise_footprint_distance(scene: Scene, rows_a: ArrayLike, rows_b: ArrayLike, box: str = "aabb") -> np.ndarray:
    """(len(a), len(b)) 2-D gap between footprints (0 when they overlap)."""
    a, b = _outer(rows_a, rows_b)
    return footprint_distance_pairs(scene, a, b, box)


def footprint_distance_pairs(scene: Scene, ia: np.ndarray, ib: np.ndarray, box: str = "aabb") -> np.ndarray:
    if (empty := _no_pairs(ia, ib)) is not None:
        return empty
    if box == "aabb":
        return aabb_distance_pairs(scene, ia, ib, dims=slice(0, 2))
    polys = footprint_polygons(scene, box)
    out = np.asarray(shapely.distance(polys[ia], polys[ib]), dtype=float)
    return np.nan_to_num(out, nan=0.0)


def pairwise_box_distance(scene: Scene, rows_a: ArrayLike, rows_b: ArrayLike, box: str = "tight") -> np.ndarray:
    """(len(a), len(b)) 3-D distance between box surfaces (0 when the boxes touch or overlap).

    Boxes are yaw-only prisms, so the distance splits exactly into the footprint gap and the z gap:
    ``sqrt(d_xy^2 + d_z^2)``. ``box``: 'aabb', 'obb', or 'tight' = the larger of the two (the object's
    points lie in both boxes, so both are lower bounds of the point-to-point distance).
    """
    a, b = _outer(rows_a, rows_b)
    return box_distance_pairs(scene, a, b, box)


def box_distance_pairs(scene: Scene, ia: np.ndarray, ib: np.ndarray, box: str = "tight") -> np.ndarray:
    if box == "tight":
        d = box_distance_pairs(scene, ia, ib, "aabb")
        if ia.size and ib.size and (scene.has_obb[ia].any() or scene.has_obb[ib].any()):
            d = np.maximum(d, box_distance_pairs(scene, ia, ib, "obb"))
        return d
    if box == "aabb":
        return aabb_distance_pairs(scene, ia, ib)
    dxy = footprint_distance_pairs(scene, ia, ib, box)
    lo, hi = z_bounds(scene)
    dz = np.maximum(0.0, np.maximum(lo[ib] - hi[ia], lo[ia] - hi[ib]))
    return np.sqrt(dxy**2 + dz**2)


def pairwise_center_distance(scene: Scene, rows_a: ArrayLike, rows_b: ArrayLike, dims: int = 3) -> np.ndarray:
    """(len(a), len(b)) distance between box centres over the first ``dims`` axes (3 = xyz, 2 = xy)."""
    a, b = _outer(rows_a, rows_b)
    return center_distance_pairs(scene, a, b, dims)


def center_distance_pairs(scene: Scene, ia: np.ndarray, ib: np.ndarray, dims: int = 3) -> np.ndarray:
    c = scene.centers[:, :dims]
    return np.sqrt(((c[ia] - c[ib]) ** 2).sum(-1))


def nearest_anchor(dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Given (n_anchors, n_targets) distances: per target the minimum and the index of the anchor."""
    k = np.argmin(dist, axis=0)
    return dist[k, np.arange(dist.shape[1])], k


def footprint_area_of(scene: Scene, rows: ArrayLike, box: str) -> np.ndarray:
    return footprint_areas(scene, box)[_rows(rows)]


def overlap_ratios(scene: Scene, rows_t: ArrayLike, rows_a: ArrayLike, box: str = "aabb") -> dict[str, np.ndarray]:
    """Footprint overlap of targets with anchors, each (len(a), len(t)).

    ``inter`` (m^2), ``r_t`` = inter / area(target), ``r_a`` = inter / area(anchor), ``iom`` = inter /
    min(areas). A zero-area footprint counts as covered when it lies inside the other footprint.
    """
    a, t = _outer(rows_a, rows_t)
    return overlap_ratio_pairs(scene, t, a, box)


def overlap_ratio_pairs(scene: Scene, it: np.ndarray, ia: np.ndarray, box: str = "aabb") -> dict[str, np.ndarray]:
    inter = intersection_area_pairs(scene, ia, it, box)
    areas = footprint_areas(scene, box)
    at, aa = areas[it], areas[ia]
    r_t = safe_div(inter, at, eps=1e-12)
    r_a = safe_div(inter, aa, eps=1e-12)
    # degenerate footprints: covered when the centre lies inside the other footprint
    if (at <= 1e-12).any() or (aa <= 1e-12).any():
        inside_ta = center_in_pairs(scene, it, ia, box)  # target centre in anchor footprint
        inside_at = center_in_pairs(scene, ia, it, box)  # anchor centre in target footprint
        r_t = np.where(np.broadcast_to(at <= 1e-12, r_t.shape), inside_ta.astype(float), r_t)
        r_a = np.where(np.broadcast_to(aa <= 1e-12, r_a.shape), inside_at.astype(float), r_a)
    iom_ = np.maximum(r_t, r_a)
    return {"inter": inter, "r_t": r_t, "r_a": r_a, "iom": iom_}


def center_in_footprints(scene: Scene, rows_p: ArrayLike, rows_box: ArrayLike, box: str = "aabb", tol: float = 1e-9) -> np.ndarray:
    """(len(box), len(p)) whether each object p's xy centre lies in each box footprint (closed)."""
    bx, p = _outer(rows_box, rows_p)
    return center_in_pairs(scene, p, bx, box, tol)


def center_in_pairs(scene: Scene, ip: np.ndarray, ibox: np.ndarray, box: str = "aabb", tol: float = 1e-9
                    ) -> np.ndarray:
    if box == "aabb":
        c = scene.aabb_center[ip, :2]
        lo, hi = scene.aabb_min[ibox, :2], scene.aabb_max[ibox, :2]
        return np.asarray(((c >= lo - tol) & (c <= hi + tol)).all(-1))
    local = to_box_local(scene.centers[ip, :2], scene.obb_center[ibox, :2], scene.obb_heading[ibox])
    half = scene.obb_size[ibox, :2] / 2.0
    return (np.abs(local) <= half + tol).all(-1)


def z_overlap_fraction(scene: Scene, rows_t: ArrayLike, rows_a: ArrayLike) -> np.ndarray:
    """(len(a), len(t)) length of the z overlap divided by the target's height (1 for flat targets inside)."""
    lo, hi = z_bounds(scene)
    t, a = _rows(rows_t), _rows(rows_a)
    ov = interval_overlap(lo[t][None], hi[t][None], lo[a][:, None], hi[a][:, None])
    h = (hi - lo)[t][None]
    inside = (lo[t][None] >= lo[a][:, None]) & (hi[t][None] <= hi[a][:, None])
    return np.where(h > 1e-9, safe_div(ov, h, eps=1e-9), inside.astype(float))


# ------------------------------------------------------------------------------ betweenness
def hull_of_footprints(scene: Scene, rows: ArrayLike, box: str = "obb") -> Any:
    """Convex hull (shapely geometry) of the footprints of ``rows``."""
    fp = footprints(scene, box)[_rows(rows)].reshape(-1, 2)
    return shapely.convex_hull(shapely.multipoints(fp))


def pair_hulls(scene: Scene, pairs: np.ndarray, box: str = "obb") -> np.ndarray:
    """(P,) convex hulls of the footprints of each row pair: :func:`hull_of_footprints` of every pair at once."""
    fp = footprints(scene, box)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    return np.asarray(shapely.convex_hull(shapely.multipoints(np.concatenate([fp[pairs[:, 0]], fp[pairs[:, 1]]], axis=1))))


def hull_occupancy_pairs(scene: Scene, hulls: np.ndarray, rows_t: ArrayLike, box: str = "obb") -> np.ndarray:
    """(P, T) :func:`hull_occupancy` of the targets in each of ``hulls`` (one vectorised GEOS call)."""
    t = _rows(rows_t)
    hulls = np.asarray(hulls, dtype=object)
    out = np.zeros((len(hulls), len(t)))
    if len(t) == 0 or len(hulls) == 0:
        return out
    area = footprint_areas(scene, box)[t]
    b = np.asarray(shapely.bounds(hulls), dtype=float)  # NaN for empty hulls: meets nothing
    lo, hi = (r[t] for r in footprint_rects(scene, box))
    meet = ((lo[None, :, 0] <= b[:, None, 2]) & (hi[None, :, 0] >= b[:, None, 0])
            & (lo[None, :, 1] <= b[:, None, 3]) & (hi[None, :, 1] >= b[:, None, 1]))
    hp, ht = np.nonzero(meet)
    inter = np.zeros((len(hulls), len(t)))
    if len(hp):
        polys = footprint_polygons(scene, box)[t]
        inter[hp, ht] = np.asarray(shapely.area(shapely.intersection(polys[ht], hulls[hp])), dtype=float)
        inter = np.nan_to_num(inter)
    out = safe_div(inter, area[None, :], eps=1e-12)
    small = area <= 1e-12
    if small.any():
        pts = shapely.points(scene.centers[t[small], :2])
        cov = np.asarray(shapely.covers(hulls[:, None], pts[None, :]), dtype=float)
        empty = np.asarray(shapely.is_empty(hulls), dtype=bool)
        out[:, small] = np.where(empty[:, None], out[:, small], cov)
    return np.clip(out, 0.0, 1.0)


def hull_occupancy(scene: Scene, hull: Any, rows_t: ArrayLike, box: str = "obb") -> np.ndarray:
    """Fraction of each target footprint inside ``hull`` (centre-in-hull for zero-area footprints)."""
    t = _rows(rows_t)
    if len(t) == 0:
        return np.zeros(0)
    area = footprint_areas(scene, box)[t]
    inter = np.zeros(len(t))
    if not hull.is_empty:
        # shapely only for footprints whose bounding rectangle meets the hull's: elsewhere 0
        x0, y0, x1, y1 = hull.bounds
        lo, hi = (r[t] for r in footprint_rects(scene, box))
        meet = (lo[:, 0] <= x1) & (hi[:, 0] >= x0) & (lo[:, 1] <= y1) & (hi[:, 1] >= y0)
        if meet.any():
            polys = footprint_polygons(scene, box)[t[meet]]
            inter[meet] = np.asarray(shapely.area(shapely.intersection(polys, hull)), dtype=float)
        inter = np.nan_to_num(inter)
    occ = safe_div(inter, area, eps=1e-12)
    small = area <= 1e-12
    if small.any():
        pts = shapely.points(scene.centers[t[small], :2])
        occ[small] = shapely.covers(hull, pts).astype(float)
    return np.clip(occ, 0.0, 1.0)


def segment_distance(points: np.ndarray, p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of xy points (N,2) to the segment p-q and the projection parameter t in [0, 1] (unclipped)."""
    points = np.asarray(points, float)[:, :2]
    p, q = np.asarray(p, float)[:2], np.asarray(q, float)[:2]
    d = q - p
    L2 = float(d @ d)
    if L2 < 1e-18:
        return np.linalg.norm(points - p, axis=1), np.full(len(points), 0.5)
    t = (points - p) @ d / L2
    tc = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(points - (p + tc[:, None] * d), axis=1), t


# ------------------------------------------------------------------------------ room corners
def _turn_angles(ring: np.ndarray) -> np.ndarray:
    """Interior angle (rad) at each vertex of a closed convex ring given without the repeated point."""
    prev = np.roll(ring, 1, axis=0) - ring
    nxt = np.roll(ring, -1, axis=0) - ring
    cosang = (prev * nxt).sum(1) / np.maximum(np.linalg.norm(prev, axis=1) * np.linalg.norm(nxt, axis=1), 1e-12)
    return np.arccos(np.clip(cosang, -1.0, 1.0))


def _simplify_ring(ring: np.ndarray, tol: float) -> np.ndarray:
    """Merge edges shorter than ``tol`` (wall thickness, scan noise, chamfered hull corners): repeatedly
    the shortest edge's two vertices are replaced by their midpoint. Edges tied for the shortest (within
    1e-9 m) are merged together, a run of consecutive tied edges into the mean of its vertices, so the
    result does not depend on where the ring starts (corners stay invariant under rotations of the
    scene). Stops when fewer than three vertices would be left."""
    ring = np.asarray(ring, float)
    while len(ring) > 3:
        n = len(ring)
        edge = np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1)  # edge k joins vertex k and k+1
        emin = float(edge.min())
        if emin >= tol - 1e-9:
            break
        short = edge <= emin + 1e-9
        if short.all():
            break
        # group vertices joined by short edges into runs (start the scan after a long edge: no wrap issue)
        start = (int(np.flatnonzero(~short)[0]) + 1) % n
        groups: list[list[int]] = [[start]]
        for step in range(1, n):
            v = (start + step) % n
            if short[(v - 1) % n]:
                groups[-1].append(v)
            else:
                groups.append([v])
        if len(groups) < 3:
            break
        ring = np.array([ring[g].mean(axis=0) for g in groups])
    return ring


def _drop_straight(ring: np.ndarray) -> np.ndarray:
    """A convex ring without the vertices that lie on the line through their neighbours up to rounding
    (within 1e-9 of the ring's size): an exact hull leaves such points out, a hull of turned (rounded)
    coordinates may keep them, and a kept one would change which short edges are merged."""
    ring = np.asarray(ring, float)
    tol = 1e-9 * (1.0 + float(np.ptp(ring, axis=0).max(initial=0.0)))
    while len(ring) > 3:
        prev, nxt = np.roll(ring, 1, axis=0), np.roll(ring, -1, axis=0)
        chord = nxt - prev
        cross = np.abs(chord[:, 0] * (ring[:, 1] - prev[:, 1]) - chord[:, 1] * (ring[:, 0] - prev[:, 0]))
        off = cross / np.maximum(np.hypot(chord[:, 0], chord[:, 1]), 1e-300)  # distance from the chord
        k = int(np.argmin(off))
        if off[k] > tol:
            break
        ring = np.delete(ring, k, axis=0)
    return ring


def has_area(poly: Any) -> bool:
    """Whether a shapely geometry is a polygon with an area beyond rounding: a hull of collinear points
    (a line of thin boxes) is exactly empty, but the same hull of turned coordinates can come out as a
    sliver of area ~1e-20; both must count as no area (scale-free: area against the squared perimeter)."""
    if poly is None or poly.is_empty or poly.geom_type != "Polygon":
        return False
    return bool(poly.area > 1e-9 * poly.length**2)


def polygon_corners(poly: Any, max_angle_deg: float = 150.0, min_edge: float = 0.3) -> np.ndarray:
    """Corner vertices (K,2) of a convex polygon: vertices whose interior angle is below ``max_angle_deg``
    after merging vertices closer than ``min_edge`` (wall thickness, scan noise). A polygon without an
    area (:func:`has_area`) has no corners."""
    if not has_area(poly):
        return np.zeros((0, 2))
    ring = _drop_straight(np.asarray(poly.exterior.coords)[:-1, :2])
    if len(ring) < 3:
        return np.zeros((0, 2))
    # simplify away short edges and almost-straight vertices (keeps the shape's real corners)
    ring = _simplify_ring(ring, min_edge * 0.5)
    ang = _turn_angles(ring)
    keep = ang < np.deg2rad(max_angle_deg)
    return ring[keep] if keep.any() else ring


def region_polygon(region: Region) -> Any:
    """Footprint polygon of a region box (its centre, size, heading)."""
    c = np.asarray(region.center, float)
    s = np.asarray(region.size, float)
    fp = obb_corners(c[None], s[None], np.array([float(region.heading)]))[0][[3, 2, 1, 0], :2]
    return shapely.Polygon(fp)


_STRUCTURE_WORDS = ("wall", "floor")


def room_polygon(scene: Scene, region_id: int | None = None) -> tuple[Any, str]:
    """The room outline as a convex polygon and the source it came from.

    In order of preference: the convex hull of wall and floor footprints (of the region when
    ``region_id`` is given and objects carry region ids), the region box, the free-space cloud, all
    object footprints. Returns (polygon or None, source name).
    """
    memo = scene.cache.slot(_ROOM_OUTLINES, dict)
    if region_id not in memo:
        memo[region_id] = _room_polygon(scene, region_id)
    return memo[region_id]


_ROOM_OUTLINES: Slot[dict[int | None, tuple[Any, str]]] = Slot("room outlines by region", uses_free_space=True)


def _room_polygon(scene: Scene, region_id: int | None) -> tuple[Any, str]:
    rows = np.arange(scene.n)
    if region_id is not None and scene.region_ids is not None:
        rows = rows[np.asarray(scene.region_ids)[rows] == region_id]
    struct = [
        r for r in rows if any(w in scene.labels[r].lower().replace("_", " ").split() for w in _STRUCTURE_WORDS)
    ]
    if struct:
        hull = hull_of_footprints(scene, struct, "obb")
        if has_area(hull) and hull.area > 0.25:
            return hull, "walls/floor"
    if region_id is not None:
        for reg in scene.regions:
            if int(reg.id) == int(region_id):
                poly = region_polygon(reg)
                if has_area(poly):
                    return poly, "region box"
    if scene.free_space is not None and len(scene.free_space) >= 3:
        fs = scene.free_space
        if region_id is not None and fs.shape[1] > 3:
            fs = fs[fs[:, 3] == region_id]
        hull = shapely.convex_hull(shapely.multipoints(np.asarray(fs)[:, :2]))
        if has_area(hull):
            return hull, "free space"
    if len(rows):
        hull = hull_of_footprints(scene, rows, "obb")
        if has_area(hull):
            return hull, "object extent"
    return None, "none"


def room_corners(scene: Scene, region_id: int | None = None) -> tuple[np.ndarray, str]:
    poly, src = room_polygon(scene, region_id)
    return polygon_corners(poly), src


def footprint_point_distance(scene: Scene, rows: ArrayLike, points: np.ndarray, box: str = "obb") -> np.ndarray:
    """(len(rows), K) 2-D distance from each footprint to each point (0 when the point is inside)."""
    r = _rows(rows)
    pts = shapely.points(np.asarray(points, float).reshape(-1, 2))
    if len(r) == 0 or len(pts) == 0:
        return np.zeros((len(r), len(pts)))
    polys = footprint_polygons(scene, box)[r]
    return np.nan_to_num(np.asarray(shapely.distance(polys[:, None], pts[None, :]), dtype=float))


# ------------------------------------------------------------------------------ size metrics
SIZE_METRICS = ("volume", "footprint", "largest_face", "height", "length")


def size_metric(scene: Scene, rows: ArrayLike, metric: str) -> np.ndarray:
    """Per-object size by ``metric`` (oriented box extents): volume m^3, footprint m^2, largest_face m^2
    (max of the three face areas, SORT3D / IRef-VLA's measure), height m, length m (longest side)."""
    return size_measure(scene.obb_size[_rows(rows)], metric)


def size_measure(s: np.ndarray, metric: str) -> np.ndarray:
    """:func:`size_metric` of (K, 3) box extents."""
    if metric in ("volume", "apparent"):  # "apparent": the volume per object (attributes decide per class)
        return s.prod(axis=1)
    if metric == "footprint":
        return s[:, 0] * s[:, 1]
    if metric == "largest_face":
        return np.max(np.stack([s[:, 0] * s[:, 1], s[:, 0] * s[:, 2], s[:, 1] * s[:, 2]], 1), axis=1)
    if metric == "height":
        return s[:, 2]
    if metric == "length":
        return s.max(axis=1)
    raise ValueError(f"unknown size metric {metric!r}; use one of {', '.join(SIZE_METRICS)}")


def region_volume(scene: Scene, region_id: int) -> float | None:
    """Volume (m^3) of the axis-aligned extent of a region box, or None when the region is unknown."""
    for reg in scene.regions:
        if int(reg.id) == int(region_id):
            c = obb_corners(np.asarray(reg.center, float)[None], np.asarray(reg.size, float)[None],
                            np.array([float(reg.heading)]))[0]
            ext = c.max(0) - c.min(0)
            return float(np.prod(ext))
    return None


def pairwise_penetration(scene: Scene, rows_a: ArrayLike, rows_b: ArrayLike) -> np.ndarray:
    """(len(a), len(b)) interpenetration depth of AABBs: the smallest per-axis overlap length when the
    boxes overlap on every axis, else 0."""
    a, b = _outer(rows_a, rows_b)
    return penetration_pairs(scene, a, b)


def penetration_pairs(scene: Scene, ia: np.ndarray, ib: np.ndarray) -> np.ndarray:
    ov = np.minimum(scene.aabb_max[ia], scene.aabb_max[ib]) - np.maximum(scene.aabb_min[ia], scene.aabb_min[ib])
    return np.clip(ov.min(axis=-1), 0.0, None)


def _ratio_or_inf(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``num / den`` for overlap ratios where a degenerate length (0 / 0) gives +inf: it fails every
    "below the maximum overlap" test."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.asarray(num, float) / np.asarray(den, float)
    return np.nan_to_num(r, nan=np.inf, posinf=np.inf, neginf=-np.inf)


def _rect_iom(u0: np.ndarray, u1: np.ndarray, z0: np.ndarray, z1: np.ndarray, v0: np.ndarray, v1: np.ndarray, w0: np.ndarray, w1: np.ndarray) -> np.ndarray:
    """IoM of axis-aligned rectangles [u0,u1]x[z0,z1] and [v0,v1]x[w0,w1] (broadcasting)."""
    inter = interval_overlap(u0, u1, v0, v1) * interval_overlap(z0, z1, w0, w1)
    return iom(inter, (u1 - u0) * (z1 - z0), (v1 - v0) * (w1 - w0))


def axis_betweenness(
    scene: Scene, rows_t: ArrayLike, ia: int, ib: int, overlap_max: float = 0.3, symmetry_max: float = 0.5,
    gap_max: float = 1.0, section_iom: float = 0.5,
) -> dict[str, np.ndarray]:
    """Betweenness along the axis joining two anchors (the IRef-VLA / VLA-3D horizontal test).

    With u the xy unit vector from anchor a's centre to b's and v perpendicular to it: the target's
    centre projects between the anchors' on u; along u the target overlaps each anchor by less than
    ``overlap_max`` of the smaller length and the gaps are at most ``gap_max`` smaller lengths and
    roughly symmetric; in the (v, z) cross-section the target overlaps both anchors (IoM >
    ``section_iom``). Returns per-target arrays ``holds``, ``g_a``, ``g_b``, ``iom_a``, ``iom_b``.
    """
    t = _rows(rows_t)
    c = scene.centers
    d = c[ib, :2] - c[ia, :2]
    nd = float(np.linalg.norm(d))
    n = len(t)
    if nd < 1e-9 or n == 0:
        z = np.zeros(n)
        return {"holds": np.zeros(n, bool), "g_a": z, "g_b": z, "iom_a": z, "iom_b": z}
    u = d / nd
    v = np.array([-u[1], u[0]])
    corners = scene_corners(scene)
    rows = np.concatenate([t, [ia, ib]])
    pu = corners[rows][..., :2] @ u  # (n+2, 8)
    pv = corners[rows][..., :2] @ v
    u0, u1 = pu.min(1), pu.max(1)
    v0, v1 = pv.min(1), pv.max(1)
    zlo, zhi = z_bounds(scene)
    z0, z1 = zlo[rows], zhi[rows]
    cu = c[rows, :2] @ u
    T, A, B = slice(0, n), n, n + 1
    L = u1 - u0
    g_b = _ratio_or_inf(u1[T] - u0[B], np.minimum(L[T], L[B]))
    g_a = _ratio_or_inf(u1[A] - u0[T], np.minimum(L[T], L[A]))
    iom_a = _rect_iom(v0[T], v1[T], z0[T], z1[T], v0[A], v1[A], z0[A], z1[A])
    iom_b = _rect_iom(v0[T], v1[T], z0[T], z1[T], v0[B], v1[B], z0[B], z1[B])
    e = EPS
    with np.errstate(invalid="ignore", over="ignore"):
        sym = np.abs(g_a - g_b) < symmetry_max - e  # inf - inf (degenerate lengths) -> nan -> False
    holds = (
        (cu[T] > cu[A] + e) & (cu[T] < cu[B] - e)
        & (g_a < overlap_max - e) & (g_b < overlap_max - e)
        & sym
        & (g_a > -gap_max + e) & (g_b > -gap_max + e)
        & (iom_a > section_iom + e) & (iom_b > section_iom + e)
    )
    return {"holds": holds, "g_a": g_a, "g_b": g_b, "iom_a": iom_a, "iom_b": iom_b}


def stacked_betweenness(scene: Scene, rows_t: ArrayLike, ia: int, ib: int, overlap_max: float = 0.3,
                        footprint_iom: float = 0.5, iom_both: np.ndarray | None = None) -> np.ndarray:
    """Per target: stacked between a lower and an upper anchor (centre height strictly between theirs,
    little vertical overlap with either, footprint overlap with both). ``iom_both``: the targets' smaller
    footprint IoM with the two anchors (obb), when the caller has it already."""
    t = _rows(rows_t)
    zlo, zhi = z_bounds(scene)
    cz = (zlo + zhi) / 2
    lo, hi = (ia, ib) if cz[ia] <= cz[ib] else (ib, ia)
    h = zhi - zlo
    r_up = _ratio_or_inf(zhi[t] - zlo[hi], np.minimum(h[t], h[hi]))
    r_dn = _ratio_or_inf(zhi[lo] - zlo[t], np.minimum(h[t], h[lo]))
    ov = overlap_ratios(scene, t, [lo, hi], "obb")["iom"].min(axis=0) if iom_both is None else iom_both
    e = EPS
    return (
        (cz[t] > cz[lo] + e) & (cz[t] < cz[hi] - e) & (r_up < overlap_max - e) & (r_dn < overlap_max - e)
        & (ov > footprint_iom + e)
    )
