"""Map backends: how each object's 3D geometry is represented and merged."""

from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_register(registry) -> None:  # type: ignore[no-untyped-def]
    from . import gaussian, points, tsdf

    gaussian.register(registry)
    points.register(registry)
    tsdf.register(registry)
