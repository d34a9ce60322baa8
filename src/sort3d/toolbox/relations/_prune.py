"""Candidate pruning for anchor-target relations on large maps.

A relation scores every (anchor, target) pair and keeps, per target, the best anchor (first anchor on
ties). On a building-sized map most pairs are far apart, and for a far pair the score no longer depends
on the footprints — only on one number per object (e.g. the vertical gap). So instead of the (A, T)
matrix:

1. :func:`footprint_neighbours` finds the pairs whose footprints may be within ``reach`` of each other
   (a KD-tree on the footprint centres, then the exact bounding-rectangle gap); these are scored
   exactly, with the same kernels as the matrix (bit-identical values);
2. :func:`best_anchor` combines them with the best *far* anchor of each target, found by a sorted
   search over the anchors' key values, and applies the matrix version's tie rule.

The result is the same anchor the full matrix gives (the tests compare both on random scenes).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ...scene import geometry as geo
from ...scene.model import Scene

PRUNE_MIN_PAIRS = 20_000  # products below this size are scored as plain matrices


def footprint_neighbours(scene: Scene, t_rows: np.ndarray, a_rows: np.ndarray, box: str, reach: float
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Positions (into ``t_rows``, ``a_rows``) of every pair whose footprint bounding rectangles are at
    most ``reach`` apart — a superset of the pairs whose footprints are within ``reach``."""
    from scipy.spatial import cKDTree

    lo, hi = geo.footprint_rects(scene, box)
    mid = (lo + hi) / 2.0
    half = np.linalg.norm(hi - lo, axis=1) / 2.0
    if len(t_rows) == 0 or len(a_rows) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    slack = 1e-6 * (1.0 + float(np.abs(mid).max(initial=0.0)))
    tree = cKDTree(mid[a_rows])
    radius = half[t_rows] + float(half[a_rows].max()) + reach + slack
    hits = tree.query_ball_point(mid[t_rows], radius)
    counts = np.array([len(h) for h in hits], dtype=np.int64)
    if counts.sum() == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    ja = np.concatenate([np.asarray(h, dtype=np.int64) for h in hits if len(h)])
    jt = np.repeat(np.arange(len(t_rows)), counts)
    gap = geo.aabb_distance(lo[t_rows[jt]], hi[t_rows[jt]], lo[a_rows[ja]], hi[a_rows[ja]])
    keep = gap <= reach + slack
    return jt[keep], ja[keep]


def best_anchor(
    n_t: int,
    n_a: int,
    near_t: np.ndarray,
    near_a: np.ndarray,
    near_score: np.ndarray,
    x_t: np.ndarray,
    y_a: np.ndarray,
    far_score: Callable[[float, np.ndarray], np.ndarray],
) -> np.ndarray:
    """Per target, the position of the best anchor: the highest score, the first anchor on ties.

    ``near_*``: the exactly scored pairs (target position, anchor position, score). Every other pair
    scores ``far_score(x_t[t], y_a[a])``, a function non-increasing in ``|x - y|`` that must also be a
    lower bound of the exact score of the near pairs (their score adds footprint terms to it).
    """
    # best exactly scored anchor per target (first on ties)
    best_val = np.full(n_t, -np.inf)
    best_pos = np.full(n_t, n_a, dtype=np.int64)
    if len(near_t):
        order = np.lexsort((near_a, -near_score, near_t))
        first = order[np.r_[True, near_t[order][1:] != near_t[order][:-1]]]
        best_val[near_t[first]] = near_score[first]
        best_pos[near_t[first]] = near_a[first]
    # far anchors: distinct key values in order, the anchor positions holding each value
    vals, inv = np.unique(y_a, return_inverse=True)
    inv = inv.reshape(-1)
    by_value = np.argsort(inv, kind="stable")  # anchor positions grouped by value, ascending inside
    starts = np.searchsorted(inv[by_value], np.arange(len(vals) + 1))
    near_sets: list[set[int]] = [set() for _ in range(n_t)]
    for t, a in zip(near_t.tolist(), near_a.tolist(), strict=True):
        near_sets[t].add(a)
    out = best_pos.copy()
    ins = np.searchsorted(vals, x_t)
    for t in range(n_t):
        x = float(x_t[t])
        lo_i, hi_i = int(ins[t]) - 1, int(ins[t])
        cand = [i for i in (lo_i, hi_i) if 0 <= i < len(vals)]
        if not cand:
            continue
        s = far_score(x, vals[cand])
        g = float(s.max())
        # widen to every value with the same (float) far score: contiguous around x
        left = lo_i if lo_i >= 0 and float(far_score(x, vals[[lo_i]])[0]) == g else lo_i + 1
        while left - 1 >= 0 and float(far_score(x, vals[[left - 1]])[0]) == g:
            left -= 1
        right = hi_i if hi_i < len(vals) and float(far_score(x, vals[[hi_i]])[0]) == g else hi_i - 1
        while right + 1 < len(vals) and float(far_score(x, vals[[right + 1]])[0]) == g:
            right += 1
        far_pos = n_a
        near = near_sets[t]
        for v in range(left, right + 1):
            for a in by_value[starts[v]:starts[v + 1]]:
                a = int(a)
                if a >= far_pos:
                    break
                if a not in near:
                    far_pos = a
                    break
        if far_pos == n_a:
            continue  # every anchor with that score is scored exactly
        if g > best_val[t] or (g == best_val[t] and far_pos < best_pos[t]):
            out[t] = far_pos
    return out
