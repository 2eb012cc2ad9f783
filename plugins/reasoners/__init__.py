"""Reasoners: name objects and parts, their motion, materials and relations."""

from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_register(registry) -> None:  # type: ignore[no-untyped-def]
    from . import litellm_reasoner, query_llm, query_offline, rules

    rules.register(registry)
    litellm_reasoner.register(registry)
    query_offline.register(registry)
    query_llm.register(registry)

    from ..learned import reasoner as learned  # onnxruntime is imported only when built

    learned.register(registry)
