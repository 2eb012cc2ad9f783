"""First-party exporters: ``json`` (scene_graph.json) and ``mujoco`` (an MJCF scene folder)."""

from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_register(registry):
    from . import json_export, mujoco_mjcf

    json_export.register(registry)
    mujoco_mjcf.register(registry)
