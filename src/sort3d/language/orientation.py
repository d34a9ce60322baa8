"""Objects' own facing: "the chair facing the tv", "with its back to the window".

A scene gives an object's front direction only when it knows one (``scene.fronts``; ScanNet scans do
not). Otherwise the front is estimated from how rooms are furnished:

- a seat (chair, stool, sofa, bench ...) faces the table-like object it stands at: the direction to
  the nearest point of the closest table / desk / counter footprint within ``SEAT_TABLE_GAP`` metres;
- a table / desk / counter faces the nearest seat within ``SEAT_TABLE_GAP`` of its footprint (the side
  of its box that seat is at), a desk screen (monitor, computer, laptop, keyboard) the nearest seat within ``SCREEN_SEAT_GAP``
  metres (the chair at its desk);
- every other object faces the side of its box with the most open floor just outside it (free-space
  points within ``OPEN_SIDE_BAND`` metres, per metre of that side; a cabinet or bookshelf against a wall
  faces away from it), the room centre breaking near ties; a bed faces along its length (its foot: the
  short end with more open floor); a seat with no table near it, and any object
  without free space around it, faces the room centre.

"X facing Y" then scores each candidate X by the cosine between its front and the direction to the
nearest footprint point of the closest instance of Y (a little less for far ones); "with its back to Y" uses the opposite direction.
When every candidate faces the anchor ("the chair facing the table" among the chairs at that table) the
facing says nothing and the compiler keeps the positional reading (in front of the anchor). The
estimates are computed once per scene and cached on it.
"""

from __future__ import annotations

import numpy as np

from ..scene.geometry import rot2
from ..scene.model import Scene, Slot
from ..scene.observer import default_viewer, room_centre

__all__ = ["BACK_TO_GAP", "FACING_HALF_ANGLE_DEG", "OPEN_SIDE_BAND", "SCREEN_SEAT_GAP", "SEAT_TABLE_GAP", "estimated_fronts", "facing_order", "has_known_fronts",
           "is_seat", "is_table_like", "side_facing_object", "viewer_facing_order"]

SEAT_TABLE_GAP = 1.2  # metres between a seat's centre and a table's footprint for the seat to face it
SCREEN_SEAT_GAP = 2.0  # metres between a screen's centre and a seat's centre for the screen to face it
OPEN_SIDE_BAND = 0.8  # metres outside a box side in which free-space points count as open floor there
_CENTRE_WEIGHT = 0.25  # weight of the direction to the room centre against the open-floor share
_SCREEN_WORDS = {"monitor", "computer", "screen", "display", "laptop", "keyboard"}  # used from the seat at hand
_HEAD_AT_WALL_WORDS = {"bed"}  # long objects whose front is a short end (the head stands at a wall)
FACING_HALF_ANGLE_DEG = 45.0  # an object faces an anchor within this angle of its front
_DISTANCE_PENALTY = 0.03  # score lost per metre to the anchor (the nearer of two well-faced anchors wins)
_FRONT_DISTANCE_PENALTY = 0.15  # score lost per metre from the anchor for "in front of / behind" its own front
_ANCHOR_RANK_PENALTY = 0.01  # score lost per place down the anchors' ranking
BACK_TO_GAP = 1.2  # metres from a centre to the anchor's footprint for "with its back to" it (it stands at it)
_BACK_DISTANCE_PENALTY = 0.3  # score lost per metre for "with its back to": the anchor is just behind it
_SEAT_WORDS = {"chair", "stool", "sofa", "couch", "bench", "seat", "armchair", "recliner", "loveseat", "ottoman"}
_TABLE_WORDS = {"table", "desk", "counter", "island", "bar", "workbench", "nightstand"}
_FRONTS: Slot[dict[str, np.ndarray]] = Slot("estimated object fronts", uses_free_space=True)


def _is(label: str, words: set[str]) -> bool:
    return bool(set(label.lower().replace("_", " ").split()) & words)


def has_known_fronts(scene: Scene, ids: list[int]) -> bool:
    """Does the scene give all these objects a front direction?"""
    f = np.asarray(scene.fronts, float)[scene.indices(ids)]
    return bool(len(ids)) and bool(np.all(np.isfinite(f)))


