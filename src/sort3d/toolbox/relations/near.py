"""Proximity: ``find_near`` and ``order_by_distance``.

Distances are measured between box surfaces (0 when the boxes touch), not between centroids, so a
chair touching a long table is near it. Candidates are ranked by the signed gap (:func:`signed_gap`): of
two objects pushed into the same larger anchor, the one reaching deeper into it is the closer. IRef-VLA scenes follow that dataset's own definition (3-D
box-centre distance; "near" below 1 % of the region volume) — see docs/toolbox.md.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field

from ...scene import geometry as geo
from ...scene.model import Scene
from ..registry import ObjRef, ToolError, ToolResult, register
from ._common import STRICT, anchor_field, anchor_phrase, ranked, resolve_targets_anchors, target_field

# Sr3D's closest/farthest runner-up gap: a candidate within this margin of the best is also "closest"
ORDER_MARGIN_M = 0.2
NEAR_MIN_M, NEAR_MAX_M = 0.5, 1.0
IREF_NEAR_FRACTION = 0.01  # IRef-VLA: centre distance < 0.01 x region volume (m^3), in metres


# Anchor-target products above this size use the pruned search (spatial index on the anchors, exact
# distances only for the anchors that can be nearest); below it the plain matrices are cheaper.
PRUNE_MIN_PAIRS = 20_000
_KEY_EPS = 1e-6  # the secondary metric breaks ties only between anchors this close in the primary one


def distances(scene: Scene, t_rows: np.ndarray, a_rows: np.ndarray, prune: bool | None = None
              ) -> dict[str, Any]:
    """Per target: surface distance and centre distance to its nearest anchor (by the ranking metric).

    ``prune`` (default: when the anchor-target product exceeds ``PRUNE_MIN_PAIRS``) gives the same
    result as the full matrices from a spatial index; see :func:`_distances_pruned`.
    """
    t_rows, a_rows = np.asarray(t_rows, dtype=np.int64), np.asarray(a_rows, dtype=np.int64)
    if prune is None:
        prune = len(t_rows) * len(a_rows) > PRUNE_MIN_PAIRS
    if prune and len(t_rows) and len(a_rows):
        return _distances_pruned(scene, t_rows, a_rows)
    surf = geo.pairwise_box_distance(scene, a_rows, t_rows, scene.conv.box)  # (A, T)
    cen = geo.pairwise_center_distance(scene, a_rows, t_rows)
    pen = geo.pairwise_penetration(scene, a_rows, t_rows)
    if scene.conv.near_rule == "centre":
        primary, secondary = cen, surf
        metric = "centre"
    else:
        area = geo.footprint_areas(scene, scene.conv.box)
        primary, secondary = signed_gap(surf, pen, area[t_rows][None, :], area[a_rows][:, None]), cen
        metric = "surface"
    # nearest anchor by (primary, secondary)
    key = primary + 1e-6 * secondary / (1.0 + secondary.max(initial=0.0))
    _, k = geo.nearest_anchor(key)
    cols = np.arange(len(t_rows))
    return {
        "primary": primary[k, cols],
        "secondary": secondary[k, cols],
        "surface": surf[k, cols],
        "penetration": pen[k, cols],
        "centre": cen[k, cols],
        "k": k,
        "metric": metric,
    }


def signed_gap(surf: np.ndarray, pen: np.ndarray, area_t: np.ndarray, area_a: np.ndarray) -> np.ndarray:
    """The ranking distance of the surface rule: the gap between the boxes, minus how deep the target's box
    reaches into the anchor's (``pen``, the interpenetration depth) when the target is the smaller of the
    two (footprint ``area_t`` <= ``area_a``). Touching or overlapping boxes all have a zero gap; of two
    chairs pushed under one table, or two whiteboards hung on a wall's box, the one pushed in deeper is the
    closer, not the one whose centre is nearer the anchor's centre (meaningless for a wall or a long
    table). A larger target holding a small anchor (a bed and its pillow, a table and a chair tucked under
    it) is not ranked by the depth: that depth is bounded by the anchor's own size, not by closeness."""
    return surf - np.where(area_t <= area_a, pen, 0.0)


