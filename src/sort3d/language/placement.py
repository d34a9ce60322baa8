"""Where an object stands against another one's footprint: "at the end of the table", "at the long side of
the table", "pushed in / tucked under the desk", "pulled out from the table".

These phrases name a part of the anchor's footprint (its short ends, its long sides) or how far the object
reaches into it, not only nearness. Each is read in the anchor's own box frame (the oriented box when the
scene has one, its long axis as the length):

- *end* ("at the end / head / foot of", "on the short side of"): the object is beyond one of the anchor's
  short ends rather than beside a long side — its excess past the length is larger than its excess past the
  width — and within ``NEAR_GAP`` of the footprint;
- *long side* ("at the long side of"): the opposite;
- *tucked* ("pushed in", "tucked under", "pulled into", "pulled up to"): the object's centre is at most
  ``TUCKED_DEPTH`` outside the anchor's footprint (a chair pushed under a table has its centre at or inside
  the table's edge; a pulled-out one stands half a chair further out);
- *pulled out* ("pulled out from", "pushed away from", "pulled back from"): among the objects within
  ``NEAR_GAP`` of the anchor, the ones whose centres are farthest out.

- *a side named by another object* ("on the side of the table by the window", "on the same side of the table
  as the podium", "the side of the desk facing the door"; "the far / near side of the table" from the
  viewer): the object is beside the face of the anchor's box that the other object lies off (the face is
  the one whose half extent the offset exceeds the most, in units of that half extent), within ``NEAR_GAP``;
- *middle* ("in the middle / center of the table", of an elongated anchor): the objects within ``NEAR_GAP``
  of it whose centre lies in the middle third of its length (``MIDDLE_SHARE``), nearest the middle of its
  long axis first (a chair at the middle of a long side, a cup at the centre of the top).

An anchor whose footprint is about square (``MIN_ELONGATION``) has no ends: the compiler then keeps the plain
"near" reading. Every function returns the candidates best first and how many of them hold.
"""

from __future__ import annotations

import numpy as np

from ..scene.geometry import to_box_local_xy, to_world
from ..scene.model import Scene

__all__ = ["MIN_ELONGATION", "NEAR_GAP", "MIDDLE_SHARE", "TUCKED_DEPTH", "end_order", "middle_order", "nearest_footprint_points", "side_order", "tucked_order"]

NEAR_GAP = 0.8  # metres between an object's footprint and the anchor's for "at the end of" to hold
TUCKED_DEPTH = 0.2  # metres: a tucked-in object's centre is at most this far outside the anchor's footprint
MIN_ELONGATION = 1.25  # length / width below which a footprint has no ends
MIDDLE_SHARE = 1.0 / 3.0  # "in the middle of the table": within the middle third of its length


def _long_short(scene: Scene, t_rows: np.ndarray, a_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, A) signed offsets of the targets' centres along each anchor's long axis and across it, in the
    anchor's box frame."""
    x, y = to_box_local_xy(scene.centers[t_rows, 0][:, None], scene.centers[t_rows, 1][:, None],
                           scene.obb_center[a_rows, :2][None], scene.obb_heading[a_rows][None])
    long_x = (scene.obb_size[a_rows, 0] >= scene.obb_size[a_rows, 1])[None]
    return np.where(long_x, x, y), np.where(long_x, y, x)


