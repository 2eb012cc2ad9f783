"""Detectors: instance masks per frame."""

from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_register(registry) -> None:  # type: ignore[no-untyped-def]
    from . import connected_components, geometric, oracle

    geometric.register(registry)
    oracle.register(registry)
    connected_components.register(registry)

    from . import onnx_detector

    onnx_detector.register(registry)

    from . import yolo_world  # ultralytics is imported only when the detector is built

    yolo_world.register(registry)

    from ..learned import detector as learned  # onnxruntime is imported only when built

    learned.register(registry)
