"""The Hydra job behind ``physgraph run``: compose, build backends, run, write outputs.

Each run directory holds Hydra's config snapshot (``.hydra/``), ``status.json``
(``physgraph_core.sweep``), ``scene_graph.json`` and the other exporters' outputs,
``geometry.npz`` (object and part points, for the point-based metrics of ``physgraph
eval``), ``provenance.json`` (``physgraph_core.provenance``) and, where the data carries
ground truth, ``metrics.json``. A dataset-level run (``dataset=suite``) puts each scene's
outputs in ``scenes/<name>/`` and the pooled metrics in ``metrics.json``.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from ..atomic import write_json
from ..errors import ConfigError, InputError
from ..interfaces import DataSource, SceneCollection
from ..metrics import GroundTruth, evaluate_job, load_ground_truth
from ..metrics.pooled import pool_metrics
from ..pipeline.params import PipelineParams, check_params, unknown_key
from ..pipeline.run import Components, build_scene_graph
from ..point_sets import PointSets, graph_points, save_points
from ..progress import progress_task
from ..provenance import (
    config_digest,
    input_fingerprint,
    redact,
    run_provenance,
    seed_everything,
)
from ..registry import MULTI_KINDS, Registry, load_registry
from ..sweep import (
    call_hydra,
    clear_outputs,
    is_done,
    mark_done,
    mark_failed,
    mark_running,
    record_outputs,
    redact_snapshot,
    reject_unknown,
    run_recorded,
)
from ..types import SceneGraph

log = logging.getLogger("physgraph")


@dataclass
class RunResult:
    out_dir: Path
    graph: SceneGraph
    outputs: list[Path]
    metrics: dict[str, Any] | None
    scenes: list[str] | None = None  # a dataset-level run: its scenes (graph left empty)


DETECTIONS_FILE = "detections.json"  # each frame's detections and the object each joined
STAGES = ("detector", "embedder", "map", "part_segmenter", "reasoner")


def pipeline_params(cfg: DictConfig) -> PipelineParams:
    """The ``pipeline`` node, validated against ``PipelineParams`` (names the bad key)."""
    bad = unknown_key(cfg.get("pipeline") or {})
    if bad is not None:
        raise ConfigError(f"unknown config key {bad}: not a pipeline parameter "
                          "(physgraph_core/pipeline/params.py)")
    try:
        merged = OmegaConf.merge(OmegaConf.structured(PipelineParams), cfg.get("pipeline") or {})
        params: PipelineParams = OmegaConf.to_object(merged)  # type: ignore[assignment]
    except OmegaConfBaseException as exc:
        first = str(exc.msg).splitlines()[0]  # OmegaConf appends full_key/object_type lines
        raise ConfigError(f"invalid config value at 'pipeline.{exc.full_key}': {first}") from None
    check_params(params)
    return params


def exporter_nodes(cfg: DictConfig) -> list[tuple[str, DictConfig]]:
    """The selected exporters: ``exporter`` maps each exporter's name to its config."""
    node = cfg.get("exporter") or {}
    return [(str(key), node[key]) for key in node]


def build_components(cfg: DictConfig, registry: Registry) -> tuple[Components, list]:
    """The five stage backends and the exporters the config selects."""
    components = Components(
        detector=registry.create("detector", cfg.detector, "detector"),
        embedder=registry.create("embedder", cfg.embedder, "embedder"),
        map=registry.create("map", cfg.map, "map"),
        part_segmenter=registry.create("part_segmenter", cfg.part_segmenter, "part_segmenter"),
        reasoner=registry.create("reasoner", cfg.reasoner, "reasoner"),
    )
    exporters = [(name, registry.create("exporter", node, f"exporter.{name}"))
                 for name, node in exporter_nodes(cfg)]
    return components, exporters


