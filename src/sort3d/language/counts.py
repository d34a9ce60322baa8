"""Counted relations to other members of the target's own class: "there are two other monitors to the right
of it", "it is behind three other bookshelves", "with one chair to the right of it", "between two other
chairs", "next to the other three pillows", "the picture above another picture", "the box under another box".

The anchor is the target's own class, so every candidate is also an anchor; the relation is read against
each candidate's *own neighbours*, not against the whole class (the whole class's left-to-right order says
nothing of "two others to its right" when the room holds twenty chairs in four rows):

- *a side with a count* ("N others to the right / left / in front / behind"): the candidate's ``N`` nearest
  other members (centre distance on the floor) all lie on that side of it (beyond ``SIDE_EPS``) — it is the
  end of a group of ``N + 1``; along the viewer's left-right or front-back axis, given as one coordinate
  per object by the caller (the view tools' own orderings, so the viewpoint is the one the sentence says);
- *between N = 2 others*: its two nearest other members lie on opposite sides of it (their directions from
  it are more than 90 degrees apart);
- *near N others* ("next to the other three pillows"): its ``N``-th nearest other member is within
  ``NEAR_GAP`` (box surface distance), ranked by that gap;
- *vertical* ("above / on top of / under another X", "above it is another white pillow"): the members stacked
  with it — footprints overlapping on the floor — that are lower (higher) than it by ``STACK_FRACTION`` of the
  smaller height; with a count exactly that many, without one at least one.

Every function returns the candidates best first and how many of them hold (0: the reading says nothing
here and the compiler keeps its whole-class reading). Holders are ranked tightest first (the group standing
closest together, the nearest stacked neighbour).
"""

from __future__ import annotations

import numpy as np

from ..scene.geometry import pairwise_aabb_distance, pairwise_box_distance, pairwise_center_distance
from ..scene.model import Scene

__all__ = ["NEAR_GAP", "SIDE_EPS", "STACK_FRACTION", "between_order", "near_count_order", "side_count_order",
           "stack_order"]

SIDE_EPS = 0.05  # metres: a neighbour counts as on a side when it is at least this far along the axis
NEAR_GAP = 1.0  # metres (box surface gap) within which the N-th nearest other member is "next to" it
STACK_FRACTION = 0.3  # a stacked member is above / below when its centre is this share of the smaller height off
STACK_XY_GAP = 0.05  # metres: footprints this close on the floor count as overlapping (one stack / column)