def is_seat(scene: Scene, ids: list[int]) -> bool:
    """Are these objects seats (whose estimated front is the table they stand at)?"""
    return bool(ids) and all(_is(scene.label_of(i), _SEAT_WORDS) for i in ids)


def is_table_like(scene: Scene, ids: list[int]) -> bool:
    """Are these objects tables / desks / counters (what seats are estimated to face)?"""
    return bool(ids) and all(_is(scene.label_of(i), _TABLE_WORDS) for i in ids)


def estimated_fronts(scene: Scene) -> np.ndarray:
    """(N, 2) unit xy front per object: the scene's own where known, else the estimate above."""
    memo = scene.cache.slot(_FRONTS, dict)
    got = memo.get("fronts")
    if got is not None:
        return got
    n = scene.n
    centres = scene.centers[:, :2]
    fronts = np.asarray(scene.fronts, float).copy()
    known = np.all(np.isfinite(fronts), axis=1) & (np.hypot(fronts[:, 0], fronts[:, 1]) > 1e-6)
    toward = room_centre(scene)[None, :] - centres
    tables = np.array([k for k in range(n) if _is(scene.labels[k], _TABLE_WORDS)
                       and not _is(scene.labels[k], _SEAT_WORDS)], dtype=np.int64)
    if len(tables):
        lo, hi = scene.aabb_min[tables, :2], scene.aabb_max[tables, :2]
        for k in range(n):
            if known[k] or not _is(scene.labels[k], _SEAT_WORDS):
                continue
            nearest = np.clip(centres[k][None, :], lo, hi)  # closest footprint point of each table
            gap = np.hypot(*(nearest - centres[k]).T)
            j = int(np.argmin(gap))
            if gap[j] > SEAT_TABLE_GAP:
                continue
            d = nearest[j] - centres[k] if gap[j] > 0.05 else centres[tables[j]] - centres[k]
            if np.hypot(*d) > 1e-6:
                toward[k] = d
    seats = np.array([k for k in range(n) if _is(scene.labels[k], _SEAT_WORDS)], dtype=np.int64)
    for k in range(n):
        if known[k] or _is(scene.labels[k], _SEAT_WORDS):
            continue
        if len(seats) and _is(scene.labels[k], _TABLE_WORDS):
            # a desk / table faces the seat at it (its nearest side to the nearest seat within the gap)
            lo, hi = scene.aabb_min[k, :2], scene.aabb_max[k, :2]
            d = centres[seats] - np.clip(centres[seats], lo, hi)
            gap = np.hypot(d[:, 0], d[:, 1])
            j = int(np.argmin(gap))
            if 1e-6 < gap[j] <= SEAT_TABLE_GAP:
                toward[k] = _box_side_toward(scene, k, d[j])
                continue
        if len(seats) and _is(scene.labels[k], _SCREEN_WORDS):
            d = centres[seats] - centres[k]
            dist = np.hypot(d[:, 0], d[:, 1])
            j = int(np.argmin(dist))
            if 1e-6 < dist[j] <= SCREEN_SEAT_GAP:
                toward[k] = d[j]
                continue
        side = _open_side(scene, k, toward[k], ends_only=_is(scene.labels[k], _HEAD_AT_WALL_WORDS))
        if side is not None:
            toward[k] = side
    norm = np.hypot(toward[:, 0], toward[:, 1])
    est = np.where(norm[:, None] > 1e-6, toward / np.maximum(norm, 1e-9)[:, None], np.array([0.0, 1.0]))
    fronts[~known] = est[~known]
    memo["fronts"] = fronts
    return fronts


