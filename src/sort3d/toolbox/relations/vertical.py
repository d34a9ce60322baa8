"""Vertical and support relations: above, below, on (supported by), supporting, inside, bottom-to-top.

Every relation needs a real vertical relationship (a gap or a contact), not just "bottoms compare":
two chairs on the same floor are never above each other. Footprint overlap is measured on the
object's measured box (AABB for ScanNet/Sr3D, the yaw box for IRef-VLA; see ``geometry.measured_box``).
Thresholds are module constants and documented in docs/toolbox.md.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydantic import BaseModel

from ...scene import geometry as geo
from ...scene.model import Scene
from ..registry import ObjRef, ToolResult, register, resolve_ref
from ._common import STRICT, anchor_field, anchor_phrase, name, ranked, resolve_targets_anchors, target_field
from ._prune import PRUNE_MIN_PAIRS, footprint_neighbours
from ._prune import best_anchor as prune_best_anchor

# above / below
VERTICAL_GAP_M = 0.01  # target bottom at least this far above the anchor top (IRef-VLA on_thres)
VERTICAL_OVERLAP = 0.2  # footprint intersection over the smaller footprint (Sr3D: 0.2)
# on / supporting (contact)
CONTACT_M = 0.15  # |bottom of the supported - top of the supporter| (Sr3D: 0.15)
SUPPORT_COVER = 0.3  # fraction of the supported object's footprint over the supporter (Sr3D: 0.3)
SUPPORT_AREA_RATIO = 1.5  # supported footprint < 1.5 x supporter footprint (Sr3D)
INSIDE_Z_EPS = 0.01  # resting inside the supporter's box: bottom >= supporter bottom + 1 cm (IRef-VLA)
HANG_GAP_M = 0.05  # hanging: footprints within 5 cm (IRef-VLA hanging_on: 1 cm)
HANG_RAISE_M = 0.5  # hanging: bottom more than 0.5 m above the supporter's bottom (IRef-VLA)
# inside
INSIDE_FRACTION = 0.5
# above / below with no footprint overlap: the vertical-gap term fades with the 2-D footprint gap
SIDE_FADE_M = 1.0
# bottom-to-top
LEVEL_TOL_M = 0.05
E = geo.EPS


def _sig(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(x, -50, 50)))


def _best_anchor(score: np.ndarray) -> np.ndarray:
    """Index of the best anchor per target for an (A, T) score matrix (first on ties)."""
    return np.argmax(score, axis=0)


def _pick(mat: np.ndarray, k: np.ndarray) -> np.ndarray:
    return mat[k, np.arange(mat.shape[1])]


class TargetAnchorArgs(BaseModel):
    model_config = STRICT
    target: ObjRef = target_field()
    anchor: ObjRef = anchor_field()


_PairKernel = Callable[[Scene, np.ndarray, np.ndarray, str], ToolResult]


def _pair_tool(description: str) -> Callable[[_PairKernel], Callable[..., ToolResult]]:
    """Register a (target, anchor) relation under the kernel's name: the tool resolves the target rows,
    the anchor rows and the dataset's measured box kind, then runs ``kernel(scene, t, a, box)``."""

    def deco(kernel: _PairKernel) -> Callable[..., ToolResult]:
        def run(scene: Scene, target: ObjRef, anchor: ObjRef) -> ToolResult:
            t, (a,) = resolve_targets_anchors(scene, target, [("anchor", anchor)])
            return kernel(scene, t, a, geo.measured_box(scene))

        run.__name__ = run.__qualname__ = kernel.__name__
        return register(kernel.__name__, TargetAnchorArgs, description)(run)

    return deco


def _gap_term(scene: Scene, lower: np.ndarray, upper: np.ndarray, gap: np.ndarray, box: str) -> np.ndarray:
    """(len(lower), len(upper)) vertical-gap term of the above / below score: sigmoid(gap / 0.1 m), faded by
    the 2-D gap between the footprints (1 when they overlap). With nothing directly above or below (a window
    over a bed, a bin under a wall-side sink), the objects just beside the anchor rank first, not the ones
    far away that merely sit lower or higher."""
    fp = geo.pairwise_footprint_distance(scene, lower, upper, box)
    return 0.4 * _sig(gap / 0.1) * np.exp(-fp / SIDE_FADE_M)


