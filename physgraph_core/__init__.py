"""PhysGraph core: typed data, stage interfaces, the plugin registry and the pipeline."""

import os as _os
import sys as _sys

__version__ = "0.1.0"

# MuJoCo picks its OpenGL back end when it is first imported; with no display the
# default (GLFW) cannot render, so headless Linux machines get EGL unless the user
# chose (MuJoCo accepts egl only on Linux).
if _sys.platform.startswith("linux") and not _os.environ.get("DISPLAY"):
    _os.environ.setdefault("MUJOCO_GL", "egl")
