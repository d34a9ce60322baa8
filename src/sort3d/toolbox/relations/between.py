"""Betweenness: ``find_between`` (anchors unordered, given as ids or label phrases).

A target is between two anchors when most of its footprint lies inside the convex hull of the two
anchor footprints (the "corridor" joining them), it shares their height band, and it is not mostly
inside one of the anchors. Of the targets inside the corridor, the ones filling the gap between the two
anchors (a small sum of box gaps to both, against the anchors' own gap) rank first: a nightstand between
the bed and the wall, not a chair somewhere in the large hull a bed and a far wall span. A stacked target (e.g. a shelf between a cabinet below and one above) is
also between. Boxes: the oriented box when present (Sr3D uses the Scan2CAD OBB for this test).
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, Field

from ...scene import geometry as geo
from ...scene.model import Scene
from ..registry import ObjRef, ToolError, ToolResult, register
from ._common import STRICT, name, ranked, resolve_targets_anchors, target_field

OCCUPANCY = 0.5  # share of the target footprint inside the anchors' hull (Sr3D: 0.51)
ANCHOR_OVERLAP_MAX = 0.1  # share of the target footprint inside an anchor footprint (Sr3D: 0.1)
Z_OVERLAP_MIN = 0.2  # z overlap with each anchor as a share of the target height (Sr3D: 0.2)
STACK_IOM = 0.5  # stacked case: footprint overlap with both anchors (IRef-VLA: 0.5)
GAP_FILL_WEIGHT = 0.1  # score per unit of (gap to A + gap to B) / gap between A and B (capped at 2)
MAX_PAIRS = 64  # anchor pairs examined when the anchors are label sets (closest pairs first)
PAIRS_PRUNE_MIN = 4096  # label-set products above this size find the closest pairs with a KD-tree

_A_DOC = (
    "One of the two reference objects (a label phrase or object ids). The order of anchor_a and anchor_b "
    "does not matter; for 'between the two tables' give 'table' for both."
)


class BetweenArgs(BaseModel):
    model_config = STRICT
    target: ObjRef = target_field()
    anchor_a: ObjRef = Field(..., description=_A_DOC)
    anchor_b: ObjRef = Field(..., description=_A_DOC)


def _pairs(scene: Scene, A: np.ndarray, B: np.ndarray, prune: bool | None = None) -> np.ndarray:
    """Unordered anchor pairs (P, 2) of distinct objects, closest pairs first, at most MAX_PAIRS.

    Large label sets (``prune``, default when |A| x |B| > PAIRS_PRUNE_MIN) take the candidate pairs from a KD-tree
    (every pair at most as far apart as the MAX_PAIRS-th closest of a first guess), not the full grid."""
    if prune is None:
        prune = len(A) * len(B) > PAIRS_PRUNE_MIN
    if prune and len(A) and len(B):
        return _pairs_pruned(scene, np.asarray(A, np.int64), np.asarray(B, np.int64))
    pa, pb = np.meshgrid(A, B, indexing="ij")
    pa, pb = pa.ravel(), pb.ravel()
    keep = pa != pb
    lo, hi = np.minimum(pa[keep], pb[keep]), np.maximum(pa[keep], pb[keep])
    if len(lo) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = np.unique(np.stack([lo, hi], 1), axis=0)
    if len(pairs) > MAX_PAIRS:
        c = scene.centers[:, :2]
        sep = np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1)
        pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0], sep))[:MAX_PAIRS]]
    return pairs


def _unique_pairs(pa: np.ndarray, pb: np.ndarray, n: int) -> np.ndarray:
    """Distinct unordered pairs (lo, hi) of different rows, sorted (one int64 key per pair)."""
    keep = pa != pb
    lo, hi = np.minimum(pa[keep], pb[keep]), np.maximum(pa[keep], pb[keep])
    key = np.unique(lo.astype(np.int64) * n + hi)
    return np.stack([key // n, key % n], 1)


def _pairs_pruned(scene: Scene, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    from scipy.spatial import cKDTree

    c = scene.centers[:, :2]
    A, B = np.unique(A), np.unique(B)
    both = len(np.intersect1d(A, B))
    if len(A) * len(B) - both - both * (both - 1) // 2 <= MAX_PAIRS:  # distinct pairs: all of them
        return _pairs(scene, A, B, prune=False)
    tree = cKDTree(c[B])
    # a first guess: each a's nearest b's give MAX_PAIRS distinct pairs and a separation bound
    k = min(len(B), 4 if len(A) >= MAX_PAIRS else MAX_PAIRS + 2)
    _, nn = tree.query(c[A], k=k)
    nn = np.asarray(nn, dtype=np.int64).reshape(len(A), k)
    pa, pb = np.repeat(A, k), B[nn.ravel()]
    guess = _unique_pairs(pa, pb, scene.n)
    if len(guess) < MAX_PAIRS:
        return _pairs(scene, A, B, prune=False)
    sep = np.linalg.norm(c[guess[:, 0]] - c[guess[:, 1]], axis=1)
    bound = float(np.sort(sep)[MAX_PAIRS - 1])
    slack = 1e-9 * (1.0 + float(np.abs(c).max(initial=0.0)))
    # every pair within the bound: a superset of the MAX_PAIRS closest
    hits = tree.query_ball_point(c[A], bound + slack)
    counts = np.array([len(h) for h in hits], dtype=np.int64)
    pa = np.repeat(A, counts)
    pb = B[np.concatenate([np.asarray(h, dtype=np.int64) for h in hits if len(h)])]
    pairs = _unique_pairs(pa, pb, scene.n)
    sep = np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0], sep))[:MAX_PAIRS]]


def between_scores(scene: Scene, t: np.ndarray, pairs: np.ndarray) -> dict[str, np.ndarray]:
    """(P, T) betweenness score and evidence for targets ``t`` and anchor pairs."""
    P, T = len(pairs), len(t)
    out = {k: np.zeros((P, T)) for k in ("score", "occupancy", "anchor_overlap", "z_overlap", "line_m")}
    out["holds"] = np.zeros((P, T), dtype=bool)
    out["stacked"] = np.zeros((P, T), dtype=bool)
    out["axis"] = np.zeros((P, T), dtype=bool)
    if P == 0 or T == 0:
        return out
    # the GEOS parts for every pair at once: the pair hulls, the targets' share inside each, and their
    # footprint overlap with each anchor; the same values as pair by pair
    occ_all = geo.hull_occupancy_pairs(scene, geo.pair_hulls(scene, pairs, "obb"), t, "obb")
    ov = geo.overlap_ratio_pairs(scene, t[None, None, :], pairs[:, :, None], "obb")  # (P, 2, T)
    zf_all = geo.z_overlap_fraction(scene, t, pairs.reshape(-1)).reshape(P, 2, T).min(axis=1)
    fill_all = gap_fill(scene, t, pairs)
    for p, (ia, ib) in enumerate(pairs):
        occ = occ_all[p]
        a_ov = ov["r_t"][p].max(axis=0)
        zf = zf_all[p]
        ca, cb = scene.centers[ia, :2], scene.centers[ib, :2]
        sep = max(float(np.linalg.norm(cb - ca)), 1e-6)
        dline, _ = geo.segment_distance(scene.centers[t, :2], ca, cb)
        e = geo.EPS
        horiz = (occ >= OCCUPANCY - e) & (a_ov <= 0.5 + e) & (zf >= Z_OVERLAP_MIN - e)
        h_score = (
            occ
            - 0.5 * np.maximum(a_ov - ANCHOR_OVERLAP_MAX, 0.0)
            - 0.3 * (zf < Z_OVERLAP_MIN - e)
            - 0.05 * np.minimum(dline / sep, 2.0)
            - GAP_FILL_WEIGHT * fill_all[p]
        )
        axis = geo.axis_betweenness(scene, t, ia, ib)["holds"]
        stacked = geo.stacked_betweenness(scene, t, ia, ib, iom_both=ov["iom"][p].min(axis=0))
        base = np.where(stacked, np.maximum(h_score, 1.0), h_score)
        out["score"][p] = base + horiz + axis + stacked
        out["holds"][p] = horiz | stacked | axis
        out["stacked"][p] = stacked
        out["axis"][p] = axis
        out["occupancy"][p] = occ
        out["anchor_overlap"][p] = a_ov
        out["z_overlap"][p] = zf
        out["line_m"][p] = dline
    return out


def gap_fill(scene: Scene, t: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """(P, T) how much of the gap between each anchor pair a target leaves open: its box gap to anchor A
    plus its gap to anchor B, over the gap between A and B (at least 0.25 m), capped at 2. 0 for a target
    touching both (it fills the gap); about 1 for a small thing standing midway in a wide gap; more for
    one off to the side."""
    box = scene.conv.box
    ga = geo.pairwise_box_distance(scene, pairs[:, 0], t, box)
    gb = geo.pairwise_box_distance(scene, pairs[:, 1], t, box)
    gab = geo.box_distance_pairs(scene, pairs[:, 0], pairs[:, 1], box)
    return np.minimum((ga + gb) / np.maximum(gab, 0.25)[:, None], 2.0)


@register(
    "find_between",
    BetweenArgs,
    "Targets between two anchors (also 'in the middle of'): the share of the target's footprint inside "
    "the region spanned by the two anchors (convex hull of their footprints), at a similar height, not "
    "inside an anchor; stacked targets between a lower and an upper anchor also count. Anchors are "
    "unordered. All candidates best first; evidence occupancy, anchor ids.",
)
def find_between(scene: Scene, target: ObjRef, anchor_a: ObjRef, anchor_b: ObjRef) -> ToolResult:
    t, (A, B) = resolve_targets_anchors(scene, target, [("anchor_a", anchor_a), ("anchor_b", anchor_b)])
    pairs = _pairs(scene, A, B)
    if len(pairs) == 0:
        raise ToolError("find_between needs two different anchor objects; anchor_a and anchor_b are the same object")
    s = between_scores(scene, t, pairs)
    k = np.argmax(s["score"], axis=0)
    cols = np.arange(len(t))
    pick = {key: v[k, cols] for key, v in s.items()}
    pa, pb = scene.ids[pairs[k, 0]], scene.ids[pairs[k, 1]]
    occ = pick["occupancy"]
    if len(pairs) == 1:
        head = f"between {name(scene, pairs[0, 0])} and {name(scene, pairs[0, 1])}"
    else:
        head = f"between any of {len(pairs)} anchor pairs"
    return ranked(
        "find_between",
        scene,
        t,
        scores=pick["score"],
        holds=pick["holds"],
        evidence={
            "occupancy": occ,
            "anchor_overlap": pick["anchor_overlap"],
            "z_overlap": pick["z_overlap"],
            "distance_to_line_m": pick["line_m"],
            "stacked": pick["stacked"],
            "aligned": pick["axis"],
            "anchor_ids": [[int(x), int(y)] for x, y in zip(pa, pb, strict=True)],
        },
        describe=lambda j: f"{occ[j]:.0%} inside the corridor" + (", stacked" if pick["stacked"][j] else ""),
        headline=head,
    )
