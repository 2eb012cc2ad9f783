"""The plugin conformance kit: contract checks and tiny synthetic inputs for backends.

A plugin author tests a backend against the interface the pipeline relies on with one
call, from pytest, with no data::

    from physgraph_core.testing import check_detector, synthetic_frame

    def test_my_detector():
        check_detector(MyDetector(MyConfig()), synthetic_frame(), min_detections=1)

or checks every plugin a package registers, built from its default config as
``physgraph run`` builds it::

    from physgraph_core.registry import load_registry
    from physgraph_core.testing import check_plugin, parametrize_plugins

    @parametrize_plugins(package="my-physgraph-plugin")
    def test_conformance(kind, name, tmp_path):
        check_plugin(load_registry(), kind, name, tmp_dir=tmp_path)

Every ``check_*`` raises ``AssertionError`` naming the backend, the call and the broken
rule. See ``docs/writing-a-plugin.md``.
"""

from .common import MOTIONS
from .conformance import check_plugin, installed_plugins, parametrize_plugins
from .datasets import check_dataset
from .detectors import check_detector
from .embedders import check_embedder
from .exporters import check_exporter
from .maps import check_gaussians, check_map_backend, check_render
from .part_segmenters import check_part_segmenter
from .reasoners import check_query_reasoner, check_reasoner
from .synthetic import (
    cabinet_aabb,
    empty_frame,
    look_at,
    synthetic_detections,
    synthetic_feature,
    synthetic_frame,
    synthetic_graph,
    synthetic_intrinsics,
    synthetic_pose,
    synthetic_relation_query,
    synthetic_view,
)

__all__ = [
    "MOTIONS",
    "cabinet_aabb",
    "check_dataset",
    "check_detector",
    "check_embedder",
    "check_exporter",
    "check_gaussians",
    "check_map_backend",
    "check_part_segmenter",
    "check_plugin",
    "check_query_reasoner",
    "check_reasoner",
    "check_render",
    "empty_frame",
    "installed_plugins",
    "look_at",
    "parametrize_plugins",
    "synthetic_detections",
    "synthetic_feature",
    "synthetic_frame",
    "synthetic_graph",
    "synthetic_intrinsics",
    "synthetic_pose",
    "synthetic_relation_query",
    "synthetic_view",
]
