"""Rerun views of the twin: geometric, physical and semantic layers on one timeline.

One concept per module: `paths` (entity layout and timeline), `robot` (TIAGo meshes posed by
Pinocchio FK), `household` (objects as boxes), `semantic` (labels, state colours, relations, map),
`physical` (trajectories, end-effector path, grasp poses, contacts), `blueprint`, `scene` (a home's
objects logged and kept current), `live` (a World's changes streamed as they are committed) and
`viewer` (starting a viewer on 127.0.0.1); the main job's recording is `semantic_twin.app.demo`. Every function takes the
`rr.RecordingStream` explicitly; nothing uses Rerun's global recording.
"""

from .blueprint import twin_blueprint
from .household import log_objects, object_box
from .paths import TIMELINE, set_time
from .physical import log_contacts, log_grasp_poses, send_ee_path, log_planned_path
from .robot import RobotView
from .semantic import log_map, log_questions, log_relations, log_semantic_labels, state_color

__all__ = [
    "TIMELINE", "RobotView", "log_contacts", "log_grasp_poses", "log_map", "log_objects",
    "log_planned_path", "log_questions", "log_relations", "log_semantic_labels", "object_box",
    "send_ee_path", "set_time", "state_color", "twin_blueprint",
]
