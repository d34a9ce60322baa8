"""Request bodies of the HTTP service (pydantic; shown in the OpenAPI schema at ``/docs``)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictInt

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]


class RobotPose(BaseModel):
    """The robot's position in the scene frame (metres, z up); ``yaw`` (radians) is accepted for
    ROS-style poses and not used by the waypoint planner."""

    model_config = ConfigDict(extra="forbid")
    x: FiniteFloat
    y: FiniteFloat
    z: FiniteFloat | None = None
    yaw: FiniteFloat | None = None


class GroundRequest(BaseModel):
    """``POST /scenes/{scene_id}/ground``."""

    model_config = ConfigDict(extra="forbid")
    utterance: str = Field(description="The sentence, e.g. 'the chair closest to the closet door'.")
    engine: Literal["offline", "llm"] | None = Field(
        default=None, description="offline (the server's default unless set with --engine) or llm."
    )
    robot_pose: RobotPose | list[FiniteFloat] | None = Field(
        default=None, description="{x, y[, z, yaw]} or [x, y(, z)]: used for the reachability of waypoints."
    )
    session_id: str | None = Field(
        default=None, min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.:-]+$",
        description="A conversation: follow-ups ('no, the other one', 'yes', 'and then go to the sofa') are "
        "read against this session's previous answer in the same scene. Sessions live in the scene store "
        "(memory, sqlite or Redis), so every worker and instance sharing it sees them; at most 1000, each "
        "expiring 1 hour after its last turn; deleting the scene drops them.",
    )


class StatelessGroundRequest(GroundRequest):
    """``POST /ground``: the scene travels with the request and is not stored."""

    scene: dict[str, Any] = Field(description="A native scene document (docs/formats.md).")


class ObjectPatch(BaseModel):
    """``PATCH /scenes/{scene_id}/objects``: applied atomically (``sort3d.scene.edit.apply_object_patch``)."""

    model_config = ConfigDict(extra="forbid")
    upsert: list[dict[str, Any]] = Field(default_factory=list, description="Objects to add, or to replace by id.")
    delete: list[StrictInt] = Field(default_factory=list, description="Ids of objects to remove (unknown ids: 422).")
