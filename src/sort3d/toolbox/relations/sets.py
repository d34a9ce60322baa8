"""Set tools: ``select``, ``exclude``, ``intersect`` (no geometry, only id bookkeeping)."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, Field

from ...scene.model import Scene
from ..registry import ObjRef, ToolError, ToolResult, register, resolve_ref
from ._common import STRICT, target_field


class SelectArgs(BaseModel):
    model_config = STRICT
    target: ObjRef = target_field()


def _listing(scene: Scene, rows: np.ndarray, limit: int = 12) -> str:
    parts = [f"{scene.labels[r]} {int(scene.ids[r])}" for r in rows[:limit]]
    if len(rows) > limit:
        parts.append(f"{len(rows) - limit} more")
    return ", ".join(parts)


def _result(tool: str, scene: Scene, rows: np.ndarray, what: str) -> ToolResult:
    rows = np.asarray(rows, dtype=np.int64)
    ids = [int(i) for i in scene.ids[rows]]
    ev = [{"label": scene.labels[r], "holds": True} for r in rows]
    return ToolResult(
        tool=tool,
        ids=ids,
        scores=[1.0] * len(ids),
        evidence=ev,
        message=f"{what}: {len(ids)} object(s): {_listing(scene, rows)}.",
        holds=[True] * len(ids),
    )


@register(
    "select",
    SelectArgs,
    "The objects matching a label phrase (or the given ids), in id order. Use it to list candidates.",
    category="select",
)
def select(scene: Scene, target: ObjRef) -> ToolResult:
    rows = resolve_ref(scene, target, "target")
    rows = rows[np.argsort(scene.ids[rows], kind="stable")]
    return _result("select", scene, rows, f"objects matching {target!r}" if isinstance(target, str) else "objects")


class ExcludeArgs(BaseModel):
    model_config = STRICT
    target: ObjRef = target_field()
    remove: ObjRef = Field(..., description="Objects to drop from the target set (label phrase or ids).")


@register(
    "exclude",
    ExcludeArgs,
    "The target set minus the 'remove' objects, keeping the target order (e.g. 'the other chairs').",
    category="select",
)
def exclude(scene: Scene, target: ObjRef, remove: ObjRef) -> ToolResult:
    rows = resolve_ref(scene, target, "target")
    drop = resolve_ref(scene, remove, "remove", allow_empty=True)
    kept = rows[~np.isin(rows, drop)]
    if len(kept) == 0:
        raise ToolError("exclude: nothing is left after removing 'remove' from 'target'")
    return _result("exclude", scene, kept, "target without the removed objects")


class IntersectArgs(BaseModel):
    model_config = STRICT
    target: ObjRef = target_field()
    other: ObjRef = Field(..., description="The second set (label phrase or ids); kept ids are in both.")


@register(
    "intersect",
    IntersectArgs,
    "The ids that are in both the target set and the 'other' set, in the target's order (e.g. combine "
    "the results of two relations).",
    category="select",
)
def intersect(scene: Scene, target: ObjRef, other: ObjRef) -> ToolResult:
    rows = resolve_ref(scene, target, "target")
    oth = resolve_ref(scene, other, "other", allow_empty=True)
    kept = rows[np.isin(rows, oth)]
    if len(kept) == 0:
        raise ToolError("intersect: no object is in both 'target' and 'other'")
    return _result("intersect", scene, kept, "objects in both sets")
