"""``physgraph bench``: how fast and how well the pipeline runs on the benchmark suites.

Each (scene, detector) run goes through the same ``SceneGraphBuilder`` as ``physgraph
run``, with the offline defaults for every other stage, and records per-stage time per
frame (load, detect, embed, lift, associate), perception frames per second (loading
included), reasoning time per object, peak resident memory, the objects mapped and the
paper's metrics against the scene's ground truth. Runs go in a fresh process each
(``isolate``) so the peak memory is that run's own. The ``scaling`` pair (a room with
~10 objects, a hall with ~100) gives the cost per frame against map size.
"""

from __future__ import annotations

import multiprocessing
import platform
import resource
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .metrics.pooled import pool_metrics

DEFAULT_DETECTORS = ("geometric",)
BASELINE = ("geometric", "connected_components")  # compared on instance IoU
BASELINE_STRIDE = 5  # every 5th frame: the baseline's whole-room masks are slow to map
STAGES = ("load", "detect", "embed", "lift", "associate")


def _components(detector: str, part_segmenter: str = "geometric") -> Any:
    from .pipeline.run import Components
    from .registry import load_registry

    reg = load_registry()
    return Components(reg.create("detector", {"name": detector}, "detector"),
                      reg.create("embedder", {"name": "color_hist"}, "embedder"),
                      reg.create("map", {"name": "gaussian"}, "map"),
                      reg.create("part_segmenter", {"name": part_segmenter}, "part_segmenter"),
                      reg.create("reasoner", {"name": "rules"}, "reasoner"))


def run_scene(scene_dir: str, detector: str, reasoning: bool = True, stride: int = 1,
              part_segmenter: str = "geometric") -> dict[str, Any]:
    """One benchmark run: timings, memory and metrics for ``detector`` on a scene (every
    ``stride``-th frame)."""
    from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

    from .metrics import evaluate
    from .metrics.files import load_ground_truth
    from .pipeline.run import SceneGraphBuilder
    from .point_sets import graph_points

    src = SceneFolderSource(SceneFolderConfig(path=scene_dir, stride=stride))
    comps = _components(detector, part_segmenter)
    src.load_gt_ids = comps.need_ground_truth_ids()
    builder = SceneGraphBuilder(comps, up=src.up, frame_lookup=src.frame)
    load_s = 0.0
    series: dict[str, list[float]] = {"frame": [], "ms": [], "objects": [], "rss_mb": []}
    t0 = time.perf_counter()
    for i in range(len(src)):
        t = time.perf_counter()
        frame = src.frame(i)
        load_s += time.perf_counter() - t
        builder.add_frame(frame)
        series["ms"].append(1000.0 * (time.perf_counter() - t))
        if i % SERIES_EVERY == 0 or i == len(src) - 1:  # growth with frames and map size
            series["frame"].append(i)
            series["objects"].append(builder.perception.n_mapped)
            series["rss_mb"].append(current_rss_mb())
    perception_s = time.perf_counter() - t0
    n = max(len(src), 1)
    stage = {k: 1000.0 * v / n for k, v in builder.perception.stage_seconds.items()}
    stage["load"] = 1000.0 * load_s / n
    out: dict[str, Any] = {
        "scene": Path(scene_dir).name, "detector": detector, "part_segmenter": part_segmenter,
        "frames": len(src),
        "stride": stride,
        "fps": len(src) / perception_s if perception_s > 0 else None,
        "perception_ms_per_frame": 1000.0 * perception_s / n,
        "per_stage_ms": {k: round(stage.get(k, 0.0), 3) for k in STAGES},
        "objects_mapped": len(builder.perception.objects()),
        "detections_per_frame": builder.perception.stats.detections / n,
        # per SERIES_EVERY frames: mean ms per frame since the last sample, map size, RSS
        "series": {**{k: series[k] for k in ("frame", "objects", "rss_mb")},
                   "ms_per_frame": _window_means(series["ms"], series["frame"])},
    }
    if reasoning:
        graph = builder.finish()
        n_obj = max(len(graph.objects), 1)
        out["reasoning_ms_per_object"] = 1000.0 * builder.timings["reasoning_s"] / n_obj
        truth = load_ground_truth(scene_dir)
        points = graph_points(graph)
        m = evaluate(graph, truth.graph, points, truth.points, top_k=(1, 3, 5),
                     gt_visibility=truth.visibility)
        out["objects_gt"] = m["objects"]["n_gt"]
        out["metrics"] = {k: m[k] for k in ("objects", "segmentation", "mass", "articulation",
                                            "scene_graph") if k in m}
        if truth.affordances is not None:  # the offline query reasoner on this graph
            from .affordance_query import evaluate_affordance

            aff = evaluate_affordance(graph, points, truth)
            out["metrics"]["affordance"] = {k: aff[k] for k in ("n_queries", "n_answered",
                                                                "success_rate", "mean_iou")}
        out.update(export_and_actuate(graph, out["scene"]))
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return out


