"""Viewer frames: where an observer stands and which way they look, and the default-viewpoint rule.

A :class:`ViewerFrame` is an observer position (xy, metres) with a unit forward vector (the viewing
direction, xy) and the right vector derived from it (forward rotated 90 deg clockwise about +z).
"Left of X" for this observer means a negative projection of (target - X) on ``right``; "in front of
X" means closer to the observer than X along ``forward``.

Frames are built from
- an explicit observer (``facing`` / ``standing_at`` objects, see :func:`viewer_from_refs`), or
- the default rule (:func:`default_viewer`): the free-space point that sees the anchor and the
  candidates best. Every rule is documented in ``docs/viewpoint.md``.

Anchor-side geometry shared by the intrinsic and the viewer frames (sector membership of sample
points, box extents projected on an axis) also lives here; general box geometry comes from
:mod:`sort3d.scene.geometry`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike

from .geometry import footprint_polygons, rect_gap, scene_corners, to_box_local, to_world, unit
from .model import Scene, Slot

# Default-viewpoint parameters (see docs/viewpoint.md)
VIEW_HALF_ANGLE_DEG = 60.0  # half field of view used to judge whether objects are "seen"
PREFERRED_DISTANCE = (1.5, 4.0)  # metres from the focus centroid where the distance factor is 1
MIN_CLEARANCE = 0.3  # metres an observer keeps from the focus objects' footprints
MAX_CANDIDATE_POINTS = 3000  # free-space points scored (deterministic stride subsample)
_EPS = 1e-9

# Sr3D allocentric sector parameters (relations_reference §2.7)
SECTOR_WIDEN_TAN = float(np.tan(np.deg2rad(10.0)))
SECTOR_MAX_NEAR_DEPTH = 1.0  # min(2 * extent, 1.0)
SECTOR_STRIP_DEPTH = 4.0  # straight strip after the widening part
SECTOR_MIN_NEAR_DEPTH = 0.1  # floor for degenerate (zero-size) anchors


@dataclass(frozen=True)
class ViewerFrame:
    """An observer: ``position`` (2,) xy, unit ``forward`` (2,), ``source`` = how it was chosen."""

    position: np.ndarray
    forward: np.ndarray
    source: str
    description: str = ""

    @property
    def right(self) -> np.ndarray:
        return np.array([self.forward[1], -self.forward[0]])

    @property
    def left(self) -> np.ndarray:
        return -self.right

    def lateral(self, points: np.ndarray) -> np.ndarray:
        """Projection of xy points on the right vector, relative to the observer (m)."""
        return (np.asarray(points, float)[..., :2] - self.position) @ self.right

    def depth(self, points: np.ndarray) -> np.ndarray:
        """Projection of xy points on the forward vector, relative to the observer (m)."""
        return (np.asarray(points, float)[..., :2] - self.position) @ self.forward

    def bearing_deg(self, points: np.ndarray) -> np.ndarray:
        """Signed bearing of points from the forward vector, degrees in (-180, 180], positive = left."""
        d = np.asarray(points, float)[..., :2] - self.position
        return np.degrees(np.arctan2(d @ self.left, d @ self.forward))

    def to_dict(self) -> dict[str, Any]:
        return {
            "position": [round(float(v), 3) for v in self.position],
            "forward": [round(float(v), 3) for v in self.forward],
            "source": self.source,
            "description": self.description,
        }


def make_frame(position: ArrayLike, look_at: ArrayLike, source: str, description: str = "") -> ViewerFrame | None:
    """Frame at ``position`` looking at ``look_at`` (xy); None when the two coincide."""
    p = np.asarray(position, float)[:2]
    d = np.asarray(look_at, float)[:2] - p
    n = float(np.hypot(*d))
    if not np.isfinite(n) or n < 1e-6:
        return None
    return ViewerFrame(p, d / n, source, description)


# ------------------------------------------------------------------ scene helpers
def focus_point(scene: Scene, rows: ArrayLike) -> np.ndarray:
    """xy centroid of the centres of ``rows``."""
    rows = np.asarray(rows, dtype=np.int64)
    return scene.centers[rows, :2].mean(axis=0)


def room_centre(scene: Scene) -> np.ndarray:
    """xy centre of the room: the free-space centroid when known, else the centre of the scene extent."""
    fs = scene.free_space
    if fs is not None and len(fs):
        return np.asarray(fs, float)[:, :2].mean(axis=0)
    lo, hi = scene.extent()
    return ((lo + hi) / 2.0)[:2]


def known_front(scene: Scene, row: int) -> np.ndarray | None:
    f = scene.fronts[int(row)]
    if not np.all(np.isfinite(f)) or np.hypot(*f) < 1e-6:
        return None
    return f / np.hypot(*f)


def _object_name(scene: Scene, rows: ArrayLike) -> str:
    rows = list(np.asarray(rows, dtype=np.int64))
    names = [f"{scene.labels[r]} {int(scene.ids[r])}" for r in rows[:3]]
    return ", ".join(names) + ("..." if len(rows) > 3 else "")


# a flat object (its footprint at most this thin, and this many times longer than thick) stands against a
# wall or stands like one (windows, whiteboards, pictures, doors, radiators, tvs): it is looked at from the
# room, facing its broad side (see docs/viewpoint.md "Flat anchors")
FLAT_MAX_THICKNESS = 0.6
FLAT_MIN_ASPECT = 2.5
ROOM_WALL_LABELS = frozenset({"wall", "walls"})


def flat_front(scene: Scene, row: int) -> np.ndarray | None:
    """For a flat object without a known front: the unit xy normal of its broad side that points toward
    the room centre (where an observer looks at it from); None for an object that is not flat and for the
    room's own walls."""
    r = int(row)
    if scene.labels[r].lower().replace("_", " ").strip() in ROOM_WALL_LABELS:
        return None  # the room's own walls bound the room: "left of the wall" is the room's side, not this
    if scene.obb_size is not None and np.all(np.isfinite(scene.obb_size[r, :2])):
        sx, sy = (float(v) for v in scene.obb_size[r, :2])
        h = float(scene.obb_heading[r]) if np.isfinite(scene.obb_heading[r]) else 0.0
    else:
        sx, sy = (float(v) for v in scene.aabb_size[r, :2])
        h = 0.0
    thin, long_ = min(sx, sy), max(sx, sy)
    if not (thin <= FLAT_MAX_THICKNESS and long_ >= FLAT_MIN_ASPECT * max(thin, 1e-3)):
        return None
    # the normal of the broad side = the box axis along the thin extent
    ang = h if sx <= sy else h + np.pi / 2.0
    n = np.array([np.cos(ang), np.sin(ang)])
    d = room_centre(scene) - scene.centers[r, :2]
    if float(n @ d) < 0:
        n = -n
    return n


