"""The Hydra job behind ``physgraph run``: compose, build backends, run, write outputs.

Each run directory holds Hydra's config snapshot (``.hydra/``), ``scene_graph.json``
and the other exporters' outputs, ``geometry.npz`` (object and part points, for the
point-based metrics of ``physgraph eval``), ``provenance.json`` and, where the data
carries ground truth, ``metrics.json``.
"""

from __future__ import annotations

import logging
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from ..atomic import write_json
from ..point_sets import graph_points, save_points
from ..errors import ConfigError, PhysGraphError
from ..metrics import evaluate_job
from ..pipeline.params import MASS_MODELS, PipelineParams
from ..pipeline.run import Components, build_scene_graph
from ..registry import MULTI_KINDS, Registry, load_registry
from ..types import SceneGraph

log = logging.getLogger("physgraph")


@dataclass
class RunResult:
    out_dir: Path
    graph: SceneGraph
    outputs: list[Path]
    metrics: dict[str, Any] | None


def pipeline_params(cfg: DictConfig) -> PipelineParams:
    """The ``pipeline`` node, validated against ``PipelineParams`` (names the bad key)."""
    try:
        merged = OmegaConf.merge(OmegaConf.structured(PipelineParams), cfg.get("pipeline") or {})
        params: PipelineParams = OmegaConf.to_object(merged)  # type: ignore[assignment]
    except OmegaConfBaseException as exc:
        raise ConfigError(f"invalid config value at 'pipeline.{exc.full_key}': {exc.msg}") from None
    if params.mass.model not in MASS_MODELS:
        raise ConfigError(f"pipeline.mass.model must be one of {list(MASS_MODELS)}, "
                          f"got {params.mass.model!r}")
    return params


def exporter_nodes(cfg: DictConfig) -> list[tuple[str, DictConfig]]:
    """The selected exporters: ``exporter`` maps each exporter's name to its config."""
    node = cfg.get("exporter") or {}
    return [(str(key), node[key]) for key in node]


def run_job(cfg: DictConfig, out_dir: Path, registry: Registry | None = None) -> RunResult:
    """Everything one run does, given its composed config and output folder."""
    registry = registry or load_registry()
    params = pipeline_params(cfg)
    source = registry.create("dataset", cfg.dataset, "dataset")
    components = Components(
        detector=registry.create("detector", cfg.detector, "detector"),
        embedder=registry.create("embedder", cfg.embedder, "embedder"),
        map=registry.create("map", cfg.map, "map"),
        part_segmenter=registry.create("part_segmenter", cfg.part_segmenter, "part_segmenter"),
        reasoner=registry.create("reasoner", cfg.reasoner, "reasoner"),
    )
    exporters = [(name, registry.create("exporter", node, f"exporter.{name}"))
                 for name, node in exporter_nodes(cfg)]
    graph = build_scene_graph(source, components, params, progress=bool(cfg.get("progress", True)))
    graph.provenance["config"] = OmegaConf.to_container(cfg, resolve=True)
    outputs: list[Path] = []
    for _, exporter in exporters:
        outputs.extend(exporter.export(graph, out_dir))
    outputs.append(save_points(out_dir / "geometry.npz", graph_points(graph)))
    write_json(out_dir / "provenance.json", graph.provenance)
    metrics = None
    gt = source.ground_truth()
    if gt is not None:  # plus gt/points.npz, geometry.npz, affordances where they exist
        root = getattr(source, "root", None)
        metrics = evaluate_job(graph, gt, out_dir, Path(root) if root is not None else None)
        write_json(out_dir / "metrics.json", metrics)
    return RunResult(out_dir, graph, outputs, metrics)


def hydra_entry(argv: list[str]) -> int:
    """Run the Hydra app with ``argv`` as its overrides (``-m`` for a sweep)."""
    import hydra
    from hydra.core.hydra_config import HydraConfig

    registry = load_registry()
    registry.store_configs()
    status = {"code": 0}

    @hydra.main(version_base="1.3", config_path="pkg://physgraph_conf", config_name="config")
    def _main(cfg: DictConfig) -> None:
        out_dir = Path(HydraConfig.get().runtime.output_dir)
        try:
            result = run_job(cfg, out_dir, registry)
        except PhysGraphError as exc:
            print(f"physgraph: error: {exc}", file=sys.stderr)
            status["code"] = 2
            if HydraConfig.get().mode.name == "MULTIRUN":
                write_json(out_dir / "error.json", {"error": str(exc)})
                return
            raise SystemExit(2) from None
        from .summary import print_summary

        print_summary(result)

    saved = sys.argv
    sys.argv = ["physgraph run", *argv]
    try:
        _main()
    finally:
        sys.argv = saved
    return status["code"]


__all__ = ["MULTI_KINDS", "RunResult", "hydra_entry", "run_job"]