SERIES_EVERY = 10  # frames between samples of the per-scene growth series


def current_rss_mb() -> float:
    """Resident memory now (not the peak): what the map holds at this frame."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, ValueError, IndexError):  # not Linux: the peak instead
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return pages * resource.getpagesize() / 2 ** 20


def _window_means(ms: list[float], marks: list[int]) -> list[float]:
    """Mean frame time over each window ending at a sample mark (the first: that frame)."""
    out, start = [], 0
    for mark in marks:
        window = ms[start:mark + 1] or ms[mark:mark + 1]
        out.append(float(np.mean(window)))
        start = mark + 1
    return out


def export_and_actuate(graph: Any, scene: str) -> dict[str, Any]:
    """Export ``graph`` to MJCF and URDF (timed), load both, and drive every joint of the
    MJCF through its range (``actuation_check``): the figures of issue 6's export target."""
    import tempfile

    import yourdfpy
    from physgraph_plugins.exporters.actuation_check import check_scene, predicted_axes

    from .registry import load_registry

    reg = load_registry()
    with tempfile.TemporaryDirectory(prefix="physgraph_bench_") as tmp:
        t = time.perf_counter()
        for name in ("mujoco", "urdf"):
            reg.create("exporter", {"name": name}, "exporter").export(graph, Path(tmp))
        export_s = time.perf_counter() - t
        xml = Path(tmp) / "mujoco" / "scene.xml"
        report = {**check_scene(xml, predicted_axes(graph, xml)).to_dict(), "scene": scene}
        urdf = yourdfpy.URDF.load(str(Path(tmp) / "urdf" / "scene.urdf"))
        report["urdf_joints"] = sum(1 for j in urdf.robot.joints
                                    if j.type in ("revolute", "prismatic", "continuous"))
    report["graph_joints"] = sum(1 for o in graph.objects for p in o.parts if p.joint)
    return {"export_s": export_s, "actuation": report}