def viewer_facing_flat(scene: Scene, row: int, front: np.ndarray) -> ViewerFrame:
    """Observer 1.5 m off the broad side of a flat object (``front`` from :func:`flat_front`), facing it."""
    half = _half_extent_along(scene, int(row), front)
    pos = scene.centers[int(row), :2] + front * (half + 1.5)
    return ViewerFrame(pos, -front, "default-facing-flat",
                       f"default viewpoint: facing {_object_name(scene, [row])} from the room")


# ------------------------------------------------------------------ explicit observers
def viewer_facing(scene: Scene, facing_rows: ArrayLike | None) -> ViewerFrame:
    """Observer looking toward the ``facing`` object(s).

    - one facing object with a known front: stand in front of it and look at it (forward = -front);
    - otherwise look from the room centre (free-space centroid / scene centre) toward the object(s),
      standing on that (free-space) side, 2 m from the focus at most;
    - when the object sits at the room centre: look along the first facing object's front if known,
      else along world +y (documented fallback).
    """
    facing_rows = np.asarray(facing_rows, dtype=np.int64)
    x = focus_point(scene, facing_rows)
    name = _object_name(scene, facing_rows)
    if len(facing_rows) == 1:
        f = known_front(scene, facing_rows[0])
        if f is not None:
            half = _half_extent_along(scene, int(facing_rows[0]), f)
            pos = x + f * (half + 1.5)
            return ViewerFrame(pos, -f, "facing-front", f"standing in front of {name}, facing it")
    c = room_centre(scene)
    d = x - c
    dist = float(np.hypot(*d))
    if dist > 0.3:
        fwd = d / dist
        pos = x - fwd * min(dist, 2.0)
        return ViewerFrame(pos, fwd, "facing-from-room-centre", f"looking toward {name} from the room centre")
    f = known_front(scene, facing_rows[0])
    fwd = -f if f is not None else np.array([0.0, 1.0])
    return ViewerFrame(x - fwd * 1.5, fwd, "facing-fallback", f"looking toward {name} (it is at the room centre)")


def viewer_standing_at(scene: Scene, standing_rows: ArrayLike | None, look_rows: ArrayLike) -> ViewerFrame:
    """Observer at the ``standing_at`` object(s) looking toward ``look_rows`` (anchor or targets).

    When the two coincide: look along the standing object's front if known (sitting on a chair looks
    where the chair faces), else toward the room centre, else along world +y.
    """
    standing_rows = np.asarray(standing_rows, dtype=np.int64)
    y = focus_point(scene, standing_rows)
    name = _object_name(scene, standing_rows)
    fr = make_frame(y, focus_point(scene, look_rows), "standing-at", f"standing at {name}")
    if fr is not None:
        fr = ViewerFrame(fr.position, fr.forward, fr.source,
                         f"standing at {name}, looking toward {_object_name(scene, look_rows)}")
        return fr
    f = known_front(scene, standing_rows[0])
    if f is not None:
        return ViewerFrame(y, f, "standing-at-front", f"standing at {name}, looking where it faces")
    fr = make_frame(y, room_centre(scene), "standing-at-room-centre", f"standing at {name}, looking at the room centre")
    if fr is not None:
        return fr
    return ViewerFrame(y, np.array([0.0, 1.0]), "standing-at-fallback", f"standing at {name}, looking along +y")