def run_scene(cfg: DictConfig, source: DataSource, out_dir: Path, registry: Registry,
              config: dict[str, Any], digest: str | None = None) -> RunResult:
    """One scene: build the graph, export, write geometry, provenance and metrics (the
    previous run's listed outputs deleted first, this run's listed in ``outputs.json``).
    Ground truth is read and checked first, so a bad file costs no pipeline run."""
    clear_outputs(out_dir)
    params = pipeline_params(cfg)
    seed_everything(params.seed)
    components, exporters = build_components(cfg, registry)
    scene_dir = Path(source.root) if source.root is not None else None
    truth = ground_truth_of(source, scene_dir)
    usage_file = components.reasoner.set_run_dir(out_dir)  # a model reasoner's call log
    run_info: dict[str, Any] = {}
    log.info("scene %s: %d frames; %s", scene_dir or "(in memory)", len(source),
             ", ".join(f"{kind}={cfg[kind].name}" for kind in STAGES))
    show = bool(cfg.get("progress", True))
    t0 = time.perf_counter()
    detections: list[dict[str, Any]] = []
    graph = build_scene_graph(source, components, params, progress=show, run_info=run_info,
                              detections=detections)
    log.info("graph: %d objects, %d parts, %d joints, %d edges in %.1f s", len(graph.objects),
             sum(len(o.parts) for o in graph.objects),
             sum(1 for o in graph.objects for p in o.parts if p.joint is not None),
             len(graph.edges), time.perf_counter() - t0)
    graph.provenance["config"] = redact(config)  # the graph is shared: no secrets in it
    # before the exporters: the rerun recording shows them on their frames
    detection_file = write_json(out_dir / DETECTIONS_FILE, {
        "format": "physgraph-detections", "version": 1, "frames": detections})
    outputs, points = export_all(graph, exporters, out_dir, show)
    outputs.append(detection_file)
    if usage_file is not None and usage_file.is_file():
        outputs.append(usage_file)
    record = {**{k: v for k, v in graph.provenance.items() if k != "config"}, **run_info}
    write_json(out_dir / "provenance.json",
               run_provenance(config, scene_dir, record, out_dir, digest))
    metrics = None
    if truth is not None:  # plus gt/points.npz, geometry.npz, affordances where they exist
        metrics, answers = score(graph, points, truth, out_dir, show)
        outputs.extend(answers)
    record_outputs(out_dir, [*outputs, out_dir / "provenance.json", out_dir / "metrics.json"])
    return RunResult(out_dir, graph, outputs, metrics)


def ground_truth_of(source: DataSource, scene_dir: Path | None) -> GroundTruth | None:
    """The source's ground truth with its points, queries and visibility, validated now."""
    gt = source.ground_truth()
    if gt is None:
        return None
    return load_ground_truth(scene_dir, gt) if scene_dir is not None else GroundTruth(gt)


def export_all(graph: SceneGraph, exporters: list, out_dir: Path, show: bool
               ) -> tuple[list[Path], PointSets]:
    """Every exporter's files, then ``geometry.npz`` (the points ``eval`` scores)."""
    outputs: list[Path] = []
    with progress_task("export", len(exporters) + 1, show) as task:
        for name, exporter in exporters:
            task.describe(f"export {name}")
            t0 = time.perf_counter()
            files = exporter.export(graph, out_dir)
            outputs.extend(files)
            log.info("exporter %s: %d files in %.1f s", name, len(files),
                     time.perf_counter() - t0)
            task.advance()
        task.describe("export geometry.npz")
        points = graph_points(graph)
        outputs.append(save_points(out_dir / "geometry.npz", points))
        task.advance()
        task.describe("export")
    return outputs, points


def score(graph: SceneGraph, points: PointSets, truth: GroundTruth, out_dir: Path,
          show: bool) -> tuple[dict[str, Any], list[Path]]:
    """``metrics.json``, after answering the scene's task queries (``affordances.json``)
    with the offline query reasoner; returns the metrics and the answers file, if any."""
    from ..queries import answer_truth_queries

    written: list[Path] = []
    with progress_task("scoring", 2 if truth.affordances is not None else 1, show) as task:
        if truth.affordances is not None:
            task.describe("scoring: task queries")
            _, records = answer_truth_queries(graph, points, truth)
            written.append(write_json(out_dir / "affordances.json", {"answers": records}))
            task.advance()
        task.describe("scoring: metrics")
        metrics = evaluate_job(graph, truth, out_dir)
        write_json(out_dir / "metrics.json", metrics)
        task.advance()
        task.describe("scoring")
    return metrics, written