def _isolated(scene_dir: str, detector: str, reasoning: bool, stride: int = 1,
              part_segmenter: str = "geometric") -> dict[str, Any]:
    """``run_scene`` in a fresh process, so ``peak_rss_mb`` is that run's alone."""
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        return pool.apply(run_scene, (scene_dir, detector, reasoning, stride, part_segmenter))


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Suite-level figures: frame-weighted fps and stage times, peak memory, objects."""
    frames = sum(r["frames"] for r in runs)
    secs = sum(r["frames"] * r["perception_ms_per_frame"] / 1000.0 for r in runs)
    stages = {k: sum(r["frames"] * r["per_stage_ms"][k] for r in runs) / max(frames, 1)
              for k in STAGES}
    out: dict[str, Any] = {
        "fps": frames / secs if secs > 0 else None,
        "peak_rss_mb": max((r["peak_rss_mb"] for r in runs), default=None),
        "per_stage_ms": {k: round(v, 3) for k, v in stages.items()},
        "objects": sum(r["objects_mapped"] for r in runs),
        "frames": frames,
    }
    pooled = pool_metrics([r["metrics"] for r in runs if "metrics" in r])
    seg = pooled.get("segmentation", {})
    for key, name in (("instance_mean_iou", "instance_iou"), ("miou", "semantic_miou")):
        if seg.get(key) is not None:  # scene means averaged over the scenes
            out[name] = seg[key]
    gt_objects = [r["objects_gt"] for r in runs if "objects_gt" in r]
    if gt_objects:
        out["objects_gt"] = sum(gt_objects)
    out.update({k: pooled[k] for k in ("articulation", "mass", "scene_graph", "affordance")
                if k in pooled})
    act = [r["actuation"] for r in runs if "actuation" in r]
    if act:
        out["actuation"] = {
            **{k: sum(a[k] for a in act) for k in ("graph_joints", "joints", "urdf_joints",
                                                    "passed", "warnings")},
            "finite": all(a["finite"] for a in act),
            "failed": [{"scene": a["scene"], **f} for a in act for f in a["failed"]],
            "max_export_s": max(r["export_s"] for r in runs if "export_s" in r),
        }
    reason = [r["reasoning_ms_per_object"] for r in runs if "reasoning_ms_per_object" in r]
    if reason:
        out["reasoning_ms_per_object"] = float(np.mean(reason))
    return out


def run_bench(suite: str, out: Path, data: Path | None = None,
              detectors: Sequence[str] = DEFAULT_DETECTORS, scaling: bool = True,
              isolate: bool = True, reasoning: bool = True, progress: bool = True,
              baseline: Sequence[str] = BASELINE, baseline_stride: int = BASELINE_STRIDE,
              part_segmenter: str = "geometric") -> dict[str, Any]:
    """Benchmark ``suite`` (made under ``data`` if missing) and write ``out/bench.json``.

    ``detectors`` run on every frame (timings, memory, metrics); the ``baseline``
    detectors run on every ``baseline_stride``-th frame for the class-agnostic instance
    IoU comparison (``geometric`` against plain connected components)."""
    from .atomic import write_json
    from .synth.suites import suite_recipes, write_suite

    out = Path(out)
    data = Path(data) if data is not None else out / "data"
    run = _isolated if isolate else run_scene
    write_suite(suite, data / suite, progress=progress)
    runs: dict[str, list[dict[str, Any]]] = {d: [] for d in detectors}
    for recipe in suite_recipes(suite):
        for det in detectors:
            if progress:
                print(f"[bench] {recipe.name} detector={det}")
            runs[det].append(run(str(data / suite / recipe.name), det, reasoning, 1,
                                 part_segmenter))
    result: dict[str, Any] = {
        "suite": suite,
        "part_segmenter": part_segmenter,
        "machine": {"cpus": multiprocessing.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version()},
        **summarise(runs[detectors[0]]),
        "detectors": {d: {**summarise(r), "scenes": r} for d, r in runs.items()},
    }
    if baseline:
        comp: dict[str, list[dict[str, Any]]] = {d: [] for d in baseline}
        for recipe in suite_recipes(suite):
            for det in baseline:
                if progress:
                    print(f"[bench] {recipe.name} detector={det} stride={baseline_stride}")
                comp[det].append(run(str(data / suite / recipe.name), det, True,
                                     baseline_stride))
        result["baseline"] = {
            "stride": baseline_stride,
            "instance_iou": {d: summarise(r).get("instance_iou") for d, r in comp.items()},
            "per_scene": {d: [r["metrics"].get("segmentation", {}).get("instance_mean_iou")
                              for r in rows] for d, rows in comp.items()},
            "scenes": [r.name for r in suite_recipes(suite)],
        }
    if scaling:
        write_suite("scaling", data / "scaling", progress=progress)
        rows = [run(str(data / "scaling" / r.name), detectors[0], False, 1)
                for r in suite_recipes("scaling")]
        small, large = rows[0], rows[-1]
        result["scaling"] = {
            "scenes": rows,
            "objects": [r["objects_mapped"] for r in rows],
            "ms_per_frame": [r["perception_ms_per_frame"] for r in rows],
            "associate_ms_per_frame": [r["per_stage_ms"]["associate"] for r in rows],
            "detections_per_frame": [r["detections_per_frame"] for r in rows],
            "ratio_large_to_small": large["perception_ms_per_frame"]
            / small["perception_ms_per_frame"],
        }
    write_json(out / "bench.json", result)
    return result


__all__ = ["BASELINE", "BASELINE_STRIDE", "DEFAULT_DETECTORS", "STAGES", "run_bench", "run_scene", "summarise"]