def _nearest(scene: Scene, c_rows: np.ndarray, g_rows: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(C, k) indices into ``g_rows`` of each candidate's ``k`` nearest other members (floor centre
    distance) and their distances; inf where the group has fewer than ``k`` others."""
    d = pairwise_center_distance(scene, c_rows, g_rows, dims=2)
    d = np.where(c_rows[:, None] == g_rows[None, :], np.inf, d)
    k = min(k, d.shape[1])
    idx = np.argsort(d, axis=1, kind="stable")[:, :k]
    return idx, np.take_along_axis(d, idx, axis=1)


def _ranked(ids: list[int], holds: np.ndarray, key: np.ndarray) -> tuple[list[int], int]:
    """Holders first, each part by ``key`` ascending (stable: ties keep the input order)."""
    order = np.lexsort((key, ~holds))
    return [ids[k] for k in order], int(holds.sum())


def side_count_order(scene: Scene, cand_ids: list[int], group_ids: list[int], coord: dict[int, float],
                     n: int, sign: int, total: int | None = None) -> tuple[list[int], int]:
    """"N others to its right" (``sign`` +1: the others' ``coord`` is larger) or left (-1): the candidates
    whose ``n`` nearest other members all lie on that side. With counts on both sides ("two chairs to the
    right, and one to the left") ``total`` is their sum: exactly ``n`` of its ``total`` nearest are on this
    side."""
    k = max(n, total or n)
    c_rows, g_rows = scene.indices(cand_ids), scene.indices(group_ids)
    idx, dist = _nearest(scene, c_rows, g_rows, k)
    if idx.shape[1] < k:
        return cand_ids, 0
    cc = np.array([coord[i] for i in cand_ids])
    gc = np.array([coord[i] for i in group_ids])
    off = sign * (gc[idx] - cc[:, None])  # (C, n) how far each neighbour lies on the said side
    on_side = (off > SIDE_EPS).sum(axis=1)
    holds = (on_side == n) & np.isfinite(dist).all(axis=1)
    # non-holders: nearer the said count on the side first, then the tighter group
    key = dist.sum(axis=1) + 1e3 * np.abs(n - on_side)
    return _ranked(cand_ids, holds, np.where(np.isfinite(key), key, 1e9))


def between_order(scene: Scene, cand_ids: list[int], group_ids: list[int]) -> tuple[list[int], int]:
    """"between two other chairs": the candidates whose two nearest other members lie on opposite sides."""
    c_rows, g_rows = scene.indices(cand_ids), scene.indices(group_ids)
    idx, dist = _nearest(scene, c_rows, g_rows, 2)
    if idx.shape[1] < 2:
        return cand_ids, 0
    c = scene.centers[c_rows, :2]
    g = scene.centers[g_rows, :2]
    v1, v2 = g[idx[:, 0]] - c, g[idx[:, 1]] - c
    cos = (v1 * v2).sum(axis=1) / np.maximum(np.linalg.norm(v1, axis=1) * np.linalg.norm(v2, axis=1), 1e-9)
    holds = (cos < 0.0) & np.isfinite(dist).all(axis=1)
    key = np.where(np.isfinite(dist.sum(axis=1)), dist.sum(axis=1), 1e9) + cos  # straighter, tighter first
    return _ranked(cand_ids, holds, key)


def near_count_order(scene: Scene, cand_ids: list[int], group_ids: list[int], n: int) -> tuple[list[int], int]:
    """"next to the other three pillows": the candidates whose ``n``-th nearest other member (box gap) is
    within ``NEAR_GAP``, the smallest such gap first."""
    c_rows, g_rows = scene.indices(cand_ids), scene.indices(group_ids)
    gap = pairwise_box_distance(scene, c_rows, g_rows)
    gap = np.where(c_rows[:, None] == g_rows[None, :], np.inf, gap)
    if gap.shape[1] - 1 < n:
        return cand_ids, 0
    kth = np.sort(gap, axis=1)[:, n - 1]
    holds = kth <= NEAR_GAP
    return _ranked(cand_ids, holds, np.where(np.isfinite(kth), kth, 1e9))


def stack_order(scene: Scene, cand_ids: list[int], group_ids: list[int], others_below: bool,
                n: int | None) -> tuple[list[int], int]:
    """"above / on top of another box" (``others_below``), "under another box": the candidates with other
    members stacked under (over) them — footprints overlapping on the floor, centres apart by
    ``STACK_FRACTION`` of the smaller height — exactly ``n`` of them when a count is said, else at least one;
    the nearest stacked neighbour first."""
    c_rows, g_rows = scene.indices(cand_ids), scene.indices(group_ids)
    xy_gap = pairwise_aabb_distance(scene, c_rows, g_rows, dims=slice(0, 2))
    zc = scene.centers[:, 2]
    h = scene.aabb_size[:, 2]
    dz = zc[g_rows][None, :] - zc[c_rows][:, None]  # (C, G) > 0: the member is higher
    if others_below:
        dz = -dz
    thr = STACK_FRACTION * np.minimum(h[c_rows][:, None], h[g_rows][None, :])
    stacked = (xy_gap <= STACK_XY_GAP) & (dz > thr) & (c_rows[:, None] != g_rows[None, :])
    count = stacked.sum(axis=1)
    holds = count == n if n else count >= 1
    nearest = np.where(stacked, dz, np.inf).min(axis=1, initial=np.inf)
    miss = np.abs(count - n) if n else (count == 0).astype(int)
    key = np.where(np.isfinite(nearest), nearest, 1e3) + 1e3 * miss
    return _ranked(cand_ids, holds, key)
