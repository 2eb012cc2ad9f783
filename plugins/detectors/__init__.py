"""Detectors: instance masks per frame."""

from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_register(registry) -> None:  # type: ignore[no-untyped-def]
    from . import geometric

    geometric.register(registry)
