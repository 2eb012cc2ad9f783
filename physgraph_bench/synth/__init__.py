"""Synthetic scenes with exact ground truth: procedural furniture, a seeded room layout,
a CPU ray-casting renderer and a writer for the scene-folder format.

``physgraph demo`` uses ``build_demo_scene`` + ``write_scene`` to make the scene the
pipeline then reconstructs, and scores the result against ``gt/scene_graph.json``.
"""

from __future__ import annotations

from .assets import AssetSpec, JointSpec, PartSpec
from .materials import load_materials
from .render import render_frame
from .camera import CameraPath, look_at
from .scene import SceneSpec, build_demo_scene, default_intrinsics
from .writer import write_scene

__all__ = [
    "AssetSpec",
    "CameraPath",
    "JointSpec",
    "PartSpec",
    "SceneSpec",
    "build_demo_scene",
    "default_intrinsics",
    "load_materials",
    "look_at",
    "render_frame",
    "write_scene",
]