def _primary_secondary(scene: Scene, ia: np.ndarray, it: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Primary and secondary metric of the (anchor, target) pairs, bit-identical to the matrices."""
    surf = geo.box_distance_pairs(scene, ia, it, scene.conv.box)
    cen = geo.center_distance_pairs(scene, ia, it)
    if scene.conv.near_rule == "centre":
        return cen, surf
    area = geo.footprint_areas(scene, scene.conv.box)
    return signed_gap(surf, geo.penetration_pairs(scene, ia, it), area[it], area[ia]), cen


def _distances_pruned(scene: Scene, t_rows: np.ndarray, a_rows: np.ndarray) -> dict[str, Any]:
    """:func:`distances` without the (A, T) matrices: the same nearest anchor and the same numbers.

    The full version takes, per target, the anchor minimising ``primary + 1e-6 * secondary / (1 + M)``
    (M = the largest secondary over all pairs; first anchor on ties). Only anchors whose primary is
    within 1e-6 of the target's smallest can win, so: (1) a KD-tree on the anchor centres gives each
    target its 8 nearest anchors and, from their exact primaries, an upper bound U of the smallest;
    (2) every anchor that can come within U + 1e-6 (centre distance minus both boxes' half diagonals is
    a lower bound of the surface gap) is found with a ball query and measured exactly; (3) M is computed
    only when some target has two such near-tied anchors (from the convex hulls of the two centre
    sets for the centre distance; in chunks otherwise).
    """
    from scipy.spatial import cKDTree

    centre_rule = scene.conv.near_rule == "centre"
    box = scene.conv.box
    if centre_rule:
        pts = scene.centers
        rad = np.zeros(scene.n)
    elif box == "aabb":
        pts = scene.aabb_center
        rad = np.linalg.norm(scene.aabb_size, axis=1) / 2.0
    else:
        pts = scene.centers
        rad = np.linalg.norm(scene.obb_size, axis=1) / 2.0
    tree = cKDTree(pts[a_rows])
    T = len(t_rows)
    k0 = min(8, len(a_rows))
    _, nn = tree.query(pts[t_rows], k=k0)
    nn = np.asarray(nn, dtype=np.int64).reshape(T, k0)
    tt = np.repeat(np.arange(T), k0)
    p0, _ = _primary_secondary(scene, a_rows[nn.ravel()], t_rows[tt])
    upper = p0.reshape(T, k0).min(axis=1)
    slack = 1e-6 * (1.0 + np.abs(pts).max(initial=0.0))  # float noise of the KD-tree distances
    # (a negative signed gap is an overlap: such anchors lie within the two half diagonals)
    radius = np.maximum(upper, 0.0) + 2 * _KEY_EPS + slack + (0.0 if centre_rule else rad[t_rows] + rad[a_rows].max())
    hits = tree.query_ball_point(pts[t_rows], radius)
    counts = np.array([len(h) for h in hits], dtype=np.int64)
    cj = np.concatenate([np.asarray(h, dtype=np.int64) for h in hits]) if counts.sum() else np.zeros(0, np.int64)
    ct = np.repeat(np.arange(T), counts)
    prim, sec = _primary_secondary(scene, a_rows[cj], t_rows[ct])
    pmin = np.full(T, np.inf)
    np.minimum.at(pmin, ct, prim)
    close = prim <= pmin[ct] + _KEY_EPS * (1.0 + 1e-6)
    cj, ct, prim, sec = cj[close], ct[close], prim[close], sec[close]
    if len(ct) > T:  # near ties: the full key (needs the global maximum of the secondary metric)
        M = _max_secondary(scene, t_rows, a_rows)
        key = prim + 1e-6 * sec / (1.0 + M)
    else:
        key = prim
    order = np.lexsort((cj, key, ct))
    first = order[np.r_[True, ct[order][1:] != ct[order][:-1]]]
    k = np.empty(T, dtype=np.int64)
    k[ct[first]] = cj[first]
    ia, it = a_rows[k], t_rows
    surf = geo.box_distance_pairs(scene, ia, it, box)
    cen = geo.center_distance_pairs(scene, ia, it)
    pen = geo.penetration_pairs(scene, ia, it)
    if centre_rule:
        primary, secondary = cen, surf
    else:
        area = geo.footprint_areas(scene, box)
        primary, secondary = signed_gap(surf, pen, area[it], area[ia]), cen
    return {
        "primary": primary,
        "secondary": secondary,
        "surface": surf,
        "penetration": pen,
        "centre": cen,
        "k": k,
        "metric": "centre" if centre_rule else "surface",
    }


def _max_secondary(scene: Scene, t_rows: np.ndarray, a_rows: np.ndarray, chunk: int = 2_000_000) -> float:
    """The largest secondary metric over all anchor-target pairs, without holding the matrix."""
    if scene.conv.near_rule != "centre":
        # the farthest pair of two point sets joins vertices of their convex hulls
        t_rows, a_rows = _hull_rows(scene, t_rows), _hull_rows(scene, a_rows)
    best = 0.0
    step = max(1, chunk // max(len(t_rows), 1))
    for s0 in range(0, len(a_rows), step):
        _, sec = _primary_secondary(scene, a_rows[s0:s0 + step, None], t_rows[None, :])
        best = max(best, float(sec.max(initial=0.0)))
    return best


def _hull_rows(scene: Scene, rows: np.ndarray) -> np.ndarray:
    if len(rows) < 5:
        return rows
    from scipy.spatial import ConvexHull, QhullError

    try:
        return rows[np.sort(ConvexHull(scene.centers[rows]).vertices)]
    except (QhullError, ValueError):  # flat or degenerate sets: all points
        return rows


def _fmt(v: float, unit: str) -> str:
    if v < 0:
        return f"overlapping by {-v:.2f} m"
    return f"{v:.2f} m {unit}"


def default_near_threshold(scene: Scene, t_rows: np.ndarray, a_rows_k: np.ndarray) -> np.ndarray:
    """Adaptive nearness threshold (m): a quarter of the summed horizontal sizes, clipped to 0.5-1 m.
    Sizes of the measured box (``scene.conventions.box``: the yaw box for IRef-VLA), so the threshold does
    not change when a rotated scene is turned."""
    size = scene.obb_size if scene.conv.box == "obb" else scene.aabb_size
    ext = size[:, :2].max(axis=1)
    return np.clip(0.25 * (ext[t_rows] + ext[a_rows_k]), NEAR_MIN_M, NEAR_MAX_M)


class NearArgs(BaseModel):
    model_config = STRICT
    target: ObjRef = target_field()
    anchor: ObjRef = anchor_field()
    max_distance: float | None = Field(
        None,
        ge=0.0,
        le=100.0,
        description="Largest box-surface gap in metres that still counts as 'near'. Leave empty for the "
        "adaptive default (0.5-1 m, larger for bigger objects).",
    )


@register(
    "find_near",
    NearArgs,
    "Targets near the anchor ('next to', 'beside', 'close to'), ordered by the gap between their boxes "
    "and the nearest anchor box (metres, 0 = touching). All candidates are returned best first; "
    "evidence gives distance_m and whether it is within max_distance (holds).",
    category="relation",
)
def find_near(scene: Scene, target: ObjRef, anchor: ObjRef, max_distance: float | None = None) -> ToolResult:
    t, (a,) = resolve_targets_anchors(scene, target, [("anchor", anchor)])
    d = distances(scene, t, a)
    a_k = a[d["k"]]
    if max_distance is not None:
        thr = np.full(len(t), float(max_distance))
        holds = d["surface"] <= thr + geo.EPS
        rule = f"within {max_distance:.2f} m"
    elif scene.conv.near_rule == "centre" and scene.region_ids is not None:
        vols = {int(reg.id): geo.region_volume(scene, int(reg.id)) for reg in scene.regions}
        anchor_vols = [vols.get(int(scene.region_ids[r])) for r in a_k]
        thr = np.array([np.nan if v is None else IREF_NEAR_FRACTION * v for v in anchor_vols], dtype=float)
        fallback = default_near_threshold(scene, t, a_k)
        holds = np.where(np.isfinite(thr), d["centre"] < np.nan_to_num(thr) - geo.EPS, d["surface"] <= fallback + geo.EPS)
        thr = np.where(np.isfinite(thr), thr, fallback)
        rule = "near by the region-scaled centre-distance rule"
    else:
        thr = default_near_threshold(scene, t, a_k)
        holds = d["surface"] <= thr + geo.EPS
        rule = "within the adaptive 0.5-1 m gap"
    unit = "centre" if d["metric"] == "centre" else "gap"
    return ranked(
        "find_near",
        scene,
        t,
        scores=-d["primary"],
        holds=holds,
        evidence={
            "distance_m": d["surface"],
            "overlap_depth_m": d["penetration"],
            "center_distance_m": d["centre"],
            "threshold_m": thr,
            "anchor_id": scene.ids[a_k],
        },
        describe=lambda k: _fmt(d["primary"][k], unit),
        headline=f"near {anchor_phrase(scene, a)} ({rule})",
        secondary=d["secondary"],
        notes={"metric": d["metric"]},
    )


class OrderDistanceArgs(BaseModel):
    model_config = STRICT
    target: ObjRef = target_field()
    anchor: ObjRef = anchor_field()
    order: Literal["closest", "farthest"] = Field(
        "closest",
        description="'closest' ranks the nearest target first (closest / nearest / second closest...); "
        "'farthest' ranks the most distant first (farthest / furthest / most distant...).",
    )


@register(
    "order_by_distance",
    OrderDistanceArgs,
    "All targets ordered by distance to the anchor (box-surface gap in metres), closest or farthest "
    "first. Use for 'closest', 'farthest', 'second closest', ... (take the n-th id). Evidence: "
    "distance_m per target; holds marks targets within 0.2 m of the best distance (ties).",
    category="order",
)
def order_by_distance(scene: Scene, target: ObjRef, anchor: ObjRef, order: str = "closest") -> ToolResult:
    if order not in ("closest", "farthest"):
        raise ToolError(f"order must be 'closest' or 'farthest', got {order!r}")
    t, (a,) = resolve_targets_anchors(scene, target, [("anchor", anchor)])
    d = distances(scene, t, a)
    prim = d["primary"]
    if order == "closest":
        scores = -prim
        holds = prim <= prim.min() + ORDER_MARGIN_M + geo.EPS
        secondary = d["secondary"]
    else:
        scores = prim
        holds = prim >= prim.max() - ORDER_MARGIN_M - geo.EPS
        secondary = -d["secondary"]
    unit = "centre distance" if d["metric"] == "centre" else "gap"
    return ranked(
        "order_by_distance",
        scene,
        t,
        scores=scores,
        holds=holds,
        evidence={
            "distance_m": d["surface"],
            "overlap_depth_m": d["penetration"],
            "center_distance_m": d["centre"],
            "anchor_id": scene.ids[a[d["k"]]],
        },
        describe=lambda k: _fmt(prim[k], unit),
        headline=f"{order} to {anchor_phrase(scene, a)}",
        secondary=secondary,
        notes={"metric": d["metric"], "order": order},
    )
