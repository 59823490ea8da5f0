"""Scene graphs: objects, workspace-normalised boxes, relation tensors, JSON io.

The layout sampler is :mod:`nsman.scene.sample` (also a CLI, so not imported here)."""

from nsman.scene.graph import Grasp, SceneGraph, SceneObject, Workspace
from nsman.scene.io import SceneValidationError, load_scene, save_scene, scene_from_dict, scene_to_dict

__all__ = [
    "Grasp", "SceneGraph", "SceneObject", "SceneValidationError", "Workspace",
    "load_scene", "save_scene", "scene_from_dict", "scene_to_dict",
]