def _box_axes(scene: Scene, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Object ``k``'s box axes (2, 2; rows = local x, y; oriented when known) and half extents (2,)."""
    has_obb = scene.obb_size is not None and bool(scene.has_obb[k]) and bool(np.all(np.isfinite(scene.obb_size[k, :2])))
    h = float(scene.obb_heading[k]) if has_obb and np.isfinite(scene.obb_heading[k]) else 0.0
    half = (scene.obb_size[k, :2] if has_obb else scene.aabb_max[k, :2] - scene.aabb_min[k, :2]) / 2.0
    return rot2(h).T, half


def _box_side_toward(scene: Scene, k: int, d: np.ndarray) -> np.ndarray:
    """The outward normal of object ``k``'s box side that direction ``d`` leaves through."""
    axes, _ = _box_axes(scene, k)
    dirs = np.array([axes[0], -axes[0], axes[1], -axes[1]])
    return dirs[int(np.argmax(dirs @ d))]


def _open_side(scene: Scene, k: int, to_centre: np.ndarray, ends_only: bool = False) -> np.ndarray | None:
    """The outward unit normal of the side of object ``k``'s box (oriented when known) with the most
    free-space points within ``OPEN_SIDE_BAND`` outside it per metre of side, the direction to the room
    centre (``to_centre``) weighing in (``ends_only``: of the two short ends); None without free space
    next to any side."""
    fs = scene.free_space
    if fs is None or not len(fs):
        return None
    axes, half = _box_axes(scene, k)
    local = (np.asarray(fs, float)[:, :2] - scene.centers[k, :2]) @ axes.T  # (M, 2)
    dirs = np.array([axes[0], -axes[0], axes[1], -axes[1]])
    along = np.array([0, 0, 1, 1])
    sign = np.array([1.0, -1.0, 1.0, -1.0])
    out = sign[None, :] * local[:, along] - half[along][None, :]  # (M, 4) distance outside each side
    lateral = np.abs(local[:, 1 - along]) <= half[1 - along][None, :]
    counts = ((out > 0.0) & (out < OPEN_SIDE_BAND) & lateral).sum(axis=0) / np.maximum(2.0 * half[1 - along], 0.2)
    if ends_only:
        counts = counts * (half[along] >= half[1 - along])  # the sides across the long axis
    if counts.max() <= 0:
        return None
    c = to_centre / max(float(np.hypot(*to_centre)), 1e-9)
    return dirs[int(np.argmax(counts / counts.max() + _CENTRE_WEIGHT * (dirs @ c)))]


def facing_order(scene: Scene, target_ids: list[int], anchor_ids: list[int], away: bool = False
                 ) -> tuple[list[int], int]:
    """The candidates best facing (``away``: turning their back to) any of the anchors, best first, and how
    many of them face it within ``FACING_HALF_ANGLE_DEG``."""
    if not target_ids or not anchor_ids:
        return list(target_ids), 0
    fronts = estimated_fronts(scene)
    t_rows = scene.indices(target_ids)
    a_rows = scene.indices(anchor_ids)
    f = fronts[t_rows] * (-1.0 if away else 1.0)  # (T, 2)
    c = scene.centers[t_rows, :2][:, None, :]
    # toward the anchor's nearest footprint point (a long wall or bed is faced along its whole side)
    nearest = np.clip(c, scene.aabb_min[a_rows, :2][None], scene.aabb_max[a_rows, :2][None])  # (T, A, 2)
    inside = np.hypot(*(nearest - c).transpose(2, 0, 1)) < 0.05
    nearest = np.where(inside[..., None], scene.centers[a_rows, :2][None], nearest)
    d = nearest - c  # (T, A, 2)
    dist = np.hypot(d[..., 0], d[..., 1])
    cos = np.einsum("tad,td->ta", d, f) / np.maximum(dist, 1e-6)
    penalty = _BACK_DISTANCE_PENALTY if away else _DISTANCE_PENALTY
    score = np.where(dist > 1e-6, cos - penalty * dist, -np.inf).max(axis=1)
    order = np.argsort(-score, kind="stable")
    faced = (cos >= np.cos(np.deg2rad(FACING_HALF_ANGLE_DEG))) & (dist > 1e-6)
    if away:
        faced &= dist <= BACK_TO_GAP  # "with its back to the wall": the wall is right behind it
    held = int(faced.any(axis=1).sum())
    return [int(target_ids[k]) for k in order], held


def front_side_order(scene: Scene, target_ids: list[int], anchor_ids: list[int], behind: bool = False
                     ) -> tuple[list[int], int]:
    """"The table in front of the couch", "the cabinet behind the stove": the candidates ranked by the cosine
    between the anchor's own front (estimated; ``behind``: its back) and the direction from the anchor's
    nearest footprint point to them, nearer ones and ones at the better-ranked anchors (``anchor_ids`` in
    ranked order, e.g. by colour) first among equals; best first, and how many lie within
    ``FACING_HALF_ANGLE_DEG`` of it."""
    if not target_ids or not anchor_ids:
        return list(target_ids), 0
    fronts = estimated_fronts(scene)
    t_rows = scene.indices(target_ids)
    a_rows = scene.indices(anchor_ids)
    f = fronts[a_rows] * (-1.0 if behind else 1.0)  # (A, 2)
    c = scene.centers[t_rows, :2][:, None, :]
    nearest = np.clip(c, scene.aabb_min[a_rows, :2][None], scene.aabb_max[a_rows, :2][None])  # (T, A, 2)
    d = c - nearest
    dist = np.hypot(d[..., 0], d[..., 1])
    d = np.where(dist[..., None] < 0.05, c - scene.centers[a_rows, :2][None], d)
    norm = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1e-6)
    cos = np.einsum("tad,ad->ta", d, f) / norm
    rank = _ANCHOR_RANK_PENALTY * np.arange(len(a_rows))[None, :]  # the anchors in their ranked order
    score = (cos - _FRONT_DISTANCE_PENALTY * dist - rank).max(axis=1)
    order = np.argsort(-score, kind="stable")
    held = int((cos.max(axis=1) >= np.cos(np.deg2rad(FACING_HALF_ANGLE_DEG))).sum())
    return [int(target_ids[k]) for k in order], held


