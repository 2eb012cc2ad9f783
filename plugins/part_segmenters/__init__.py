"""Part segmenters: split one object's mask in a key frame into part masks."""

from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_register(registry) -> None:  # type: ignore[no-untyped-def]
    from . import geometric, oracle

    geometric.register(registry)
    oracle.register(registry)

    from . import sam  # onnxruntime is imported only when the segmenter is built

    sam.register(registry)

    from ..learned import part_segmenter as learned  # onnxruntime is imported only when built

    learned.register(registry)
