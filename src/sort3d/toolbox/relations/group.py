"""Same-class relations: ``rank_within_group``.

"The chair next to the other chair", "the lone chair", "the pillow farthest from the other pillows",
"the monitor between the other two": the anchor is the target's own class, so the ordinary relation
tools (which remove anchor objects from the targets) cannot rank them. This tool compares each
candidate with the OTHER members of a group (by default the candidates themselves).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, Field

from ...scene import geometry as geo
from ...scene.model import Scene
from ..registry import ObjRef, ToolError, ToolResult, register, resolve_ref
from ._common import STRICT, name, ranked, target_field
from .near import default_near_threshold


class GroupArgs(BaseModel):
    model_config = STRICT
    target: ObjRef = target_field()
    relation: Literal["isolated", "clustered", "middle"] = Field(
        ...,
        description="'isolated': the candidate farthest from its nearest other group member ('by itself', "
        "'alone', 'separate from the others', 'farthest from the other chairs'); 'clustered': the one "
        "closest to another member ('next to the other chair', 'closest to the other chairs'); 'middle': "
        "the one with other members on both sides along the group's main axis ('between the other two', "
        "'the middle one').",
    )
    group: ObjRef | None = Field(
        None,
        description="The group the candidates are compared with (label phrase or ids), e.g. all chairs "
        "when the targets are a filtered subset. Leave empty to use the targets themselves. A candidate is "
        "never compared with itself.",
    )


def _principal_axis(xy: np.ndarray) -> np.ndarray:
    """Unit xy direction of largest spread; x axis when degenerate; sign fixed (first nonzero > 0)."""
    if len(xy) < 2:
        return np.array([1.0, 0.0])
    c = xy - xy.mean(axis=0)
    cov = c.T @ c
    if np.trace(cov) < 1e-12:
        return np.array([1.0, 0.0])
    w, v = np.linalg.eigh(cov)
    ax = v[:, int(np.argmax(w))]
    if ax[0] < -1e-9 or (abs(ax[0]) <= 1e-9 and ax[1] < 0):
        ax = -ax
    return ax / np.linalg.norm(ax)


@register(
    "rank_within_group",
    GroupArgs,
    "Ranks each target against the OTHER objects of its own group/class (use when the anchor is the "
    "target's class: 'the chair next to the other chair', 'the lone chair', 'the one by itself', 'the "
    "pillow farthest from the other pillows', 'the monitor between the other two', 'the bed in the "
    "middle'). relation='isolated' | 'clustered' | 'middle'. All candidates best first; evidence: "
    "nearest_other_m (box gap to the nearest other member), nearest_other_id, others_before/after "
    "along the group's axis, holds.",
    category="relation",
)
def rank_within_group(scene: Scene, target: ObjRef, relation: str, group: ObjRef | None = None) -> ToolResult:
    if relation not in ("isolated", "clustered", "middle"):
        raise ToolError(f"relation must be 'isolated', 'clustered' or 'middle', got {relation!r}")
    t = resolve_ref(scene, target, "target")
    g = t if group is None else np.unique(np.concatenate([resolve_ref(scene, group, "group"), t]))
    g = np.asarray(g, dtype=np.int64)
    nt = len(t)
    # gap (m) and centre distance from every group member to every candidate, self excluded
    surf = geo.pairwise_box_distance(scene, g, t, geo.measured_box(scene))  # (G, T)
    cen = geo.pairwise_center_distance(scene, g, t)
    self_mask = g[:, None] == t[None, :]
    surf = np.where(self_mask, np.inf, surf)
    cen = np.where(self_mask, np.inf, cen)
    has_other = np.isfinite(surf).any(axis=0)
    key = surf + 1e-6 * np.where(np.isfinite(cen), cen, 0.0) / (1.0 + np.nanmax(np.where(np.isfinite(cen), cen, 0.0), initial=0.0))
    k = np.argmin(np.where(np.isfinite(key), key, np.inf), axis=0) if len(g) else np.zeros(nt, dtype=int)
    cols = np.arange(nt)
    gap = np.where(has_other, surf[k, cols], np.nan)
    cgap = np.where(has_other, cen[k, cols], np.nan)
    other_id = np.where(has_other, scene.ids[g[k]], -1)
    thr = default_near_threshold(scene, t, g[k])

    # positions along the group's principal axis (xy centres)
    centres = (scene.aabb_min + scene.aabb_max) / 2.0
    axis = _principal_axis(centres[g, :2])
    pg = centres[g, :2] @ axis
    pt = centres[t, :2] @ axis
    eps = 1e-3
    others = ~self_mask  # (G, T)
    before = ((pg[:, None] < pt[None, :] - eps) & others).sum(axis=0)
    after = ((pg[:, None] > pt[None, :] + eps) & others).sum(axis=0)
    median = float(np.median(pg)) if len(pg) else 0.0

    big = 1e3
    if relation == "isolated":
        # alone in its group counts as isolated; otherwise the larger the gap, the better
        scores = np.where(has_other, np.nan_to_num(gap), big)
        secondary = -np.nan_to_num(cgap, nan=big)
        holds = ~has_other | (np.nan_to_num(gap) > thr + geo.EPS)
        rule = "no other member within the adaptive 0.5-1 m gap"

        def describe(j: int) -> str:
            return "no other member" if not has_other[j] else f"{gap[j]:.2f} m from {name(scene, g[k[j]])}"
    elif relation == "clustered":
        scores = np.where(has_other, -np.nan_to_num(gap), -big)
        secondary = np.nan_to_num(cgap, nan=big)
        holds = has_other & (np.nan_to_num(gap, nan=big) <= thr + geo.EPS)
        rule = "another member within the adaptive 0.5-1 m gap"

        def describe(j: int) -> str:
            return "no other member" if not has_other[j] else f"{gap[j]:.2f} m from {name(scene, g[k[j]])}"
    else:
        both = np.minimum(before, after).astype(float)
        off = np.abs(pt - median)
        scores = both - off / (1.0 + off.max(initial=0.0))
        secondary = off
        n_others = others.sum(axis=0)
        holds = (both > 0) | (n_others == 0)
        rule = "other members on both sides along the group's axis"

        def describe(j: int) -> str:
            return f"{int(before[j])} before, {int(after[j])} after, {off[j]:.2f} m off the median"

    if not np.all(np.isfinite(scores)):
        raise ToolError("could not rank the group: non-finite box coordinates")
    return ranked(
        "rank_within_group",
        scene,
        t,
        scores=scores,
        holds=holds,
        evidence={
            "nearest_other_m": gap,
            "nearest_other_center_m": cgap,
            "nearest_other_id": other_id,
            "threshold_m": thr,
            "others_before": before,
            "others_after": after,
            "axis_offset_m": np.abs(pt - median),
        },
        describe=describe,
        headline=f"{relation} within a group of {len(g)} ({rule})",
        secondary=secondary,
        notes={"relation": relation, "group_ids": [int(i) for i in sorted(scene.ids[g])],
               "axis_xy": [round(float(x), 4) for x in axis]},
    )