def _above_parts(scene: Scene, lower: np.ndarray, upper: np.ndarray, box: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(len(lower), len(upper)) holds that `upper` is above `lower`, vertical gap and footprint IoM."""
    ov = geo.overlap_ratios(scene, upper, lower, box)  # (L, U)
    gap = geo.z_gap(scene, lower, upper)  # (L, U): zmin(upper) - zmax(lower)
    iom = ov["iom"]
    holds = (gap >= VERTICAL_GAP_M - E) & (iom > VERTICAL_OVERLAP + E)
    return holds, gap, iom


def _above_scores(scene: Scene, lower: np.ndarray, upper: np.ndarray, box: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(len(lower), len(upper)) score that `upper` is above `lower` + components."""
    holds, gap, iom = _above_parts(scene, lower, upper, box)
    score = holds + 0.5 * np.minimum(iom, 1.0) + _gap_term(scene, lower, upper, gap, box)
    return score, holds, gap, iom


@_pair_tool("Targets above the anchor ('above', 'over'): the target's bottom is above the anchor's top and their "
            "footprints overlap (seen from above). All candidates best first; evidence gap_m (vertical gap, "
            "negative = not above) and overlap (footprint intersection over the smaller footprint).")
def find_above(scene: Scene, t: np.ndarray, a: np.ndarray, box: str) -> ToolResult:
    score, holds, gap, iom = _above_scores(scene, a, t, box)
    k = _best_anchor(score)
    return _vertical_result("find_above", scene, t, a, k, score, holds, gap, iom, "above")


@_pair_tool("Targets below / under / beneath the anchor: the target's top is below the anchor's bottom with "
            "overlapping footprints, or the target stands under the anchor's top within its footprint (a chair "
            "under a table). All candidates best first; evidence gap_m and overlap.")
def find_below(scene: Scene, t: np.ndarray, a: np.ndarray, box: str) -> ToolResult:
    strict, gap_t, iom_t = _above_parts(scene, t, a, box)  # (T, A): anchor above target
    strict, gap, iom = strict.T, gap_t.T, iom_t.T  # (A, T)
    zlo, zhi = geo.z_bounds(scene)
    ov = geo.overlap_ratios(scene, t, a, box)
    # "under": standing beneath the anchor's top, mostly inside its footprint, from about its bottom
    under = (
        (ov["r_t"] > 0.5 + E)
        & (zlo[t][None, :] <= zlo[a][:, None] + VERTICAL_GAP_M + E)
        & (zhi[t][None, :] <= zhi[a][:, None] + E)
        & (iom > 0.5 + E)
    )
    holds = strict | under
    score = strict + 0.5 * under + 0.5 * np.minimum(iom, 1.0) + _gap_term(scene, t, a, gap_t, box).T
    k = _best_anchor(score)
    return _vertical_result("find_below", scene, t, a, k, score, holds, gap, iom, "below")


def _vertical_result(tool: str, scene: Scene, t: np.ndarray, a: np.ndarray, k: np.ndarray, score: np.ndarray, holds: np.ndarray, gap: np.ndarray, iom: np.ndarray, word: str, extra: dict[str, np.ndarray] | None = None) -> ToolResult:
    ev = {
        "gap_m": _pick(gap, k),
        "overlap": _pick(iom, k),
        "anchor_id": scene.ids[a[k]],
    }
    if extra:
        ev.update({key: _pick(v, k) for key, v in extra.items()})
    g = ev["gap_m"]
    o = ev["overlap"]
    return ranked(
        tool,
        scene,
        t,
        scores=_pick(score, k),
        holds=_pick(holds, k),
        evidence=ev,
        describe=lambda j: f"gap {g[j]:.2f} m, overlap {o[j]:.2f}",
        headline=f"{word} {anchor_phrase(scene, a)}",
    )


def _support_scores(scene: Scene, supporter: np.ndarray, supported: np.ndarray, box: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(len(supporter), len(supported)) support score of `supported` on `supporter`, holds, gap, cover,
    and the mode code (0 none, 1 hanging on its side, 2 resting inside its box, 3 contact on top)."""
    return _support_pairs(scene, np.asarray(supporter)[:, None], np.asarray(supported)[None, :], box)


def _support_far_score(x: float, y: np.ndarray) -> np.ndarray:
    """The support score of a pair whose footprints are far apart (no cover, no contact, no hanging):
    only the closeness term of the vertical gap |x - y| remains (see _support_pairs)."""
    return 0.15 * np.exp(-np.abs(x - y) / 0.1)


def _support_pairs(scene: Scene, sup: np.ndarray, on: np.ndarray, box: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_support_scores` of the pairs (sup, on) (row index arrays that broadcast)."""
    ov = geo.overlap_ratio_pairs(scene, on, sup, box)
    zlo, zhi = geo.z_bounds(scene)
    gap = zlo[on] - zhi[sup]  # zmin(supported) - zmax(supporter)
    area = geo.footprint_areas(scene, box)
    cover = ov["r_t"]  # fraction of the supported footprint over the supporter
    small_enough = area[on] < SUPPORT_AREA_RATIO * area[sup] - E
    small_enough |= area[on] <= 1e-12
    contact = (np.abs(gap) <= CONTACT_M + E) & (cover > SUPPORT_COVER + E) & small_enough
    # resting inside the supporter's box (a book on a bookshelf's middle shelf)
    within = (
        (zlo[on] >= zlo[sup] + INSIDE_Z_EPS - E)
        & (gap <= VERTICAL_GAP_M + E)
        & (ov["iom"] > 0.5 + E)
        & (area[on] < area[sup] - E)
    )
    # hanging on its side (a picture on a wall): footprints touch, well above the supporter's bottom and
    # below its top (IRef-VLA's hanging_on)
    fp_gap = geo.footprint_distance_pairs(scene, sup, on, box)
    hanging = (
        (fp_gap <= HANG_GAP_M + E)
        & (zlo[on] > zlo[sup] + HANG_RAISE_M + E)
        & (zhi[on] < zhi[sup] - E)
    )
    mode = np.where(contact, 3, np.where(within, 2, np.where(hanging, 1, 0)))
    tier = np.choose(mode, [0.0, 0.4, 0.6, 1.0])
    holds = mode > 0
    score = tier + 0.25 * np.minimum(cover, 1.0) + 0.15 * np.exp(-np.abs(gap) / 0.1)
    return score, holds, gap, cover, mode


_MODES = np.array(["none", "hanging", "within", "contact"])


@_pair_tool("Targets on / on top of / lying on / supported by the anchor: the target's bottom touches the "
            "anchor's top (within 0.15 m) with at least 30% of its footprint over the anchor, or it rests inside "
            "the anchor's box (e.g. on a shelf), or it hangs on the anchor's side (a picture on the wall). All "
            "candidates best first; evidence gap_m, cover and mode (contact / within / hanging).")
def find_on(scene: Scene, t: np.ndarray, a: np.ndarray, box: str) -> ToolResult:
    return _support_ranking("find_on", scene, t, a, box, target_on_anchor=True)


@_pair_tool("Targets that support the anchor ('the table with a lamp on top', 'supporting the monitor'): the "
            "anchor rests on the target. All candidates best first; evidence gap_m and cover (fraction of the "
            "anchor's footprint over the target).")
def find_supporting(scene: Scene, t: np.ndarray, a: np.ndarray, box: str) -> ToolResult:
    return _support_ranking("find_supporting", scene, t, a, box, target_on_anchor=False)


def _support_best(scene: Scene, t: np.ndarray, a: np.ndarray, box: str, target_on_anchor: bool,
                  prune: bool | None = None) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """Per target: the best anchor's position and (score, holds, gap, cover, mode) of that pair.

    Large products (``prune``, default above ``PRUNE_MIN_PAIRS``) score only the pairs whose footprints
    are within the hanging distance exactly; every other pair's score is the vertical closeness term
    alone (:func:`_support_far_score`), searched by sorting — the same anchors as the full matrix."""
    if prune is None:
        prune = len(t) * len(a) > PRUNE_MIN_PAIRS
    cols = np.arange(len(t))
    if not prune:
        if target_on_anchor:
            m = _support_scores(scene, a, t, box)
        else:  # the same contact test with the roles swapped, transposed back to (anchors, targets)
            sc, ho, ga, co, mo = _support_scores(scene, t, a, box)
            m = (sc.T, ho.T, ga.T, co.T, mo.T)
        k = _best_anchor(m[0])
        return k, (m[0][k, cols], m[1][k, cols], m[2][k, cols], m[3][k, cols], m[4][k, cols])
    jt, ja = footprint_neighbours(scene, t, a, box, HANG_GAP_M + 2 * E)
    zlo, zhi = geo.z_bounds(scene)
    if target_on_anchor:
        near = _support_pairs(scene, a[ja], t[jt], box)
        x_t, y_a = zlo[t], zhi[a]
    else:
        near = _support_pairs(scene, t[jt], a[ja], box)
        x_t, y_a = zhi[t], zlo[a]
    k = prune_best_anchor(len(t), len(a), jt, ja, near[0], x_t, y_a, _support_far_score)
    pairs = _support_pairs(scene, a[k], t, box) if target_on_anchor else _support_pairs(scene, t, a[k], box)
    return k, pairs


def _support_ranking(tool: str, scene: Scene, t: np.ndarray, a: np.ndarray, box: str,
                     target_on_anchor: bool) -> ToolResult:
    """find_on (the target rests on the anchor) and find_supporting (the anchor rests on the target)."""
    k, (score_k, holds_k, gap_k, cover_k, mode_k) = _support_best(scene, t, a, box, target_on_anchor)
    ev_gap, ev_cov, ev_mode = gap_k, cover_k, _MODES[mode_k]
    if target_on_anchor:
        def describe(j: int) -> str:
            return f"gap {ev_gap[j]:.2f} m, {ev_cov[j]:.0%} of it over the anchor"
        headline = f"on {anchor_phrase(scene, a)}"
    else:
        def describe(j: int) -> str:
            return f"anchor gap {ev_gap[j]:.2f} m, {ev_cov[j]:.0%} of the anchor over it"
        headline = f"supporting {anchor_phrase(scene, a)}"
    return ranked(
        tool,
        scene,
        t,
        scores=score_k,
        holds=holds_k,
        evidence={"gap_m": ev_gap, "cover": ev_cov, "mode": [str(m) for m in ev_mode], "anchor_id": scene.ids[a[k]]},
        describe=describe,
        headline=headline,
    )


@_pair_tool("Targets inside / in / within the anchor (a box, drawer, cabinet, sink, fridge...): the share of the "
            "target's box volume inside the anchor's box, its centre inside the anchor and a smaller volume. All "
            "candidates best first; evidence inside_fraction.")
def find_inside(scene: Scene, t: np.ndarray, a: np.ndarray, box: str) -> ToolResult:
    ov = geo.overlap_ratios(scene, t, a, box)
    zf = geo.z_overlap_fraction(scene, t, a)
    frac = np.minimum(ov["r_t"], 1.0) * zf
    centre_in = geo.center_in_footprints(scene, t, a, box)
    zlo, zhi = geo.z_bounds(scene)
    cz = (zlo + zhi) / 2
    centre_in &= (cz[t][None, :] >= zlo[a][:, None]) & (cz[t][None, :] <= zhi[a][:, None])
    vol = geo.size_metric(scene, np.arange(scene.n), "volume")
    smaller = vol[t][None, :] < vol[a][:, None] - E
    holds = (frac >= INSIDE_FRACTION - E) & centre_in & smaller
    score = holds + frac + 0.1 * centre_in
    k = _best_anchor(score)
    f = _pick(frac, k)
    return ranked(
        "find_inside",
        scene,
        t,
        scores=_pick(score, k),
        holds=_pick(holds, k),
        evidence={"inside_fraction": f, "center_inside": _pick(centre_in, k), "anchor_id": scene.ids[a[k]]},
        describe=lambda j: f"{f[j]:.0%} inside",
        headline=f"inside {anchor_phrase(scene, a)}",
    )


class TargetArgs(BaseModel):
    model_config = STRICT
    target: ObjRef = target_field()


@register(
    "order_bottom_to_top",
    TargetArgs,
    "Targets ordered from lowest to highest by the height of their centre (then of their bottom). Take "
    "the first id for 'lowest / bottom', the last for 'highest / top'. Evidence bottom_z_m, top_z_m.",
    category="order",
)
def order_bottom_to_top(scene: Scene, target: ObjRef) -> ToolResult:
    t = resolve_ref(scene, target, "target")
    zlo, zhi = geo.z_bounds(scene)
    bottom = zlo[t]
    centre = (zlo[t] + zhi[t]) / 2
    holds = bottom <= bottom.min() + LEVEL_TOL_M
    res = ranked(
        "order_bottom_to_top",
        scene,
        t,
        scores=-centre,
        holds=holds,
        evidence={"bottom_z_m": bottom, "top_z_m": zhi[t]},
        describe=lambda j: f"bottom at {bottom[j]:.2f} m",
        headline="lowest first (holds = at the lowest level)",
        secondary=bottom,
    )
    if res.ids:
        top = scene.index_of(res.ids[-1])
        res.message += f" Highest: {name(scene, top)}."
    return res