def one_standing_place(scene: Scene, standing_rows: ArrayLike, facing_rows: ArrayLike | None,
                       look_rows: ArrayLike) -> np.ndarray:
    """One observer: of several ``standing_at`` objects the one nearest what is looked at (the ``facing``
    objects, else the ``look_rows`` that are not themselves standing places), ties by lowest id; (1,) rows."""
    standing_rows = np.asarray(standing_rows, dtype=np.int64)
    look = np.asarray(look_rows, dtype=np.int64)
    facing = None if facing_rows is None else np.asarray(facing_rows, dtype=np.int64)
    if facing is not None and len(facing) > 0:
        look = facing
    elif np.isin(look, standing_rows).any() and not np.isin(look, standing_rows).all():
        look = look[~np.isin(look, standing_rows)]  # "sitting in one of the chairs, the chair on the left"
    goal = focus_point(scene, look)
    d = np.round(np.hypot(*(scene.centers[standing_rows, :2] - goal).T), 9)
    return standing_rows[np.lexsort((scene.ids[standing_rows], d))[:1]]


def viewer_from_refs(scene: Scene, facing_rows: np.ndarray | None, standing_rows: np.ndarray | None,
                     look_rows: np.ndarray) -> ViewerFrame | None:
    """Explicit observer from ``facing`` and/or ``standing_at`` (None when neither is given).

    Several ``facing`` objects are looked at as a group (their centroid); of several ``standing_at``
    objects the observer stands at the one nearest the point looked at (ties: lowest id).
    """
    has_f = facing_rows is not None and len(facing_rows) > 0
    has_s = standing_rows is not None and len(standing_rows) > 0
    if standing_rows is not None and len(standing_rows) > 1:
        standing_rows = one_standing_place(scene, standing_rows, facing_rows, look_rows)
    if has_f and has_s:
        assert facing_rows is not None and standing_rows is not None
        fr = make_frame(
            focus_point(scene, standing_rows),
            focus_point(scene, facing_rows),
            "standing-at+facing",
            f"standing at {_object_name(scene, standing_rows)}, facing {_object_name(scene, facing_rows)}",
        )
        if fr is not None:
            return fr
        return viewer_standing_at(scene, standing_rows, look_rows)
    if has_f:
        return viewer_facing(scene, facing_rows)
    if has_s:
        return viewer_standing_at(scene, standing_rows, look_rows)
    return None


# ------------------------------------------------------------------ default viewpoint
def _candidate_points(scene: Scene, focus_rows: ArrayLike) -> tuple[np.ndarray, str]:
    """Observer candidates: free-space points, else a ring of points around the focus in open floor."""
    fs = scene.free_space
    if fs is not None and len(fs):
        pts = np.asarray(fs, float)[:, :2]
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) > MAX_CANDIDATE_POINTS:
            stride = int(np.ceil(len(pts) / MAX_CANDIDATE_POINTS))
            pts = pts[::stride]
        if len(pts):
            return pts, "free-space"
    # no free space: rings around the focus, inside the scene extent and outside furniture footprints
    c = focus_point(scene, focus_rows)
    ang = np.deg2rad(np.arange(0, 360, 15.0))
    radii = np.array([1.5, 2.5, 3.5])
    ring = (c[None, None, :] + radii[:, None, None] * np.stack([np.cos(ang), np.sin(ang)], -1)[None]).reshape(-1, 2)
    lo, hi = scene.extent()
    inside = np.all((ring >= lo[:2]) & (ring <= hi[:2]), axis=1)
    ring = ring[inside]
    if len(ring) and scene.n:
        blockers = view_blockers(scene, sight=False)
        if len(blockers):
            polys = footprint_polygons(scene, "obb")[blockers]
            tree = shapely.STRtree(polys)
            hit = tree.query(shapely.points(ring), predicate="within")
            blocked = np.zeros(len(ring), bool)
            blocked[np.unique(hit[0])] = True
            ring = ring[~blocked]
    return ring, "estimated-ring"


def view_blockers(scene: Scene, sight: bool) -> np.ndarray:
    """Rows of the objects that are in an observer's way. Never: objects whose footprint covers a quarter
    of the scene or more (floors, ceilings, walls whose box spans the room). For standing
    (``sight=False``): everything taller than 5 cm (rugs do not block). For sight lines (``sight=True``):
    tall objects — at least 1 m high with the top more than 1.3 m over the scene bottom (walls, doors,
    wardrobes, shelves)."""
    lo, hi = scene.extent()
    area_scene = max(float(np.prod(hi[:2] - lo[:2])), _EPS)
    size = scene.aabb_size
    small = size[:, 0] * size[:, 1] < 0.25 * area_scene
    if sight:
        return np.flatnonzero(small & (scene.aabb_max[:, 2] > lo[2] + 1.3) & (size[:, 2] >= 1.0))
    return np.flatnonzero(small & (size[:, 2] > 0.05))