def run_collection(cfg: DictConfig, scenes: SceneCollection, out_dir: Path,
                   registry: Registry, config: dict[str, Any]) -> RunResult:
    """Every scene into ``scenes/<name>/`` (kept when done with the same config, code and
    input: a rerun resumes), a failed scene recorded and skipped, then the pooled
    ``metrics.json``. A config error stops the run at once (it would fail every scene)."""
    build_components(cfg, registry)  # a bad backend config fails here, once
    clear_outputs(out_dir)  # the top level only: done scenes in scenes/ are kept
    rows: dict[str, dict[str, Any]] = {}
    failed: dict[str, str] = {}
    names = scenes.scene_names()
    for i, name in enumerate(names):
        scene_dir = out_dir / "scenes" / name
        digest, started = "", time.perf_counter()
        try:
            source = scenes.open(name)
            digest = config_digest(config, drop=("dataset.scenes",), scene=name,
                                   input=input_fingerprint(source.root))
            if is_done(scene_dir, digest):
                log.info("scene %s: done before, kept", name)
            else:
                log.info("[%d/%d] scene %s", i + 1, len(names), name)
                started = mark_running(scene_dir, digest)
                run_scene(cfg, source, scene_dir, registry, config, digest)
                mark_done(scene_dir, digest, started)
        except ConfigError:
            raise
        except Exception as exc:  # noqa: BLE001 - recorded; the other scenes go on
            mark_failed(scene_dir, digest, started, exc)
            failed[name] = f"{type(exc).__name__}: {exc}"
            log.error("physgraph: scene %s failed: %s", name, exc)
            continue
        metrics_file = scene_dir / "metrics.json"
        if metrics_file.is_file():
            rows[name] = json.loads(metrics_file.read_text())
    metrics = None
    if rows:
        metrics = {**pool_metrics(list(rows.values())), "n_scenes": len(rows),
                   "per_scene": {n: pool_metrics([m]) for n, m in rows.items()}}
        write_json(out_dir / "metrics.json", metrics)
    else:  # no ground truth (or nothing finished): no figures, not an old run's
        (out_dir / "metrics.json").unlink(missing_ok=True)
    write_json(out_dir / "scenes.json", {"scenes": names, "failed": failed})
    done = [n for n in names if n not in failed]
    write_json(out_dir / "provenance.json", collection_provenance(config, scenes, out_dir, done))
    record_outputs(out_dir, [out_dir / n for n in ("metrics.json", "scenes.json",
                                                   "provenance.json")])
    if failed:
        raise InputError(f"{len(failed)} of {len(names)} scenes failed: "
                         + "; ".join(f"{n}: {e}" for n, e in failed.items()), path=out_dir)
    return RunResult(out_dir, SceneGraph(), [out_dir / "scenes"], metrics, scenes=names)


def collection_provenance(config: dict[str, Any], scenes: SceneCollection, out_dir: Path,
                          names: list[str]) -> dict[str, Any]:
    """The run's record: each scene's input hash and LLM cache counts, read back from the
    scenes' own ``provenance.json`` (no data is hashed twice)."""
    inputs: dict[str, Any] = {}
    cache = {"hits": 0, "misses": 0}
    for name in names:
        try:
            scene = json.loads((out_dir / "scenes" / name / "provenance.json").read_text())
        except (OSError, ValueError):
            continue
        inputs[name] = (scene.get("input") or {}).get("sha256")
        for key in cache:
            cache[key] += int((scene.get("llm_cache") or {}).get(key, 0))
    record = run_provenance(config, None, {})
    record["input"] = {"root": str(scenes.root or ""), "scenes": inputs}
    record["llm_cache"] = cache
    return record


def run_job(cfg: DictConfig, out_dir: Path, registry: Registry | None = None,
            digest: str | None = None) -> RunResult:
    """Everything one run does, given its composed config and output folder (``digest``:
    the resume digest the run is recorded under)."""
    registry = registry or load_registry()
    pipeline_params(cfg)  # a bad pipeline key fails before any data is read
    source = registry.create("dataset", cfg.dataset, "dataset")
    config = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(config, dict)
    if isinstance(source, SceneCollection):
        return run_collection(cfg, source, out_dir, registry, config)
    return run_scene(cfg, source, out_dir, registry, config, digest)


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
        multirun = HydraConfig.get().mode.name == "MULTIRUN"
        redact_snapshot(out_dir)

        def digest_of() -> str:
            config = OmegaConf.to_container(cfg, resolve=True)
            assert isinstance(config, dict)
            return config_digest(config, input=input_fingerprint(
                OmegaConf.select(cfg, "dataset.path", default=None)))

        done = run_recorded(out_dir, multirun, digest_of,
                            lambda digest: run_job(cfg, out_dir, registry, digest), status)
        if done is None:
            return
        result, digest, started = done
        mark_done(out_dir, digest, started)
        from .summary import print_summary

        print_summary(result)

    if "-m" in argv or "--multirun" in argv:  # one unknown plugin name must not stop all
        argv = reject_unknown(argv, {kind: registry.names(kind) for kind in STAGES + ("dataset",)})
    return call_hydra(_main, "physgraph run", argv, status)


__all__ = ["MULTI_KINDS", "RunResult", "hydra_entry", "run_job"]
