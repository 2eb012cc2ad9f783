"""PhysGraph core: typed data, stage interfaces, the plugin registry and the pipeline."""

import os as _os

__version__ = "0.1.0"

# MuJoCo picks its OpenGL back end when it is first imported; with no display the
# default (GLFW) cannot render, so headless machines get EGL unless the user chose.
if not _os.environ.get("DISPLAY"):
    _os.environ.setdefault("MUJOCO_GL", "egl")
