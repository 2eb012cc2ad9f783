"""First-party exporters: ``json`` (scene_graph.json), ``mujoco`` (an MJCF scene folder),
``urdf`` (a URDF scene folder; both share ``sim_model``), ``viewer`` (one offline HTML
page), ``ply`` (points and Gaussians), ``glb`` (part meshes) and ``rerun`` (a recording)."""

from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_register(registry):
    from . import glb_export, json_export, mujoco_mjcf, ply_export, rerun_export, urdf, viewer

    for module in (json_export, mujoco_mjcf, urdf, viewer, ply_export, glb_export,
                   rerun_export):
        module.register(registry)
