"""First-party exporters: ``json`` (scene_graph.json), ``mujoco`` (an MJCF scene folder),
``urdf`` (a URDF scene folder; both share ``sim_model``) and ``viewer`` (one offline HTML
page)."""

from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_register(registry):
    from . import json_export, mujoco_mjcf, urdf, viewer

    json_export.register(registry)
    mujoco_mjcf.register(registry)
    urdf.register(registry)
    viewer.register(registry)
