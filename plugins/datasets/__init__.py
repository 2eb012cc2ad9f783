"""First-party dataset readers: ``scene`` (PhysGraph scene folder), ``suite`` (every
scene folder under one folder), ``replica``, ``scannet``,
``tum`` and ``redwood``. MultiScan annotations load as ground truth via ``multiscan``."""

from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_register(registry):
    from . import redwood, replica, scannet, scene_folder, suite, tum
    scene_folder.register(registry); suite.register(registry); replica.register(registry)
    scannet.register(registry); tum.register(registry); redwood.register(registry)
