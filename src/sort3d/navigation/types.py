"""The navigation layer's typed values: a ``Waypoint``, a planned ``NavStep`` and a ``Route``.

``sort3d.navigation.waypoints`` produces them; the engine puts ``Route.steps`` on its result as they
are. ``to_dict()`` gives the JSON of ``sort3d ground`` (keys in a fixed order, absent optional
figures left out).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

# the statuses of a waypoint that leave the robot nowhere to go
FAILED = ("unreachable", "no_free_space")


@dataclass
class Waypoint:
    """Where the robot should stand for one navigation command, and which way it should face.

    ``x, y, z, yaw`` are ``None`` when no waypoint could be chosen: ``status`` says why (ok | too_close
    | far | approximate | unreachable | no_free_space) and ``reason`` explains. The planner's other
    figures: where the free space came from, a note on the robot's start, the footprint distances to
    the two objects of a ``go_between``, and the target id(s)."""

    status: str
    x: float | None = None
    y: float | None = None
    z: float | None = None
    yaw: float | None = None
    distance_to_target: float | None = None
    reason: str | None = None
    free_space_source: str | None = None
    start_note: str | None = None
    distance_to_a: float | None = None
    distance_to_b: float | None = None
    target_id: int | None = None  # go_near
    target_ids: list[int] | None = None  # go_between

    @property
    def has_pose(self) -> bool:
        return self.x is not None and self.y is not None and self.z is not None

    def position(self) -> np.ndarray | None:
        """The waypoint as an (x, y, z) array, ``None`` when there is none."""
        if self.x is None or self.y is None or self.z is None:
            return None
        return np.array([self.x, self.y, self.z], dtype=float)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"x": self.x, "y": self.y, "z": self.z, "yaw": self.yaw,
                               "distance_to_target": self.distance_to_target, "status": self.status}
        if self.reason is not None:
            out["reason"] = self.reason
        for key in ("free_space_source", "start_note", "distance_to_a", "distance_to_b", "target_id"):
            value = getattr(self, key)
            if value is not None:
                out[key] = value
        if self.target_ids is not None:
            out["target_ids"] = list(self.target_ids)
        return out


class Command(Protocol):
    """A navigation command on object ids (``sort3d.program`` produces them as ``NavCommand``)."""

    @property
    def command(self) -> str: ...  # go_near | go_between

    @property
    def ids(self) -> Sequence[int]: ...


class PlannedCommand(Command, Protocol):
    """A command as the executor records it: with the objects' labels, its program step and why."""

    @property
    def labels(self) -> Sequence[str]: ...

    @property
    def step(self) -> int: ...

    @property
    def why(self) -> str: ...


@dataclass
class NavStep:
    """One navigation command of a route with its waypoint (``None`` when planning failed)."""

    command: str  # go_near | go_between
    ids: list[int]
    labels: list[str]
    step: int
    why: str
    waypoint: Waypoint | None
    status: str

    def to_dict(self) -> dict[str, Any]:
        return {"command": self.command, "ids": list(self.ids), "labels": list(self.labels), "step": self.step,
                "why": self.why, "waypoint": None if self.waypoint is None else self.waypoint.to_dict(),
                "status": self.status}


@dataclass
class Route:
    """The planned steps of a sequence of navigation commands, and what went wrong planning them."""

    steps: list[NavStep] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
