"""Pydantic read shapes of the robot endpoints: robot state, commands, claims, jobs and their consistency report.

Documentation only: the handlers return pre-serialised JSON.
"""

from __future__ import annotations

from typing import Any, Optional

from pydantic import BaseModel, ConfigDict, Field

_HOME_FRAME = "m, in the home frame (the map frame of the home's robots)"

_TIME = "epoch seconds"


class BaseOut(BaseModel):
    """A robot's base pose in the home frame."""

    x: float = Field(description=f"x of the base, {_HOME_FRAME}")
    y: float = Field(description=f"y of the base, {_HOME_FRAME}")
    yaw: float = Field(description="heading of the base about the vertical z axis, rad")


class RobotStateOut(BaseModel):
    """A robot's state: joints, base pose, time and the object in its hand."""

    robot: str = Field(description="id of the robot")
    time: float = Field(description=f"when the state was measured, {_TIME}")
    joints: dict[str, float] = Field(description="URDF joint name → position (rad, or m for torso_lift_joint)")
    base: BaseOut = Field(description="where the base stands")
    held: Optional[str] = Field(description="id of the object in the gripper, null if none")


class CommandOut(BaseModel):
    """A command to a robot and its life so far; the command's own fields (trajectory, goal, close) come along."""

    model_config = ConfigDict(extra="allow", json_schema_extra={
        "additionalProperties": {"description": "the command body's own fields: trajectory, goal or close"}})

    id: str = Field(description="command id (c1, c2, …)")
    home: str = Field(description="id of the robot's home")
    robot: str = Field(description="id of the robot")
    kind: str = Field(description="arm_trajectory, torso_trajectory, head_trajectory, move_base or gripper")
    status: str = Field(description="queued → sent → done | failed | timed_out | cancelled")
    reason: str = Field(description="why it reached its status (empty while queued)")
    duration_s: float = Field(description="nominal duration, s")
    timeout_s: float = Field(description="after this long running it is timed_out, s")
    tolerance: dict[str, float] = Field(description="allowed final error: joints in rad (m for the torso), "
                                                    "base position in m and yaw in rad")
    created: float = Field(description=f"when it was queued, {_TIME}")
    sent_at: Optional[float] = Field(description=f"when the bridge claimed it, {_TIME}; null before")
    finished_at: Optional[float] = Field(description=f"when it ended, {_TIME}; null while running")
    job: Optional[str] = Field(description="id of the job that sent it, null for a command sent by hand")
    targets: Optional[dict[str, float]] = Field(None, description="joint → final position it drives to (rad, m "
                                                                  "for the torso); absent for move_base")
    final_state: Optional[dict[str, Any]] = Field(None, description="the robot's state when it ended: time "
                                                                    "(epoch s), joints, base; absent before")


class CommandsOut(BaseModel):
    """A robot's commands, oldest first."""

    commands: list[CommandOut] = Field(description="the commands, oldest first")


class ClaimOut(BaseModel):
    """What the robot's bridge should run."""

    commands: list[CommandOut] = Field(description="the commands handed over by this claim, now `sent`")
    active: list[str] = Field(description="ids of every command of the robot that is running")


class JobStepOut(BaseModel):
    """One step of a job: a plan step, its commands and what it committed."""

    model_config = ConfigDict(extra="allow", json_schema_extra={
        "additionalProperties": {"description": "the plan step's own fields (action, object, arguments)"}})

    status: str = Field(description="pending, running, done, failed or cancelled")
    reason: str = Field(description="why it reached its status")
    commands: list[CommandOut] = Field(description="the commands the step sent, in order")
    committed: list[str] = Field(description="ids of the objects the step wrote to the twin when done")


class JobOut(BaseModel):
    """A task's execution on a robot."""

    id: str = Field(description="job id (j1, j2, …)")
    home: str = Field(description="id of the home")
    robot: str = Field(description="id of the robot executing it")
    task: str = Field(description="the task's action")
    object: str = Field(description="id of the object the task is on")
    status: str = Field(description="running, done, failed or cancelled")
    reason: str = Field(description="why it reached its status")
    created: float = Field(description=f"when it started, {_TIME}")
    finished_at: Optional[float] = Field(description=f"when it ended, {_TIME}; null while running")
    plan_reason: str = Field(description="the feasibility verdict's reason")
    steps: list[JobStepOut] = Field(description="the plan's steps, in order")


class ConsistencyOut(BaseModel):
    """How closely the robot followed the commands of a job, and how late the twin saw it."""

    job: str = Field(description="job id")
    status: str = Field(description="the job's status")
    tolerances: dict[str, Any] = Field(description="the tolerances judged against (rad, m)")
    within_tolerance: bool = Field(description="true if every command ended within tolerance")
    violations: list[str] = Field(description="what ended outside its tolerance, and by how much")
    trajectories: list[Any] = Field(description="per trajectory command: commanded vs reported joints, RMS and max "
                                                "error (rad) and lag (s)")
    base: list[Any] = Field(description="per move_base: goal vs final pose (m, rad)")
    twin_vs_robot: Optional[dict[str, Any]] = Field(description="latency of the twin behind the robot's reports "
                                                                "(latency_s: p50, p99, …), s; null without samples")
