"""The one geometry implementation: box corners, footprints, box distances, overlaps, frames.

Everything here is vectorised over objects. Relations in ``sort3d.toolbox`` compose these
functions; nothing else re-derives geometry.
"""

from __future__ import annotations

import numpy as np
import shapely

from .model import Scene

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


def obb_corners(center: np.ndarray, size: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Corners of yaw-rotated boxes: (N, 8, 3)."""
    center = np.asarray(center, float).reshape(-1, 3)
    size = np.asarray(size, float).reshape(-1, 3)
    heading = np.asarray(heading, float).reshape(-1)
    local = _CORNER_SIGNS[None, :, :] * size[:, None, :] / 2.0  # (N,8,3)
    R = rot2(heading)  # (N,2,2)
    xy = np.einsum("nij,nkj->nki", R, local[:, :, :2])
    out = np.empty_like(local)
    out[:, :, :2] = xy + center[:, None, :2]
    out[:, :, 2] = local[:, :, 2] + center[:, None, 2]
    return out


def scene_corners(scene: Scene) -> np.ndarray:
    return scene.cached("obb_corners", lambda: obb_corners(scene.obb_center, scene.obb_size, scene.obb_heading))


def footprints(scene: Scene, box: str = "obb") -> np.ndarray:
    """Footprint quadrilaterals (N, 4, 2), counter-clockwise. ``box`` is 'obb' or 'aabb'."""
    if box == "obb":
        return scene.cached("fp_obb", lambda: scene_corners(scene)[:, [3, 2, 1, 0], :2].copy())
    if box == "aabb":

        def mk():
            lo, hi = scene.aabb_min[:, :2], scene.aabb_max[:, :2]
            return np.stack(
                [lo, np.stack([hi[:, 0], lo[:, 1]], 1), hi, np.stack([lo[:, 0], hi[:, 1]], 1)], axis=1
            )

        return scene.cached("fp_aabb", mk)
    raise ValueError(f"unknown box kind {box!r}")


def footprint_polygons(scene: Scene, box: str = "obb") -> np.ndarray:
    """Shapely polygons of the footprints (object array of length N)."""

    def mk():
        fp = footprints(scene, box)
        if len(fp) == 0:
            return np.array([], dtype=object)
        polys = shapely.polygons(fp)
        # zero-area boxes become valid degenerate polygons; buffer(0) keeps them valid
        return polys

    return scene.cached(f"poly_{box}", mk)


def footprint_areas(scene: Scene, box: str = "obb") -> np.ndarray:
    if box == "obb":
        return scene.obb_size[:, 0] * scene.obb_size[:, 1]
    s = scene.aabb_size
    return s[:, 0] * s[:, 1]


def intersection_areas(scene: Scene, i: int, js: np.ndarray, box: str = "obb") -> np.ndarray:
    """Footprint intersection areas between row i and rows js (vectorised with shapely)."""
    polys = footprint_polygons(scene, box)
    js = np.asarray(js, dtype=np.int64)
    if len(js) == 0:
        return np.zeros(0)
    if box == "aabb":
        lo, hi = scene.aabb_min[:, :2], scene.aabb_max[:, :2]
        w = np.clip(np.minimum(hi[i, 0], hi[js, 0]) - np.maximum(lo[i, 0], lo[js, 0]), 0, None)
        h = np.clip(np.minimum(hi[i, 1], hi[js, 1]) - np.maximum(lo[i, 1], lo[js, 1]), 0, None)
        return w * h
    return np.asarray(shapely.area(shapely.intersection(polys[i], polys[js])), dtype=float)


def iom(inter: np.ndarray, area_a: np.ndarray, area_b: np.ndarray) -> np.ndarray:
    """Intersection over the minimum area (0 where the smaller area is 0)."""
    m = np.minimum(area_a, area_b)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(m > 0, inter / np.where(m > 0, m, 1.0), 0.0)


def aabb_distance(amin: np.ndarray, amax: np.ndarray, bmin: np.ndarray, bmax: np.ndarray) -> np.ndarray:
    """Euclidean gap between axis-aligned boxes (0 when they touch or overlap). Broadcasts over leading dims.

    Works in any dimension (use the xy slices for footprint distance).
    """
    gap = np.maximum(0.0, np.maximum(bmin - amax, amin - bmax))
    return np.sqrt((gap**2).sum(axis=-1))


def pairwise_aabb_distance(scene: Scene, rows_a, rows_b, dims: slice = slice(0, 3)) -> np.ndarray:
    """(len(a), len(b)) box-surface distances between AABBs, over the chosen dims (xyz by default)."""
    a = np.asarray(rows_a, dtype=np.int64)
    b = np.asarray(rows_b, dtype=np.int64)
    lo, hi = scene.aabb_min[:, dims], scene.aabb_max[:, dims]
    return aabb_distance(lo[a][:, None], hi[a][:, None], lo[b][None], hi[b][None])


def footprint_distance(scene: Scene, i: int, js: np.ndarray, box: str = "obb") -> np.ndarray:
    """2-D distance between footprint polygons (0 when overlapping)."""
    polys = footprint_polygons(scene, box)
    js = np.asarray(js, dtype=np.int64)
    if len(js) == 0:
        return np.zeros(0)
    return np.asarray(shapely.distance(polys[i], polys[js]), dtype=float)


def interval_overlap(a0, a1, b0, b1) -> np.ndarray:
    """Length of the overlap of intervals [a0, a1] and [b0, b1] (0 when disjoint)."""
    return np.clip(np.minimum(a1, b1) - np.maximum(a0, b0), 0.0, None)


def project_corners(corners: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Min / max of each box's corners projected on a unit xy axis: two (N,) arrays."""
    p = corners[..., :2] @ np.asarray(axis, float)[:2]
    return p.min(axis=-1), p.max(axis=-1)


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Wrap angles to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


def unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-12, v / np.where(n > 1e-12, n, 1.0), 0.0)


def points_in_obb(points: np.ndarray, center: np.ndarray, size: np.ndarray, heading: float) -> np.ndarray:
    """Boolean mask: which points lie inside one oriented box."""
    p = np.asarray(points, float) - np.asarray(center, float)
    R = rot2(-heading)
    local_xy = p[:, :2] @ R.T
    half = np.asarray(size, float) / 2.0
    return (np.abs(local_xy[:, 0]) <= half[0]) & (np.abs(local_xy[:, 1]) <= half[1]) & (np.abs(p[:, 2]) <= half[2])
