"""Size ordering: ``order_smallest_to_largest`` by a chosen metric."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, Field

from ...scene import geometry as geo
from ...scene.model import Scene
from ..registry import ObjRef, ToolError, ToolResult, register, resolve_ref
from ._common import STRICT, name, ranked, target_field

SIZE_TIE_FACTOR = 1.2  # IRef-VLA's "small"/"big" margin: within 20% of the smallest counts as smallest

_UNITS = {"volume": "m^3", "footprint": "m^2", "largest_face": "m^2", "height": "m", "length": "m"}


class SizeArgs(BaseModel):
    model_config = STRICT
    target: ObjRef = target_field()
    metric: Literal["volume", "footprint", "largest_face", "height", "length"] = Field(
        "volume",
        description="What 'size' means: 'volume' (bulk; default, for big/small), 'footprint' (floor area), "
        "'largest_face' (area of the biggest box face, for flat things like boards and pictures), "
        "'height' (tall/short), 'length' (longest side, for long/short).",
    )


@register(
    "order_smallest_to_largest",
    SizeArgs,
    "Targets ordered from smallest to largest by the chosen metric. Take the first id for 'smallest / "
    "shortest', the last for 'largest / biggest / tallest / longest'. Evidence: the metric value.",
    category="order",
)
def order_smallest_to_largest(scene: Scene, target: ObjRef, metric: str = "volume") -> ToolResult:
    t = resolve_ref(scene, target, "target")
    try:
        v = geo.size_metric(scene, t, metric)
    except ValueError as e:
        raise ToolError(str(e)) from None
    holds = v <= SIZE_TIE_FACTOR * v.min() + 1e-12
    unit = _UNITS[metric]
    res = ranked(
        "order_smallest_to_largest",
        scene,
        t,
        scores=-v,
        holds=holds,
        evidence={metric: v},
        describe=lambda j: f"{metric} {v[j]:.3g} {unit}",
        headline=f"smallest first by {metric} (holds = within 20% of the smallest)",
    )
    if len(res.ids) > 1:
        big = scene.index_of(res.ids[-1])
        res.message += f" Largest: {name(scene, big)} ({metric} {float(np.max(v)):.3g} {unit})."
    return res
