"""First-party dataset readers: ``scene`` (PhysGraph scene folder) and ``replica``."""

from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_register(registry):
    from . import replica, scene_folder
    scene_folder.register(registry); replica.register(registry)