def _local(scene: Scene, t_rows: np.ndarray, a_rows: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Targets in each anchor's box frame: (T, A) |offset along the long axis|, |offset across it|,
    the half length and half width (A,), and (T, A) footprint gaps along and across (negative inside)."""
    along, across = _long_short(scene, t_rows, a_rows)
    u, v = np.abs(along), np.abs(across)
    sx, sy = scene.obb_size[a_rows, 0] / 2.0, scene.obb_size[a_rows, 1] / 2.0
    hl, hw = np.maximum(sx, sy), np.minimum(sx, sy)
    # the target's own half extents shrink the gaps (a chair's centre is half a chair away from its edge)
    t_half = np.minimum(scene.obb_size[t_rows, 0], scene.obb_size[t_rows, 1])[:, None] / 2.0
    return u, v, hl, hw, u - hl[None] - t_half, v - hw[None] - t_half


def _head_sign(scene: Scene, a_rows: np.ndarray) -> np.ndarray:
    """(A,) +1 / -1: which end of each anchor's long axis is its head — the end nearer the room's boundary
    (a bed stands with its head against a wall)."""
    lo, hi = scene.extent()
    h = scene.obb_heading[a_rows]
    sx, sy = scene.obb_size[a_rows, 0] / 2.0, scene.obb_size[a_rows, 1] / 2.0
    axis = np.where((sx >= sy)[:, None], np.stack([np.cos(h), np.sin(h)], 1), np.stack([-np.sin(h), np.cos(h)], 1))
    hl = np.maximum(sx, sy)[:, None]
    c = scene.obb_center[a_rows, :2]

    def to_boundary(p: np.ndarray) -> np.ndarray:
        return np.minimum(p - lo[:2], hi[:2] - p).min(axis=1)

    return np.where(to_boundary(c + hl * axis) <= to_boundary(c - hl * axis), 1.0, -1.0)


def end_order(scene: Scene, target_ids: list[int], anchor_ids: list[int], side: str = "end",
              which: str | None = None) -> tuple[list[int], int] | None:
    """Candidates at the short ends (``side="end"``) or the long sides (``"long"``) of the anchors, best first,
    and how many hold; None when no anchor is elongated enough to have ends. ``which="head"`` / ``"foot"``
    keeps only the end nearer to / farther from the room's boundary ("the foot of the bed")."""
    t_rows, a_rows = scene.indices(target_ids), scene.indices(anchor_ids)
    if not len(t_rows) or not len(a_rows):
        return None
    u, v, hl, hw, along, across = _local(scene, t_rows, a_rows)
    elongated = hl >= MIN_ELONGATION * np.maximum(hw, 1e-6)
    if not elongated.any():
        return None
    gap = np.hypot(np.maximum(along, 0.0), np.maximum(across, 0.0))  # (T, A) footprint to footprint, about
    excess = along - across if side == "end" else across - along
    ok = elongated[None] & (gap <= NEAR_GAP) & (excess > 0)
    if which in {"head", "foot"} and side == "end":
        ok &= _end_sign(scene, t_rows, a_rows) == _head_sign(scene, a_rows)[None] * (1.0 if which == "head" else -1.0)
    # per target: its best anchor (holding first, then the nearest)
    score = np.where(ok, 1.0 + excess - 0.5 * gap, -gap)
    score = np.where(elongated[None], score, -np.inf)
    best = score.max(axis=1)
    order = np.argsort(-best, kind="stable")
    held = int(ok.any(axis=1).sum())
    return [int(target_ids[k]) for k in order], held


def _end_sign(scene: Scene, t_rows: np.ndarray, a_rows: np.ndarray) -> np.ndarray:
    """(T, A) +1 / -1: on which half of each anchor's long axis each target's centre lies."""
    return np.where(_long_short(scene, t_rows, a_rows)[0] >= 0, 1.0, -1.0)


def tucked_order(scene: Scene, target_ids: list[int], anchor_ids: list[int], out: bool = False
                 ) -> tuple[list[int], int] | None:
    """Candidates pushed in under the anchors (``out``: pulled out from them), best first, and how many hold."""
    t_rows, a_rows = scene.indices(target_ids), scene.indices(anchor_ids)
    if not len(t_rows) or not len(a_rows):
        return None
    u, v, hl, hw, _, _ = _local(scene, t_rows, a_rows)
    du, dv = u - hl[None], v - hw[None]
    # signed distance of the target's centre to the anchor's footprint rectangle (negative inside)
    sd = np.where((du <= 0) & (dv <= 0), np.maximum(du, dv), np.hypot(np.maximum(du, 0), np.maximum(dv, 0)))
    depth = sd.min(axis=1)  # (T,) at the anchor it reaches furthest into
    if not out:
        order = np.argsort(depth, kind="stable")
        held = int((depth <= TUCKED_DEPTH).sum())
    else:
        t_half = np.maximum(scene.obb_size[t_rows, 0], scene.obb_size[t_rows, 1]) / 2.0
        near = depth - t_half <= NEAR_GAP
        key = np.where(near, -depth, np.inf)
        order = np.argsort(key, kind="stable")
        held = int((near & (depth > TUCKED_DEPTH)).sum())
    return [int(target_ids[k]) for k in order], held


def _faces(x: np.ndarray, y: np.ndarray, hx: np.ndarray, hy: np.ndarray) -> np.ndarray:
    """Which face of each box a point lies off, from its box-frame offsets (x, y) and the box's half extents:
    0 / 1 = the +x / -x face, 2 / 3 = the +y / -y face; the axis whose half extent the offset exceeds the most
    (relative to it) names the face."""
    nx, ny = np.abs(x) / np.maximum(hx, 1e-6), np.abs(y) / np.maximum(hy, 1e-6)
    return np.where(nx >= ny, np.where(x >= 0, 0, 1), np.where(y >= 0, 2, 3))


def side_order(scene: Scene, target_ids: list[int], anchor_ids: list[int], ref_xy: np.ndarray | None = None,
               opposite: bool = False, direction: np.ndarray | None = None) -> tuple[list[int], int] | None:
    """Candidates beside one face of their nearest anchor, best first, and how many hold; None when there is
    nothing to compare. The face is the one the reference point nearest that anchor lies off (``ref_xy``,
    (R, 2)), else the one whose outward normal is nearest ``direction`` (a world xy vector: the viewer's left
    for "the left side of the table"); ``opposite``: the face across from it ("the far side of the table from
    the door"). A candidate inside the anchor's footprint (a pillow on the bed) holds on that face's half."""
    t_rows, a_rows = scene.indices(target_ids), scene.indices(anchor_ids)
    if not len(t_rows) or not len(a_rows) or (ref_xy is None) == (direction is None):
        return None
    ac, ah = scene.obb_center[a_rows, :2], scene.obb_heading[a_rows]
    hx, hy = scene.obb_size[a_rows, 0] / 2.0, scene.obb_size[a_rows, 1] / 2.0
    x, y = to_box_local_xy(scene.centers[t_rows, 0][:, None], scene.centers[t_rows, 1][:, None], ac[None], ah[None])
    t_half = np.minimum(scene.obb_size[t_rows, 0], scene.obb_size[t_rows, 1])[:, None] / 2.0
    gap = np.hypot(np.maximum(np.abs(x) - hx[None] - t_half, 0.0), np.maximum(np.abs(y) - hy[None] - t_half, 0.0))
    if direction is not None:
        d = np.asarray(direction, dtype=float).reshape(2)
        dx, dy = to_box_local_xy(d[0], d[1], np.zeros(2), ah)  # (A,) the direction in each anchor's frame
        face = _faces(dx, dy, np.ones_like(dx), np.ones_like(dy))
        valid = np.ones(len(a_rows), dtype=bool)
    else:
        ref = np.asarray(ref_xy, dtype=float).reshape(-1, 2)
        if not len(ref):
            return None
        rx, ry = to_box_local_xy(ref[:, 0][:, None], ref[:, 1][:, None], ac[None], ah[None])  # (R, A)
        r_in = (np.abs(rx) <= hx[None]) & (np.abs(ry) <= hy[None])
        rd = np.where(r_in, np.inf, np.hypot(rx, ry))
        ri = rd.argmin(axis=0)  # per anchor: the reference point nearest it (one outside its footprint)
        cols = np.arange(len(a_rows))
        face = _faces(rx[ri, cols], ry[ri, cols], hx, hy)  # (A,)
        valid = np.isfinite(rd[ri, cols])
        if not valid.any():
            return None
    if opposite:
        face = face ^ 1  # +x <-> -x, +y <-> -y
    ai = gap.argmin(axis=1)  # per target: its nearest anchor
    rows = np.arange(len(t_rows))
    tx, ty, f = x[rows, ai], y[rows, ai], face[ai]
    inside = (np.abs(tx) <= hx[ai]) & (np.abs(ty) <= hy[ai])
    off = np.where(f < 2, tx, ty) * np.where(f % 2 == 0, 1.0, -1.0)  # along the face's outward normal
    on_face = np.where(inside, off > 0, _faces(tx, ty, hx[ai], hy[ai]) == f)
    tg = gap[rows, ai]
    ok = (tg <= NEAR_GAP) & on_face & valid[ai]
    order = np.lexsort((tg, ~ok))
    return [int(target_ids[k]) for k in order], int(ok.sum())


def middle_order(scene: Scene, target_ids: list[int], anchor_ids: list[int]) -> tuple[list[int], int] | None:
    """Candidates within ``NEAR_GAP`` of their nearest elongated anchor, nearest the middle of its long axis first
    (then across it, for objects on top), and how many lie in its middle third; None when no anchor is
    elongated."""
    t_rows, a_rows = scene.indices(target_ids), scene.indices(anchor_ids)
    if not len(t_rows) or not len(a_rows):
        return None
    u, v, hl, hw, along, across = _local(scene, t_rows, a_rows)
    elongated = hl >= MIN_ELONGATION * np.maximum(hw, 1e-6)
    gap = np.hypot(np.maximum(along, 0.0), np.maximum(across, 0.0))
    ai = gap.argmin(axis=1)
    rows = np.arange(len(t_rows))
    near = gap[rows, ai] <= NEAR_GAP
    share = u[rows, ai] / hl[ai]
    cross = v[rows, ai] / np.maximum(hw[ai], 1e-6)
    el = elongated[ai]
    # about square: only what stands on it has a middle ("the cup in the middle of the coffee table")
    inside = (share <= 1.0) & (cross <= 1.0)
    key = np.where(el, share + 0.5 * np.minimum(cross, 1.0), np.hypot(share, cross))
    near &= el | inside
    if not near.any():
        return None
    ok = near & np.where(el, share <= MIDDLE_SHARE, np.hypot(share, cross) <= 0.5)
    order = np.lexsort((np.where(near, key, gap[rows, ai]), ~near, ~ok))
    return [int(target_ids[k]) for k in order], int(ok.sum())


def nearest_footprint_points(scene: Scene, ref_ids: list[int], anchor_ids: list[int]) -> np.ndarray:
    """(R * A, 2) xy: for each reference object and anchor, the point of the reference's footprint (its oriented
    box) nearest the anchor's centre — where a long wall or counter is as seen from the anchor."""
    r_rows, a_rows = scene.indices(ref_ids), scene.indices(anchor_ids)
    rc, rh = scene.obb_center[r_rows, :2], scene.obb_heading[r_rows]
    half = scene.obb_size[r_rows, :2] / 2.0
    ac = scene.obb_center[a_rows, :2]
    lx, ly = to_box_local_xy(ac[None, :, 0], ac[None, :, 1], rc[:, None], rh[:, None])  # (R, A)
    local = np.stack([np.clip(lx, -half[:, None, 0], half[:, None, 0]), np.clip(ly, -half[:, None, 1], half[:, None, 1])], -1)
    return to_world(local, rc[:, None], rh[:, None]).reshape(-1, 2)