def footprint_clearance(scene: Scene, pts: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """(M,) distance from each xy point to the nearest oriented footprint of ``rows`` (0 inside)."""
    local = to_box_local(pts[:, None, :], scene.obb_center[None, rows, :2], scene.obb_heading[None, rows])
    return rect_gap(local, scene.obb_size[rows, :2] / 2).min(axis=1)


def clear_of(scene: Scene, pts: np.ndarray, rows: np.ndarray, min_gap: float, prune: bool | None = None
             ) -> np.ndarray:
    """(M,) ``footprint_clearance(scene, pts, rows) >= min_gap``, measuring only the footprints that can
    be closer than ``min_gap`` (a KD-tree on the footprint centres; the same gaps, bit for bit)."""
    rows = np.asarray(rows, dtype=np.int64)
    if prune is None:
        prune = len(pts) * len(rows) > 200_000
    if not prune or len(pts) == 0:
        return footprint_clearance(scene, pts, rows) >= min_gap
    from scipy.spatial import cKDTree

    half = np.hypot(scene.obb_size[rows, 0], scene.obb_size[rows, 1]) / 2.0
    slack = 1e-6 * (1.0 + float(np.abs(pts).max(initial=0.0)))
    tree = cKDTree(pts)
    ok = np.ones(len(pts), dtype=bool)
    for j, near in enumerate(tree.query_ball_point(scene.obb_center[rows, :2], half + min_gap + slack)):
        if near:
            m = np.asarray(near, dtype=np.int64)
            r = rows[j]
            gap = rect_gap(to_box_local(pts[m], scene.obb_center[r, :2], scene.obb_heading[r]), scene.obb_size[r, :2] / 2)
            ok[m[gap < min_gap]] = False
    return ok


PIECE_M = 1.5  # on large maps sight lines are looked up in the blocker index in pieces of this length
# (1.5 m: shorter pieces meet fewer blockers each, and lines between rooms are blocked within a few pieces)
PIECES_MIN_BLOCKERS = 64  # below this many blockers (a room) the plain STRtree query is cheapest
SMALL_VIEW_ELEMS = 100_000  # candidate x object matrices up to this size take the plain arctangent
MAX_SIGHT_OBJECTS = 24  # sight lines are checked to the anchor(s) and at most this many focus objects


def _apply_occlusion(scene: Scene, pts: np.ndarray, objs: np.ndarray, focus_rows: np.ndarray,
                     score: np.ndarray, top: int = 200) -> np.ndarray:
    """Down-weight the best ``top`` candidates by the share of focus objects hidden behind tall objects.

    A sight line runs from the candidate to a focus centre (stopping 0.3 m short of it); it is blocked when
    it crosses the footprint of a tall non-focus object (top above 1.3 m over the scene bottom, at least
    1 m high, footprint under a quarter of the scene: walls, doors, wardrobes, shelves; not floors/ceilings).
    Score factor: 0.2 + 0.8 * visible share. Candidates outside the top keep their score (they cannot win).
    """
    if scene.n == 0 or not np.any(score > 0):
        return score
    blockers = np.setdiff1d(view_blockers(scene, sight=True), focus_rows)
    if len(blockers) == 0:
        return score
    cand = np.argsort(-score, kind="stable")[:top]
    cand = cand[score[cand] > 0]
    p = pts[cand]  # (T,2)
    d = objs[None, :, :] - p[:, None, :]  # (T,K,2)
    ln = np.hypot(d[..., 0], d[..., 1])
    shrink = np.clip(ln - np.minimum(0.3, 0.9 * ln), 0.0, None) / np.maximum(ln, _EPS)
    ends = p[:, None, :] + d * shrink[..., None]
    starts = np.broadcast_to(p[:, None, :], ends.shape)
    seg = np.stack([starts, ends], axis=2).reshape(-1, 2, 2)
    blocked = _segments_blocked(scene, seg, blockers)
    visible = 1.0 - blocked.reshape(len(cand), -1).mean(axis=1)
    out = score.copy()
    out[cand] = score[cand] * (0.2 + 0.8 * visible)
    return out


def _slab(p0: np.ndarray, d: np.ndarray, origin: np.ndarray, axes: tuple[np.ndarray, np.ndarray],
          lengths: tuple[np.ndarray, np.ndarray], margin: np.ndarray) -> np.ndarray:
    """Whether each segment ``p0 + t d`` (t in [0, 1]) meets the rectangle ``origin + a u + b v`` (unit
    axes u, v; a in [0, len_u], b in [0, len_v]) grown by ``margin`` metres on every side (shrunk when
    negative): Liang-Barsky clipping."""
    tmin, tmax = np.zeros(len(p0)), np.ones(len(p0))
    rel = p0 - origin
    for ax, ln in zip(axes, lengths, strict=True):
        a = (rel * ax).sum(1)
        b = (d * ax).sum(1)
        lo, hi = -margin, ln + margin
        flat = b == 0
        inside = (a >= lo) & (a <= hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (lo - a) / b, (hi - a) / b
        tmin = np.where(flat, np.where(inside, tmin, np.inf), np.maximum(tmin, np.minimum(t1, t2)))
        tmax = np.where(flat, np.where(inside, tmax, -np.inf), np.minimum(tmax, np.maximum(t1, t2)))
    return np.asarray(tmin <= tmax)


def _cells(c0: np.ndarray, c1: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """(item, cell key) for every grid cell of each item's cell range [c0, c1] (inclusive)."""
    nx, ny = c1[:, 0] - c0[:, 0] + 1, c1[:, 1] - c0[:, 1] + 1
    cnt = nx * ny
    item = np.repeat(np.arange(len(c0)), cnt)
    k = np.arange(len(item)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    return item, (c0[item, 0] + k // ny[item]) * width + (c0[item, 1] + k % ny[item])


def _segments_blocked(scene: Scene, seg: np.ndarray, blockers: np.ndarray, pieces: bool | None = None
                      ) -> np.ndarray:
    """(L,) whether each xy segment (L, 2, 2) crosses (or touches) an oriented footprint of ``blockers``:
    the answer of ``STRtree.query(predicate="intersects")`` (``pieces=False``, rooms).

    Large maps (``pieces``): each segment is cut into pieces at most ``PIECE_M`` long (a long diagonal's
    envelope would cover half the map) and the pieces are taken in rounds from the segment's start, the
    segments already blocked dropping out. A piece's candidate blockers are those registered in the cells
    of a ``PIECE_M`` grid that its envelope spans; a slab test against the blocker's bounding rectangle,
    then against the footprint itself, both widened by a tolerance (so they never reject a true hit),
    drops most of them; a segment that crosses the footprint shrunk by the tolerance is blocked for sure;
    GEOS decides the rest. Every true hit is found in the round of a piece that meets the blocker.
    """
    blocked = np.zeros(len(seg), bool)
    polys = footprint_polygons(scene, "obb")[blockers]
    if pieces is None:
        pieces = len(blockers) >= PIECES_MIN_BLOCKERS
    if len(seg) == 0 or len(blockers) == 0:
        return blocked
    if not pieces:  # a room or a flat: the plain query is cheapest
        tree = shapely.STRtree(polys)
        blocked[np.unique(tree.query(shapely.linestrings(seg), predicate="intersects")[0])] = True
        return blocked
    tol = 1e-7 * (1.0 + float(np.abs(seg).max(initial=0.0)))
    lo_all, hi_all = scene.cache.rect_obb
    blo, bhi = lo_all[blockers], hi_all[blockers]
    origin = np.minimum(seg.reshape(-1, 2).min(axis=0), blo.min(axis=0)) - 1.0
    top = np.maximum(seg.reshape(-1, 2).max(axis=0), bhi.max(axis=0)) + 1.0
    width = int(np.floor((top[1] - origin[1]) / PIECE_M)) + 2
    ri, rk = _cells(np.floor((blo - tol - origin) / PIECE_M).astype(np.int64),
                    np.floor((bhi + tol - origin) / PIECE_M).astype(np.int64), width)
    order = np.argsort(rk, kind="stable")
    rk, ri = rk[order], ri[order]
    fp_all = scene.cache.footprint_obb
    d_all = seg[:, 1] - seg[:, 0]
    n_piece = np.maximum(1, np.ceil(np.hypot(d_all[:, 0], d_all[:, 1]) / PIECE_M).astype(np.int64))
    for r in range(int(n_piece.max())):
        live = np.flatnonzero(~blocked & (n_piece > r))
        if len(live) == 0:
            break
        f0, f1 = r / n_piece[live], (r + 1) / n_piece[live]
        a = seg[live, 0] + d_all[live] * f0[:, None]
        b = seg[live, 0] + d_all[live] * f1[:, None]
        pi, pk = _cells(np.floor((np.minimum(a, b) - tol - origin) / PIECE_M).astype(np.int64),
                        np.floor((np.maximum(a, b) + tol - origin) / PIECE_M).astype(np.int64), width)
        start = np.searchsorted(rk, pk, side="left")
        cnt = np.searchsorted(rk, pk, side="right") - start
        if not cnt.any():
            continue
        rows = np.repeat(np.arange(len(pk)), cnt)
        pos = start[rows] + np.arange(len(rows)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        key = np.sort(live[pi[rows]] * len(blockers) + ri[pos])
        key = key[np.r_[True, key[1:] != key[:-1]]]
        li, bi = key // len(blockers), key % len(blockers)
        p0, d = seg[li, 0], d_all[li]
        brow = blockers[bi]
        margin = np.full(len(li), tol)
        ux, uy = np.tile([1.0, 0.0], (len(li), 1)), np.tile([0.0, 1.0], (len(li), 1))
        size = hi_all[brow] - lo_all[brow]
        maybe = _slab(p0, d, lo_all[brow], (ux, uy), (size[:, 0], size[:, 1]), margin)  # bounding rectangle
        li, bi, brow, p0, d, margin = li[maybe], bi[maybe], brow[maybe], p0[maybe], d[maybe], margin[maybe]
        if len(li) == 0:
            continue
        # the footprint itself (corners c0 c1 c2 c3, counter-clockwise): missed for sure outside it grown
        # by tol, hit for sure inside it shrunk by tol; degenerate footprints (a side under 4 tol): GEOS
        fp = fp_all[brow]
        u, v = fp[:, 1] - fp[:, 0], fp[:, 3] - fp[:, 0]
        lu, lv = np.hypot(u[:, 0], u[:, 1]), np.hypot(v[:, 0], v[:, 1])
        proper = (lu > 4 * tol) & (lv > 4 * tol)
        lu, lv = np.where(proper, lu, 1.0), np.where(proper, lv, 1.0)
        axes = (u / lu[:, None], v / lv[:, None])
        meets = _slab(p0, d, fp[:, 0], axes, (lu, lv), margin)
        sure = proper & _slab(p0, d, fp[:, 0], axes, (lu, lv), -margin)
        blocked[li[sure]] = True
        ask = (meets | ~proper) & ~sure & ~blocked[li]
        if ask.any():
            hit = shapely.intersects(shapely.linestrings(seg[li[ask]]), polys[bi[ask]])
            blocked[li[ask][hit]] = True
    return blocked


def default_viewer(scene: Scene, focus_rows: ArrayLike, anchor_rows: ArrayLike | None = None) -> ViewerFrame:
    """The default observer for these focus objects (memoised on the scene); see :func:`_default_viewer`."""
    f = tuple(int(x) for x in np.asarray(focus_rows, dtype=np.int64))
    a = None if anchor_rows is None else tuple(int(x) for x in np.asarray(anchor_rows, dtype=np.int64))
    memo = scene.cache.slot(_DEFAULT_VIEWERS, dict)
    key = (f, a)
    if key not in memo:
        memo[key] = _default_viewer(scene, focus_rows, anchor_rows)
    return memo[key]


_DEFAULT_VIEWERS: Slot[dict[tuple[tuple[int, ...], tuple[int, ...] | None], ViewerFrame]] = Slot(
    "default viewers by (focus rows, anchor rows)", uses_free_space=True
)


def _seen_spread(pts: np.ndarray, fwd: np.ndarray, objs: np.ndarray, chunk_elems: int = 1_000_000
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Per candidate point: the share of ``objs`` within the half field of view around ``fwd`` and the
    angular range (rad) of their bearings (``arctan2(across, along)``).

    Computed in chunks of points (bounded memory), and the arctangent only where it decides something:
    for the objects near the field-of-view edge and for those with the extreme bearings of each point
    (the bearing grows with across / along, so the others cannot be the extremes). The values are the
    ones the full ``arctan2`` matrix gives."""
    m = len(pts)
    frac, spread = np.empty(m), np.empty(m)
    step = max(1, chunk_elems // max(len(objs), 1))
    half = np.deg2rad(VIEW_HALF_ANGLE_DEG)
    tan_h = float(np.tan(half))
    for s0 in range(0, m, step):
        p, f = pts[s0:s0 + step], fwd[s0:s0 + step]
        rel = objs[None, :, :] - p[:, None, :]  # (m,K,2)
        along = np.einsum("mkd,md->mk", rel, f)
        across = rel[..., 0] * f[:, None, 1] - rel[..., 1] * f[:, None, 0]  # positive = right
        if along.size <= SMALL_VIEW_ELEMS:  # a room: the plain arctangent matrix is cheapest
            bearing = np.arctan2(across, along)  # relative to the mean direction: no wrap at world +x
            seen = np.abs(bearing) <= half
            frac[s0:s0 + step] = seen.mean(axis=1)
            bmax = np.where(seen, bearing, -np.inf).max(axis=1)
            bmin = np.where(seen, bearing, np.inf).min(axis=1)
            spread[s0:s0 + step] = np.where(seen.any(axis=1), bmax - bmin, 0.0)
            continue
        front = along > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(front, across / np.where(front, along, 1.0), np.nan)
        q = np.where(front, np.abs(ratio), np.inf)
        seen = q < tan_h * (1 - 1e-9)
        # the arctangent decides near the edge of the view and for a zero offset (arctan2 of +-0)
        edge = ~seen & ((q <= tan_h * (1 + 1e-9)) | ((along == 0) & (across == 0)))
        if edge.any():
            seen[edge] = np.abs(np.arctan2(across[edge], along[edge])) <= half
        frac[s0:s0 + step] = seen.mean(axis=1)
        any_seen = seen.any(axis=1)
        bmax = _extreme_bearing(seen, ratio, across, along, top=True)
        bmin = _extreme_bearing(seen, ratio, across, along, top=False)
        spread[s0:s0 + step] = np.where(any_seen, bmax - bmin, 0.0)
    return frac, spread


def _extreme_bearing(seen: np.ndarray, ratio: np.ndarray, across: np.ndarray, along: np.ndarray, top: bool
                     ) -> np.ndarray:
    """Per row, the largest (``top``) or smallest bearing ``arctan2(across, along)`` among the seen
    objects (-inf / +inf for a row with none): the arctangent of the candidates whose across / along is
    within a rounding margin of the row's extreme."""
    fill = -np.inf if top else np.inf
    front = seen & np.isfinite(ratio)
    r = np.where(front, ratio, fill)
    ext = r.max(axis=1) if top else r.min(axis=1)
    tol = 1e-9 * (1.0 + np.abs(np.where(np.isfinite(ext), ext, 0.0)))
    cand = front & ((r >= (ext - tol)[:, None]) if top else (r <= (ext + tol)[:, None]))
    cand |= seen & ~front  # seen without a ratio (zero offset): always a candidate
    b = np.full(seen.shape, fill)
    b[cand] = np.arctan2(across[cand], along[cand])
    return b.max(axis=1) if top else b.min(axis=1)


def _default_viewer(scene: Scene, focus_rows: ArrayLike, anchor_rows: ArrayLike | None = None) -> ViewerFrame:
    """The observer that sees the focus objects (anchor + candidates) best.

    Each candidate position P (free-space points, or rings of open floor around the focus) is scored
    ``seen^2 * spread * distance_factor`` where ``seen`` is the fraction of focus objects within
    +-60 deg of the direction from P to the focus centroid, ``spread`` the angular range (rad) of the
    seen objects' bearings, and ``distance_factor`` 1 between 1.5 and 4 m from the centroid, falling
    linearly to 0 at 0.5 m and at 8 m. Candidates within 0.3 m of a focus footprint are dropped. When the
    (first) anchor has a known front the score is multiplied by ``0.6 + 0.4 * max(0, cos)`` of the angle
    between the anchor's front and the direction anchor -> P (people view such objects from the front),
    and the best 200 candidates are multiplied by ``0.2 + 0.8 * visible`` (sight lines not crossing tall
    objects, see :func:`_apply_occlusion`).
    Ties go to the lowest candidate index (deterministic). With no usable candidate: the room centre
    looking at the focus; if that coincides with the focus, a point 1.5 m in front of the anchor (or
    south of the focus, looking +y).
    """
    focus_rows = np.asarray(focus_rows, dtype=np.int64)
    anchor_rows = None if anchor_rows is None else np.asarray(anchor_rows, dtype=np.int64)
    c = focus_point(scene, focus_rows)
    pts, kind = _candidate_points(scene, focus_rows)
    # only points 0.5-8 m from the focus can score above 0 (the distance factor is 0 elsewhere), and the
    # winner and the occlusion's top list are points scoring above 0: the others need not be scored
    to_c = c[None, :] - pts  # (M,2)
    dist_c = np.hypot(to_c[:, 0], to_c[:, 1])
    near = (dist_c > 0.5 - 1e-9) & (dist_c < 8.0 + 1e-9)
    if not near.all():
        pts, to_c, dist_c = pts[near], to_c[near], dist_c[near]
    if len(pts):
        objs = scene.centers[focus_rows, :2]  # (K,2)
        fwd = to_c / np.maximum(dist_c, _EPS)[:, None]
        frac, spread = _seen_spread(pts, fwd, objs)
        if len(focus_rows) == 1:
            spread = np.ones_like(spread)
        lo_d, hi_d = PREFERRED_DISTANCE
        dfac = np.clip(np.minimum((dist_c - 0.5) / (lo_d - 0.5), (8.0 - dist_c) / (8.0 - hi_d)), 0.0, 1.0)
        ok = clear_of(scene, pts, focus_rows, MIN_CLEARANCE)
        score = np.where(ok, frac**2 * (spread + 0.05) * dfac, -1.0)
        # people look at an object with a known front from its front side
        if anchor_rows is not None and len(anchor_rows):
            f = known_front(scene, anchor_rows[0])
            if f is not None:
                to_p = unit(pts - scene.centers[anchor_rows[0], :2])
                score = np.where(score > 0, score * (0.6 + 0.4 * np.clip(to_p @ f, 0.0, 1.0)), score)
        sight = objs if len(objs) <= MAX_SIGHT_OBJECTS else objs[:MAX_SIGHT_OBJECTS]
        score = _apply_occlusion(scene, pts, sight, focus_rows, score)
        best = int(np.argmax(score))
        if score[best] > 0:
            p = pts[best]
            fr = make_frame(p, c, f"default-{kind}", "")
            if fr is not None:
                return ViewerFrame(
                    fr.position,
                    fr.forward,
                    fr.source,
                    f"default viewpoint: {kind} point {dist_c[best]:.1f} m from the objects, "
                    f"seeing {int(round(frac[best] * len(focus_rows)))}/{len(focus_rows)} of them",
                )
    # fallbacks
    fr = make_frame(room_centre(scene), c, "default-room-centre", "default viewpoint: the room centre")
    if fr is not None and np.hypot(*(room_centre(scene) - c)) >= 0.5:
        return fr
    if anchor_rows is not None and len(anchor_rows):
        f = known_front(scene, anchor_rows[0])
        if f is not None:
            a = scene.centers[anchor_rows[0], :2]
            return ViewerFrame(a + 1.5 * f, -f, "default-anchor-front", "default viewpoint: in front of the anchor")
    return ViewerFrame(c - np.array([0.0, 1.5]), np.array([0.0, 1.0]), "default-fallback",
                       "default viewpoint: 1.5 m south of the objects, looking +y")


# ------------------------------------------------------------------ anchor-side geometry
def _half_extent_along(scene: Scene, row: int, axis: np.ndarray) -> float:
    corners = scene_corners(scene)[row, :4, :2]
    p = corners @ np.asarray(axis, float)
    return float((p.max() - p.min()) / 2.0)


def anchor_axes_extents(scene: Scene, row: int, toward: np.ndarray) -> tuple[np.ndarray, float, float, float, float]:
    """Anchor box in a frame whose +front axis is ``toward`` (unit xy).

    Returns (centre xy, centre offset along front, centre offset along obs-left, half extent along front,
    half extent along obs-left) where obs-left = the left of an observer standing in front (on the
    ``toward`` side) and facing the anchor: (toward_y, -toward_x).
    """
    f = unit(np.asarray(toward, float)[:2])
    left = np.array([f[1], -f[0]])
    corners = scene_corners(scene)[row, :4, :2]
    pf, pl = corners @ f, corners @ left
    return scene.centers[row, :2], float(pf.mean()), float(pl.mean()), float((pf.max() - pf.min()) / 2), float(
        (pl.max() - pl.min()) / 2
    )


def sample_footprints(scene: Scene, rows: ArrayLike, n: int = 6, box: str = "aabb") -> np.ndarray:
    """(K, n*n, 2) grid sample points over each object's footprint (``box`` 'aabb' or 'obb')."""
    rows = np.asarray(rows, dtype=np.int64)
    g = (np.arange(n) + 0.5) / n - 0.5  # cell centres in (-0.5, 0.5)
    gx, gy = np.meshgrid(g, g, indexing="ij")
    grid = np.stack([gx.ravel(), gy.ravel()], -1)  # (n*n, 2)
    if box == "aabb":
        c = scene.aabb_center[rows, :2]
        s = scene.aabb_size[rows, :2]
        return c[:, None, :] + grid[None] * s[:, None, :]
    if box == "obb":
        size = scene.obb_size[rows].copy()
        size[:, 2] = 0.0
        local = grid[None] * size[:, None, :2]
        return to_world(local, scene.obb_center[rows, None, :2], scene.obb_heading[rows, None])
    raise ValueError(f"unknown box kind {box!r}")


SIDES = ("front", "back", "left", "right")


def side_axis_coords(side: str, pf: np.ndarray, pl: np.ndarray, hf: float, hl: float) -> tuple[np.ndarray, np.ndarray, float, float]:
    """For a side: (u = distance beyond that face, v = lateral offset, face half-width, extent along the side axis)."""
    if side == "front":
        return pf - hf, pl, hl, 2 * hf
    if side == "back":
        return -pf - hf, pl, hl, 2 * hf
    if side == "left":
        return pl - hl, pf, hf, 2 * hl
    if side == "right":
        return -pl - hl, pf, hf, 2 * hl
    raise ValueError(f"unknown side {side!r}; expected one of {SIDES}")


def in_sector(u: np.ndarray, v: np.ndarray, half_width: float, extent: float, max_depth: float | None = None) -> np.ndarray:
    """Sr3D sector membership: beyond the face, widening by tan(10 deg) up to min(2*extent, 1) m, then a 4 m strip."""
    near = max(min(2.0 * extent, SECTOR_MAX_NEAR_DEPTH), SECTOR_MIN_NEAR_DEPTH)
    depth = near + SECTOR_STRIP_DEPTH if max_depth is None else max(min(near + SECTOR_STRIP_DEPTH, max_depth), 0.0)
    width = half_width + SECTOR_WIDEN_TAN * np.clip(u, 0.0, near)
    return (u > 1e-9) & (u <= depth) & (np.abs(v) <= width)

