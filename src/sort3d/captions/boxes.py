"""Oriented-box geometry for the image path: corners, surface samples, ray-box hits, inside tests.

A box is (centre (3,), size (l, w, h), heading about +z); local +x is ``(cos h, sin h, 0)``.
"""

from __future__ import annotations

import numpy as np

from ..scene.model import Scene

# face k: (axis, sign); normal = sign * local axis
_FACES = [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0), (2, 1.0), (2, -1.0)]


def box_axes(heading: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices; column j is local axis j in world coordinates."""
    h = np.asarray(heading, float).reshape(-1)
    c, s = np.cos(h), np.sin(h)
    R = np.zeros((len(h), 3, 3))
    R[:, 0, 0], R[:, 1, 0] = c, s
    R[:, 0, 1], R[:, 1, 1] = -s, c
    R[:, 2, 2] = 1.0
    return R


def scene_boxes(scene: Scene, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centres, sizes, headings) of the scene's oriented boxes (all rows or the given ones)."""
    r = np.arange(scene.n) if rows is None else np.asarray(rows, dtype=np.int64)
    return scene.obb_center[r], np.maximum(scene.obb_size[r], 1e-3), scene.obb_heading[r]


def box_corners(centers: np.ndarray, sizes: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """(N, 8, 3) world corners."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    local = signs[None] * (np.asarray(sizes, float)[:, None, :] / 2)
    return np.einsum("nij,nkj->nki", box_axes(headings), local) + np.asarray(centers, float)[:, None, :]


def face_samples(
    centers: np.ndarray, sizes: np.ndarray, headings: np.ndarray, n: int = 5
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sample points on the six faces: ``points`` (N, 6, n*n, 3) on an n x n grid that includes the
    face edges, ``normals`` (N, 6, 3), ``centres`` (N, 6, 3) of the faces, ``areas`` (N, 6)."""
    sizes = np.asarray(sizes, float)
    R = box_axes(headings)
    g = np.linspace(-0.5, 0.5, n)
    ga, gb = np.meshgrid(g, g, indexing="ij")
    a, b = ga.reshape(-1), gb.reshape(-1)
    pts = np.zeros((len(sizes), 6, n * n, 3))
    normals = np.zeros((len(sizes), 6, 3))
    fc = np.zeros((len(sizes), 6, 3))
    areas = np.zeros((len(sizes), 6))
    for f, (ax, sg) in enumerate(_FACES):
        o1, o2 = [k for k in range(3) if k != ax]
        local = np.zeros((len(sizes), n * n, 3))
        local[:, :, ax] = sg * sizes[:, ax, None] / 2
        local[:, :, o1] = a[None] * sizes[:, o1, None]
        local[:, :, o2] = b[None] * sizes[:, o2, None]
        pts[:, f] = np.einsum("nij,nkj->nki", R, local)
        normals[:, f] = sg * R[:, :, ax]
        fc[:, f] = sg * R[:, :, ax] * sizes[:, ax, None] / 2
        areas[:, f] = sizes[:, o1] * sizes[:, o2]
    c = np.asarray(centers, float)
    return pts + c[:, None, None, :], normals, fc + c[:, None, :], areas


def to_local(points: np.ndarray, center: np.ndarray, heading: float) -> np.ndarray:
    """World points (..., 3) in one box's local frame."""
    R = box_axes(np.array([heading]))[0]
    return (np.asarray(points, float) - np.asarray(center, float)) @ R


def inside_box(points: np.ndarray, center: np.ndarray, size: np.ndarray, heading: float, margin: float = 0.0) -> np.ndarray:
    """Boolean mask: points (..., 3) inside one oriented box grown by ``margin`` metres on every side."""
    loc = to_local(points, center, heading)
    return (np.abs(loc) <= np.asarray(size, float) / 2 + margin).all(axis=-1)


def ray_box_hits(
    origin: np.ndarray, dirs: np.ndarray, centers: np.ndarray, sizes: np.ndarray, headings: np.ndarray,
    inside: bool = False,
) -> np.ndarray:
    """Ray parameters of the first hit of rays ``origin + t dirs`` (dirs (P, 3)) with each box:
    (P, N), ``inf`` where the ray misses (slab test in each box's frame). With ``inside=True`` the
    exit parameter is returned instead (rays cast from inside a box, e.g. a room's walls)."""
    origin = np.asarray(origin, float)
    dirs = np.asarray(dirs, float)
    R = box_axes(headings)  # (N, 3, 3)
    o_loc = np.einsum("nji,nj->ni", R, origin[None, :] - np.asarray(centers, float))  # (N, 3)
    d_loc = np.einsum("nji,pj->pni", R, dirs)  # (P, N, 3)
    half = np.asarray(sizes, float) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d_loc
        t1 = (-half[None] - o_loc[None]) * inv
        t2 = (half[None] - o_loc[None]) * inv
    # parallel rays: inside the slab -> (-inf, inf), outside -> empty
    par = d_loc == 0
    in_slab = np.abs(o_loc[None]) <= half[None]
    lo = np.where(par, np.where(in_slab, -np.inf, np.inf), np.minimum(t1, t2))
    hi = np.where(par, np.where(in_slab, np.inf, -np.inf), np.maximum(t1, t2))
    t_near = lo.max(axis=-1)
    t_far = hi.min(axis=-1)
    hit = (t_far >= np.maximum(t_near, 0.0))
    if inside:
        return np.where(hit, t_far, np.inf)
    t = np.where(t_near > 0, t_near, np.inf)  # origin inside the box: no front hit
    return np.where(hit, t, np.inf)
