"""Reasoners: name objects and parts, their motion, materials and relations."""

from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_register(registry) -> None:  # type: ignore[no-untyped-def]
    from . import rules

    rules.register(registry)
