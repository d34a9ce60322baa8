"""Viewpoint-aware side relations: left / right / in front of / behind, and left-to-right / front-to-back orders.

Two frames (see docs/viewpoint.md):
- **intrinsic**: the anchor's own front (``scene.fronts``). The observer stands in front of the anchor
  facing it (Sr3D convention): "left" = that observer's left = the anchor's own right.
- **viewer**: an observer placed by ``facing`` / ``standing_at`` or by the default-viewpoint rule
  (:mod:`sort3d.scene.observer`). The anchor's "front" is the side toward the observer, so "in front
  of X" = between the observer and X, "left" = negative projection on the observer's right vector.

Both frames score a target with the same Sr3D-style sector (relations_reference §2.7): a region off the
anchor face, widening by tan 10 deg out to min(2 * extent, 1) m, then a 4 m strip. Because we only
have boxes, each target's footprint is sampled on a grid and the fraction of samples inside the
sector is the main evidence; an angular/proximity term grades the rest so every candidate is ranked.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ...scene import observer as vp
from ...scene.geometry import pairwise_aabb_distance, safe_div
from ...scene.model import Scene
from ...scene.observer import ViewerFrame
from ..registry import ObjRef, ToolError, ToolResult, register, resolve_ref

HOLD_FRACTION = 0.5  # a side relation holds when at least half of the target footprint is in the sector
HARD_WEIGHT = 0.8  # score = 0.8 * sector fraction + 0.2 * graded angular/proximity term
PROJ_WEIGHTS = (0.6, 0.2, 0.2)  # viewer left/right: beyond the anchor edge, beyond its centre, graded term
TARGET_BOX = "obb"  # target footprints are sampled from the oriented box (rotation invariant; = AABB without one)
GRID = 6  # samples per footprint axis


class SideArgs(BaseModel):
    model_config = ConfigDict(extra="forbid")
    target: ObjRef = Field(description="objects to rank: a label phrase or a list of object ids")
    anchor: ObjRef = Field(description="the reference object(s): a label phrase or a list of object ids")
    facing: ObjRef | None = Field(None, description="observer looks toward this object (viewer frame)")
    standing_at: ObjRef | None = Field(None, description="observer stands at this object (viewer frame)")
    frame: Literal["auto", "viewer", "intrinsic"] = Field(
        "auto",
        description="'intrinsic' = the anchor's own front (observer in front of the anchor facing it); "
        "'viewer' = the observer given by facing/standing_at or the default viewpoint; 'auto' = viewer when "
        "facing/standing_at is given, else intrinsic when the anchor has a known front, else viewer",
    )


class OrderArgs(BaseModel):
    model_config = ConfigDict(extra="forbid")
    target: ObjRef = Field(description="objects to order: a label phrase or a list of object ids")
    facing: ObjRef | None = Field(None, description="observer looks toward this object")
    standing_at: ObjRef | None = Field(None, description="observer stands at this object")


# ------------------------------------------------------------------ helpers
def _name(scene: Scene, row: int) -> str:
    return f"{scene.labels[row]} {int(scene.ids[row])}"


def _resolve_optional(scene: Scene, ref: ObjRef | None, role: str) -> np.ndarray | None:
    if ref is None:
        return None
    return resolve_ref(scene, ref, role)


def _exclude(scene: Scene, targets: np.ndarray, remove: list[np.ndarray | None], what: str) -> np.ndarray:
    drop: set[int] = set()
    for r in remove:
        if r is not None:
            drop.update(int(x) for x in r)
    kept = np.array([t for t in targets if int(t) not in drop], dtype=np.int64)
    if len(kept) == 0:
        raise ToolError(f"no target candidates left after excluding the {what} object(s)")
    return kept


def _side_evidence(scene: Scene, anchor: int, targets: np.ndarray, toward: np.ndarray, side: str,
                   max_front_depth: float | None, projection: bool = False) -> dict[str, np.ndarray]:
    """Per-target side fraction, graded score and offsets for one anchor and one front direction.

    ``projection=False``: Sr3D-style sector off the side face. ``projection=True`` (viewer-frame
    left/right): the side region is the whole half-plane beyond the anchor's side edge as projected on
    the viewer's right vector (what the viewer sees left / right of the anchor, at any depth) and the
    relation holds when most of the target lies beyond the anchor centre (sign of the projection).
    """
    f = toward / np.hypot(*toward)
    left = np.array([f[1], -f[0]])  # observer's left (observer in front, facing the anchor)
    _, cf, cl, hf, hl = vp.anchor_axes_extents(scene, anchor, f)
    pts = vp.sample_footprints(scene, targets, GRID, TARGET_BOX)  # (K,S,2)
    pf, pl = pts @ f - cf, pts @ left - cl
    u, v, hw, ext = vp.side_axis_coords(side, pf, pl, hf, hl)
    max_depth = max_front_depth if side == "front" else None
    if projection:
        frac = (u > 1e-9).mean(axis=1)
    else:
        frac = vp.in_sector(u, v, hw, ext, max_depth).mean(axis=1)
    beyond_centre = (u + ext / 2.0 > 1e-9).mean(axis=1)
    # graded term: direction from the anchor centre relative to the side axis, decaying with distance
    a = u + ext / 2.0
    r = np.hypot(a, v)
    cos = safe_div(a, r, eps=1e-9)
    soft_pt = np.clip(cos, 0.0, 1.0) / (1.0 + np.clip(u, 0.0, None) / 2.0) * np.where(u >= 0, 1.0, 0.5)
    soft = soft_pt.mean(axis=1)
    # centre offsets
    d = scene.centers[targets, :2] - scene.centers[anchor, :2]
    lateral = -(d @ left)  # + = observer's right
    depth = d @ f  # + = anchor's front side / toward the observer
    side_dir = {"front": f, "back": -f, "left": left, "right": -left}[side]
    dn = np.hypot(d[:, 0], d[:, 1])
    cang = safe_div(d @ side_dir, dn, eps=1e-9)
    angle = np.degrees(np.arccos(np.clip(cang, -1.0, 1.0)))
    angle = np.where(dn > 1e-9, angle, 90.0)  # coincident centres: no direction
    if projection:
        score = PROJ_WEIGHTS[0] * frac + PROJ_WEIGHTS[1] * beyond_centre + PROJ_WEIGHTS[2] * soft
        holds = beyond_centre >= HOLD_FRACTION
    else:
        score = HARD_WEIGHT * frac + (1.0 - HARD_WEIGHT) * soft
        holds = frac >= HOLD_FRACTION
    return {
        "score": score,
        "holds": holds,
        "frac": frac,
        "beyond": beyond_centre,
        "lateral": lateral,
        "depth": depth,
        "angle": angle,
        "dist": dn,
    }


_PHRASE = {"left": "left of", "right": "right of", "front": "in front of", "back": "behind"}


def _find_side(scene: Scene, side: str, tool: str, target: ObjRef, anchor: ObjRef, facing: ObjRef | None, standing_at: ObjRef | None, frame: str) -> ToolResult:
    t_rows = resolve_ref(scene, target, "target")
    a_rows = resolve_ref(scene, anchor, "anchor")
    f_rows = _resolve_optional(scene, facing, "facing")
    s_rows = _resolve_optional(scene, standing_at, "standing_at")
    if s_rows is not None and len(s_rows) > 1:
        s_rows = vp.one_standing_place(scene, s_rows, f_rows, a_rows)  # only that one is not a candidate
    t_rows = _exclude(scene, t_rows, [a_rows, s_rows], "anchor / standing_at")
    explicit = f_rows is not None or s_rows is not None

    frames: list[str] = []
    flat: dict[int, np.ndarray | None] = {}
    for a in a_rows:
        has_front = vp.known_front(scene, a) is not None
        if frame == "intrinsic":
            frames.append("intrinsic" if has_front else "viewer")
        elif frame == "viewer":
            frames.append("viewer")
        elif explicit or has_front:
            frames.append("viewer" if explicit else "intrinsic")
        else:
            # no viewpoint said and no front known: a flat anchor is looked at from the room, else the default
            flat[int(a)] = vp.flat_front(scene, a)
            frames.append("viewer" if flat[int(a)] is None else "flat")
    notes: dict[str, Any] = {"side": side}
    viewer = None
    if "viewer" in frames:
        viewer = vp.viewer_from_refs(scene, f_rows, s_rows, a_rows)
        if viewer is None:
            viewer = vp.default_viewer(scene, np.concatenate([a_rows, t_rows]), a_rows)
        notes["viewpoint"] = viewer.to_dict()
    if frame == "intrinsic" and "viewer" in frames:
        notes["fallback"] = "anchor(s) without a known front use the viewer frame: " + ", ".join(
            _name(scene, a) for a, fr in zip(a_rows, frames, strict=True) if fr == "viewer"
        )
    if frame == "intrinsic" and explicit:
        notes["ignored"] = "facing / standing_at are ignored in the intrinsic frame"

    best: dict[str, np.ndarray] | None = None
    for a, fr in zip(a_rows, frames, strict=True):
        if fr == "intrinsic":
            front = vp.known_front(scene, a)
            assert front is not None  # the intrinsic frame is chosen only for anchors with a known front
            toward = front
            max_front = None
        elif fr == "flat":
            ff = flat[int(a)]
            assert ff is not None  # the flat frame is chosen only for flat anchors
            toward = ff
            max_front = None
            notes.setdefault("flat_viewpoints", {})[int(scene.ids[a])] = vp.viewer_facing_flat(scene, a, toward).to_dict()
        else:
            assert viewer is not None  # the viewer frame is chosen only when there is a viewer
            toward = -viewer.forward
            max_front = None
            if viewer.source.startswith("standing-at"):
                # "in front of X" seen from where the observer stands = between them and X: stop the sector there
                _, cf, _, hf, _ = vp.anchor_axes_extents(scene, a, toward)
                max_front = float(viewer.position @ toward - cf - hf)
        eff_side = side
        if fr == "viewer" and viewer is not None and vp.footprint_clearance(scene, viewer.position[None, :], np.array([a]))[0] < 0.05:
            # the observer stands at the anchor itself: front = ahead of them, behind = behind them
            eff_side = {"front": "back", "back": "front"}.get(side, side)
            max_front = None
            notes["egocentric"] = f"the observer stands at {_name(scene, a)}: front = ahead, behind = behind them"
        ev = _side_evidence(scene, int(a), t_rows, toward, eff_side, max_front,
                            projection=fr in ("viewer", "flat") and side in ("left", "right"))
        ev["anchor"] = np.full(len(t_rows), int(a))
        ev["gap"] = pairwise_aabb_distance(scene, t_rows, [int(a)], dims=slice(0, 2))[:, 0]  # footprint gap
        ev["frame"] = np.array([fr] * len(t_rows), dtype=object)
        if fr == "intrinsic":
            notes.setdefault("intrinsic_fronts", {})[int(scene.ids[a])] = [round(float(x), 3) for x in toward]
        if best is None:
            best = ev
        else:
            # several anchors ("right of the window" with three windows): each target is read against the
            # anchor nearest to it (footprint gap; equal gaps: the better score)
            closer = ev["gap"] < best["gap"] - 1e-9
            tie = np.abs(ev["gap"] - best["gap"]) <= 1e-9
            better = closer | (tie & (ev["score"] > best["score"]))
            for k in best:
                best[k] = np.where(better, ev[k], best[k])
    assert best is not None  # a_rows is never empty
    scores = best["score"]
    ids = scene.ids[t_rows]
    order = np.lexsort((ids, -scores))
    out_ids, out_scores, evidence = [], [], []
    for k in order:
        holds = bool(best["holds"][k])
        out_ids.append(int(ids[k]))
        out_scores.append(float(scores[k]))
        evidence.append({
            "anchor": int(scene.ids[int(best["anchor"][k])]),
            "frame": str(best["frame"][k]),
            "in_sector_fraction": round(float(best["frac"][k]), 3),
            "beyond_centre_fraction": round(float(best["beyond"][k]), 3),
            "lateral_m": round(float(best["lateral"][k]), 3),
            "depth_m": round(float(best["depth"][k]), 3),
            "angle_deg": round(float(best["angle"][k]), 1),
            "distance_m": round(float(best["dist"][k]), 3),
            "holds": holds,
        })
    notes["evidence_keys"] = ("in_sector_fraction: share of the target footprint in the side region (Sr3D sector; "
                              "viewer left/right: beyond the anchor's edge); beyond_centre_fraction: share past the "
                              "anchor centre on that side; lateral_m: + = observer's right; depth_m: + = anchor's "
                              "front side (toward the observer)")
    msg = _side_message(scene, side, out_ids, evidence, a_rows, frames, viewer)
    return ToolResult(tool=tool, ids=out_ids, scores=out_scores, evidence=evidence, message=msg, notes=notes,
                      holds=[bool(e["holds"]) for e in evidence])


def _side_message(scene: Scene, side: str, ids: list[int], evidence: list[dict[str, Any]], a_rows: np.ndarray, frames: list[str], viewer: ViewerFrame | None) -> str:
    anchors = ", ".join(_name(scene, a) for a in a_rows[:3])
    if all(f == "intrinsic" for f in frames):
        how = f"seen from the front of {anchors}"
    elif all(f == "flat" for f in frames):
        how = f"facing {anchors} from the room"
    elif viewer is not None:
        how = f"from a viewer at ({viewer.position[0]:.1f}, {viewer.position[1]:.1f}) ({viewer.source})"
    else:
        how = ""
    k0 = scene.index_of(ids[0])
    e0 = evidence[0]
    verdict = "is" if e0["holds"] else "is the best candidate but not clearly"
    s = (f"{_name(scene, k0)} {verdict} {_PHRASE[side]} {anchors} {how} "
         f"({e0['in_sector_fraction'] * 100:.0f}% in sector, lateral {e0['lateral_m']:+.2f} m, "
         f"depth {e0['depth_m']:+.2f} m)")
    if len(ids) > 1:
        rest = "; ".join(
            f"{_name(scene, scene.index_of(i))} ({e['in_sector_fraction'] * 100:.0f}%)"
            for i, e in zip(ids[1:4], evidence[1:4], strict=False)
        )
        s += f"; then {rest}" + ("..." if len(ids) > 4 else "")
    return s + "."


def _order(scene: Scene, tool: str, target: ObjRef, facing: ObjRef | None, standing_at: ObjRef | None, axis: str) -> ToolResult:
    t_rows = resolve_ref(scene, target, "target")
    f_rows = _resolve_optional(scene, facing, "facing")
    s_rows = _resolve_optional(scene, standing_at, "standing_at")
    if s_rows is not None and len(s_rows) > 1:
        s_rows = vp.one_standing_place(scene, s_rows, f_rows, t_rows)  # only that one is not a candidate
    t_rows = _exclude(scene, t_rows, [s_rows], "standing_at")
    viewer = vp.viewer_from_refs(scene, f_rows, s_rows, t_rows)
    if viewer is None:
        viewer = vp.default_viewer(scene, t_rows)
    c = scene.centers[t_rows, :2]
    lat = viewer.lateral(c)
    dep = viewer.depth(c)
    bearing = viewer.bearing_deg(c)
    key = lat if axis == "lateral" else dep
    key_rel = key - key.mean()
    scores = -key_rel
    ids = scene.ids[t_rows]
    order = np.lexsort((ids, -np.round(scores, 9)))
    out_ids = [int(ids[k]) for k in order]
    evidence = [
        {
            "lateral_m": round(float(lat[k] - lat.mean()), 3),
            "depth_m": round(float(dep[k]), 3),
            "bearing_deg": round(float(bearing[k]), 1),
            "holds": True,
        }
        for k in order
    ]
    names = [_name(scene, scene.index_of(i)) for i in out_ids]
    word = "left to right" if axis == "lateral" else "front (nearest the viewer) to back"
    msg = (f"from a viewer at ({viewer.position[0]:.1f}, {viewer.position[1]:.1f}) looking "
           f"({viewer.forward[0]:+.2f}, {viewer.forward[1]:+.2f}) [{viewer.source}], {word}: " + ", ".join(names[:8])
           + ("..." if len(names) > 8 else "") + ".")
    return ToolResult(tool=tool, ids=out_ids, scores=[float(scores[k]) for k in order], evidence=evidence,
                      message=msg, notes={"viewpoint": viewer.to_dict()})


# ------------------------------------------------------------------ registered tools
_SIDE_DOC = (
    "Rank all {t} objects by how well they are {p} the anchor. frame='intrinsic' uses the anchor's own "
    "front (observer standing in front of the anchor, facing it); frame='viewer' uses an observer who "
    "looks toward `facing` and/or stands at `standing_at` (default viewpoint from free space otherwise). "
    "Evidence: in-sector fraction, lateral/depth offsets (m), angle, holds."
)


def _side_tool(side: str, tool: str, phrase: str) -> Callable[..., ToolResult]:
    """Register the side relation ``tool`` (find_left, find_right, find_in_front_of, find_behind)."""

    def run(scene: Scene, target: ObjRef, anchor: ObjRef, facing: ObjRef | None = None,
            standing_at: ObjRef | None = None, frame: str = "auto") -> ToolResult:
        return _find_side(scene, side, tool, target, anchor, facing, standing_at, frame)

    run.__name__ = run.__qualname__ = tool
    return register(tool, SideArgs, _SIDE_DOC.format(t="target", p=phrase))(run)


find_left = _side_tool("left", "find_left", "to the left of")
find_right = _side_tool("right", "find_right", "to the right of")
find_in_front_of = _side_tool("front", "find_in_front_of", "in front of")
find_behind = _side_tool("back", "find_behind", "behind")


@register(
    "order_left_to_right",
    OrderArgs,
    "Order the target objects from left to right as seen by an observer (looking toward `facing`, standing "
    "at `standing_at`, or the default free-space viewpoint): projection on the viewer's right vector.",
    category="order",
)
def order_left_to_right(scene: Scene, target: ObjRef, facing: ObjRef | None = None, standing_at: ObjRef | None = None) -> ToolResult:
    return _order(scene, "order_left_to_right", target, facing, standing_at, "lateral")


@register(
    "order_front_to_back",
    OrderArgs,
    "Order the target objects from front (nearest the observer) to back, as seen by an observer (looking "
    "toward `facing`, standing at `standing_at`, or the default free-space viewpoint): projection on the "
    "viewer's forward vector.",
    category="order",
)
def order_front_to_back(scene: Scene, target: ObjRef, facing: ObjRef | None = None, standing_at: ObjRef | None = None) -> ToolResult:
    return _order(scene, "order_front_to_back", target, facing, standing_at, "depth")
