"""Rerun views of the twin: geometric, physical and semantic layers on one timeline.

One concept per module: `paths` (entity layout and timeline), `robot` (TIAGo meshes posed by
Pinocchio FK), `household` (objects as boxes), `semantic` (labels, state colours, relations, map),
`physical` (trajectories, end-effector path, grasp poses, contacts), `blueprint` and `plan`
(step playback); the main job's recording is `semantic_twin.app.demo`. Every function takes the
`rr.RecordingStream` explicitly; nothing uses Rerun's global recording.
"""

from .blueprint import twin_blueprint
from .household import log_objects, object_box
from .paths import TIMELINE, set_time
from .physical import log_contacts, log_grasp_poses, send_ee_path, log_planned_path
from .plan import PlanStep, play_plan
from .robot import RobotView
from .semantic import log_map, log_questions, log_relations, log_semantic_labels, state_color

__all__ = [
    "TIMELINE", "PlanStep", "RobotView", "log_contacts", "log_grasp_poses", "log_map", "log_objects",
    "log_planned_path", "log_questions", "log_relations", "log_semantic_labels", "object_box", "play_plan",
    "send_ee_path", "set_time", "state_color", "twin_blueprint",
]
