"""Shared plumbing for the relation tools: argument fields, target/anchor resolution, ranking, messages.

No geometry lives here (that is ``sort3d.scene.geometry``); this module only orders candidates and
formats results so every tool follows the same conventions.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from math import isfinite
from typing import Any

import numpy as np
from pydantic import ConfigDict, Field

from ...scene.model import Scene
from ..registry import ObjRef, ToolError, ToolResult, resolve_ref

STRICT = ConfigDict(extra="forbid")

TARGET_DOC = (
    "The objects to choose among: a label phrase such as 'chair' or 'office chairs' (all objects with a "
    "matching label), or an explicit list of object ids such as [3, 7]."
)
ANCHOR_DOC = (
    "The reference object(s) the relation is measured against: a label phrase or a list of object ids. "
    "When several objects match, each target is compared with its best-fitting anchor. Anchor objects "
    "are never returned as targets."
)


def target_field(doc: str = TARGET_DOC) -> Any:
    return Field(..., description=doc)


def anchor_field(doc: str = ANCHOR_DOC) -> Any:
    return Field(..., description=doc)


def resolve_targets_anchors(
    scene: Scene, target: ObjRef, anchors: Sequence[tuple[str, ObjRef]]
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Resolve the target and anchor refs; remove anchor objects from the targets.

    Raises ToolError when nothing is left to rank.
    """
    t = resolve_ref(scene, target, "target")
    arows = [resolve_ref(scene, ref, role) for role, ref in anchors]
    if arows:
        excl = np.zeros(scene.n, dtype=bool)  # rows are scene row indices: a mask replaces np.isin
        for a in arows:
            excl[a] = True
        t = t[~excl[t]]
    if len(t) == 0:
        names = ", ".join(role for role, _ in anchors)
        raise ToolError(f"no target candidates left: every object matching the target is also the {names}")
    return t, arows


def order(scores: np.ndarray, ids: np.ndarray, secondary: np.ndarray | None = None) -> np.ndarray:
    """Permutation: by score descending, then secondary ascending (if given), then id ascending."""
    keys = [np.asarray(ids)]
    if secondary is not None:
        keys.append(np.asarray(secondary, float))
    keys.append(-np.asarray(scores, float))
    return np.lexsort(keys)


def name(scene: Scene, row: int) -> str:
    return f"{scene.labels[row]} {int(scene.ids[row])}"


def _r(v: float, nd: int = 2) -> float:
    return round(float(v), nd)


def ranked(
    tool: str,
    scene: Scene,
    rows: np.ndarray,
    scores: np.ndarray,
    holds: np.ndarray,
    evidence: dict[str, np.ndarray | list[Any]],
    describe: Callable[[int], str],
    headline: str,
    secondary: np.ndarray | None = None,
    notes: dict[str, Any] | None = None,
) -> ToolResult:
    """Build a ranking ToolResult over ``rows`` (all candidates, best first).

    ``evidence`` maps a key to a per-row column (floats are rounded); ``describe(k)`` renders the
    numbers of the k-th row (in the original order) for the message; ``headline`` says what "holds".
    """
    rows = np.asarray(rows, dtype=np.int64)
    ids = scene.ids[rows]
    perm = order(scores, ids, secondary)
    hold_list = [bool(h) for h in np.asarray(holds)[perm].tolist()]
    keys = list(evidence)
    cols = [_column(evidence[key], perm) for key in keys]
    ev_list: list[dict[str, Any]] = []
    for vals, h in zip(zip(*cols, strict=True) if cols else ((),) * len(perm), hold_list, strict=True):
        e: dict[str, Any] = dict(zip(keys, vals, strict=True))
        e["holds"] = h
        ev_list.append(e)
    n_hold = int(np.count_nonzero(holds))
    parts = []
    for k in perm[:3]:
        mark = "" if holds[k] else ", does not hold"
        parts.append(f"{name(scene, rows[k])} ({describe(k)}{mark})")
    if len(perm) > 3:
        parts.append(f"{len(perm) - 3} more")
    msg = f"{headline}: {n_hold} of {len(rows)} candidates hold. Best first: " + "; ".join(parts) + "."
    return ToolResult(
        tool=tool,
        ids=[int(i) for i in ids[perm].tolist()],
        scores=np.asarray(scores, float)[perm].tolist(),
        evidence=ev_list,
        message=msg,
        notes=notes or {},
        holds=hold_list,
    )


def _plain(v: Any) -> Any:
    """One evidence value as a plain one: bools and ints as such, floats rounded (non-finite: None)."""
    if isinstance(v, np.bool_ | bool):
        return bool(v)
    if isinstance(v, np.integer | int):
        return int(v)
    if isinstance(v, np.floating | float):
        return _r(float(v), 4) if np.isfinite(v) else None
    return v


def _column(col: np.ndarray | list[Any], perm: np.ndarray) -> list[Any]:
    """An evidence column in ranking order as plain values (:func:`_plain` per value; a numeric array is
    converted as a whole)."""
    if isinstance(col, np.ndarray) and col.ndim == 1 and col.dtype.kind in "biuf":
        vals = col[perm].tolist()  # Python bools / ints / floats
        if col.dtype.kind == "f":
            return [round(v, 4) if isfinite(v) else None for v in vals]
        return vals
    return [_plain(col[k]) for k in perm]


def anchor_ids_of(scene: Scene, a_rows: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Object ids of the anchors picked per target (``k`` indexes ``a_rows``)."""
    return scene.ids[np.asarray(a_rows)[np.asarray(k)]]


def anchor_phrase(scene: Scene, a_rows: np.ndarray) -> str:
    if len(a_rows) == 1:
        return name(scene, int(a_rows[0]))
    labels = sorted({scene.labels[r] for r in a_rows})
    return f"{len(a_rows)} anchors ({', '.join(labels)})"