def viewer_facing_order(scene: Scene, target_ids: list[int], away: bool = False, side: str | None = None
                        ) -> tuple[list[int], int]:
    """"It is facing the viewer" / "this chair is facing away": the candidates ranked by the cosine between
    their front (known or estimated) and the direction to the default observer of the candidates (``away``:
    from it; ``side``: along the observer's left / right vector, or a diagonal such as ``"up_right"`` with
    up = the observer's forward), best first, and how many face that way
    (cosine > 0)."""
    if len(target_ids) < 2:
        return list(target_ids), len(target_ids)
    rows = scene.indices(target_ids)
    viewer = default_viewer(scene, rows)
    f = estimated_fronts(scene)[rows] * (-1.0 if away else 1.0)
    if side is not None:
        # "facing left / right": the front along the viewer's left / right vector; "up and right": along the
        # diagonal of the viewer's forward (up, away from the viewer) / backward (down) and right / left vectors
        v = np.zeros(2)
        for part in side.split("_"):
            v += {"right": viewer.right, "left": viewer.left, "up": viewer.forward, "down": -viewer.forward}[part]
        cos = f @ (v / max(float(np.hypot(*v)), 1e-9))
    else:
        d = viewer.position[None, :] - scene.centers[rows, :2]
        cos = np.einsum("td,td->t", d, f) / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-6)
    order = np.lexsort((np.asarray(target_ids), -np.round(cos, 9)))
    held = int((cos > 0.0).sum())
    return [int(target_ids[k]) for k in order], held


def side_facing_object(scene: Scene, rows: np.ndarray, side: str) -> int | None:
    """"With the closet on your right": the object an observer at the room centre faces when the closet
    is on that side of them (the one nearest to that heading, at least 1 m away); None when none is."""
    c = room_centre(scene)
    u = scene.centers[np.asarray(rows, dtype=np.int64), :2].mean(axis=0) - c
    if np.hypot(*u) < 1e-6:
        return None
    u = u / np.hypot(*u)
    # right = (f_y, -f_x): the object on the right means f = u turned 90 degrees to the left, and vice versa
    fwd = np.array([-u[1], u[0]]) if side == "right" else np.array([u[1], -u[0]])
    d = scene.centers[:, :2] - c
    dist = np.hypot(d[:, 0], d[:, 1])
    cos = (d @ fwd) / np.maximum(dist, 1e-9)
    big = np.prod(scene.aabb_max[:, :2] - scene.aabb_min[:, :2], axis=1)
    lo, hi = scene.extent()
    room_area = float(np.prod((hi - lo)[:2])) or 1.0
    ok = (dist >= 1.0) & (big < 0.25 * room_area) & (cos > np.cos(np.deg2rad(30.0)))
    ok[np.asarray(rows, dtype=np.int64)] = False
    if not ok.any():
        return None
    k = int(np.argmax(np.where(ok, cos, -np.inf)))
    return int(scene.ids[k])
