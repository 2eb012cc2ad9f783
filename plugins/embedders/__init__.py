"""Embedders: one feature vector per detection."""

from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_register(registry) -> None:  # type: ignore[no-untyped-def]
    from . import color_hist

    color_hist.register(registry)

    from . import clip, combined, dino, visual

    for module in (dino, clip, visual, combined):
        module.register(registry)

    from . import onnx_embedder

    onnx_embedder.register(registry)

    from ..learned import embedder as learned  # onnxruntime is imported only when built

    learned.register(registry)
