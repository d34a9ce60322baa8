"""Set tools: ``select``, ``exclude``, ``intersect`` (no geometry, only id bookkeeping)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from pydantic import BaseModel, Field, create_model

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


def _set_filter(tool: str, second: str, second_doc: str, description: str, keep_members: bool, empty: str,
                what: str) -> Callable[..., ToolResult]:
    """Register ``tool``: the target set without (``keep_members`` False) or only with (True) the
    objects of the set named by the argument ``second``, in the target's order."""
    fields: dict[str, Any] = {"target": (ObjRef, target_field()),
                              second: (ObjRef, Field(..., description=second_doc))}
    args = create_model(f"{tool.capitalize()}Args", __config__=STRICT, **fields)

    def run(scene: Scene, target: ObjRef, **other: ObjRef) -> ToolResult:
        rows = resolve_ref(scene, target, "target")
        members = np.isin(rows, resolve_ref(scene, other[second], second, allow_empty=True))
        kept = rows[members if keep_members else ~members]
        if len(kept) == 0:
            raise ToolError(f"{tool}: {empty}")
        return _result(tool, scene, kept, what)

    run.__name__ = run.__qualname__ = tool
    return register(tool, args, description, category="select")(run)


exclude = _set_filter(
    "exclude", "remove", "Objects to drop from the target set (label phrase or ids).",
    "The target set minus the 'remove' objects, keeping the target order (e.g. 'the other chairs').",
    False, "nothing is left after removing 'remove' from 'target'", "target without the removed objects",
)
intersect = _set_filter(
    "intersect", "other", "The second set (label phrase or ids); kept ids are in both.",
    "The ids that are in both the target set and the 'other' set, in the target's order (e.g. combine "
    "the results of two relations).",
    True, "no object is in both 'target' and 'other'", "objects in both sets",
)
