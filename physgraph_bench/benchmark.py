"""``physgraph bench``: how fast and how well the pipeline runs on the benchmark suites.

Each (scene, detector) run goes through the same ``SceneGraphBuilder`` as ``physgraph
run``, with the offline defaults for every other stage, and records per-stage time per
frame (load, detect, embed, lift, associate), perception frames per second (loading
included), reasoning time per object, peak resident memory, the objects mapped and the
paper's metrics against the scene's ground truth. Runs go in a fresh process each
(``isolate``) so the peak memory is that run's own. The ``scaling`` pair (a room with
~10 objects, a hall with ~100) gives the cost per frame against map size.

A bench runs *rows* (detector / part segmenter, optionally embedder / reasoner) on one or
more *suites*. The default
rows are the default pipeline (``geometric/geometric``) and the ``oracle/oracle`` row
(ground-truth object and part masks) beside it, so a figure's perception error and its
reasoning error can be told apart; several suites (e.g. ``dev heldout``) are reported side
by side (``side_by_side``), with the figure no paper reports and every robot pays for:
false joints per scene (predicted joints that match no ground-truth joint).
"""

from __future__ import annotations

import multiprocessing
import platform
import resource
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from physgraph_core.metrics.pooled import pool_metrics
from physgraph_core.progress import progress_task

DEFAULT_DETECTORS = ("geometric",)  # the legacy ``--detectors`` default
BASELINE = ("geometric", "connected_components")  # compared on instance IoU
BASELINE_STRIDE = 5  # every 5th frame: the baseline's whole-room masks are slow to map
STAGES = ("load", "detect", "embed", "lift", "associate")


DEFAULT_EMBEDDER = "color_hist"  # the offline pipeline's (conf/config.yaml)
DEFAULT_REASONER = "rules"


class BenchRow(NamedTuple):
    """One row of the bench tables: the backends of the stages a bench compares. The
    embedder and reasoner default to the offline pipeline's (``color_hist``, ``rules``)
    and are left out of the label then, so the two-stage rows keep their old names."""

    detector: str
    part_segmenter: str
    embedder: str = DEFAULT_EMBEDDER
    reasoner: str = DEFAULT_REASONER

    @property
    def label(self) -> str:
        tail = ([self.embedder, self.reasoner] if (self.embedder, self.reasoner)
                != (DEFAULT_EMBEDDER, DEFAULT_REASONER) else [])
        return "/".join([self.detector, self.part_segmenter, *tail])


ROW_STAGES = ("detector", "part_segmenter", "embedder", "reasoner")  # BenchRow's fields
ROW_FORMAT = "DETECTOR/PART_SEGMENTER[/EMBEDDER[/REASONER]]"
DEFAULT_ROWS = (BenchRow("geometric", "geometric"),)  # the default pipeline
ORACLE_ROW = BenchRow("oracle", "oracle")  # ground-truth masks: reasoning errors alone


def parse_row(text: str | BenchRow, flag: str = "--rows") -> BenchRow:
    """``"oracle/oracle"`` -> ``BenchRow("oracle", "oracle")``, ``"learned/learned/learned/
    learned_rules"`` -> all four stages; a malformed string raises a ValueError naming
    ``flag`` (the CLI's option), so the user knows what to fix."""
    if isinstance(text, BenchRow):
        return text
    parts = [p.strip() for p in str(text).split("/")]
    if not 2 <= len(parts) <= 4 or not all(parts):
        raise ValueError(f"{flag}: {text!r} is not {ROW_FORMAT} "
                         f"(e.g. geometric/geometric or oracle/oracle)")
    return BenchRow(*parts)


def resolve_rows(rows: Iterable[str | BenchRow] | None = None,
                 detectors: Sequence[str] | None = None, part_segmenter: str | None = None,
                 oracle_row: bool = True) -> list[BenchRow]:
    """The rows a bench runs. ``rows`` (``det/seg[/emb[/reasoner]]`` strings) win; the
    legacy ``detectors`` and ``part_segmenter`` give exactly the rows ``det/part_segmenter``
    (the old bench); neither gives ``DEFAULT_ROWS``. ``oracle_row`` appends
    ``oracle/oracle`` to ``rows`` and to the default (not to the legacy form, whose output
    stays as it was)."""
    legacy = detectors is not None or part_segmenter is not None
    if rows is not None and legacy:
        raise ValueError("--rows replaces --detectors/--part-segmenter: give one or the other")
    if rows is not None:
        out = [parse_row(r) for r in rows]
        if not out:
            raise ValueError(f"--rows: give at least one {ROW_FORMAT}")
    elif legacy:
        out = [BenchRow(d, part_segmenter or "geometric")
               for d in (detectors if detectors is not None else DEFAULT_DETECTORS)]
        if not out:
            raise ValueError("--detectors: give at least one detector")
        oracle_row = False
    else:
        out = list(DEFAULT_ROWS)
    if oracle_row and ORACLE_ROW not in out:
        out.append(ORACLE_ROW)
    return list(dict.fromkeys(out))


def check_rows(rows: Sequence[BenchRow]) -> None:
    """Fail before any scene is made if a row names a backend that is not installed (a
    typo would otherwise surface minutes later, in a worker)."""
    from physgraph_core.registry import load_registry

    reg = load_registry()
    for pick, kind in enumerate(ROW_STAGES):
        known = reg.names(kind)
        for row in rows:
            if row[pick] not in known:
                raise ValueError(f"--rows: unknown {kind.replace('_', ' ')} {row[pick]!r} in "
                                 f"{row.label!r} (known: {', '.join(sorted(known))})")


Settings = dict[str, dict[str, Any]]  # stage kind -> {config key: value}


def parse_settings(items: Iterable[str], flag: str = "--set") -> Settings:
    """``["detector.model=a.onnx", "reasoner.motion_threshold=0.7"]`` -> settings by stage;
    values are read as OmegaConf reads a dotlist (numbers, booleans), as in ``run``."""
    from omegaconf import OmegaConf

    out: Settings = {}
    for item in items:
        key, sep, value = str(item).partition("=")
        kind, dot, field = key.strip().partition(".")
        if not sep or not dot or not field or kind not in ROW_STAGES:
            raise ValueError(f"{flag}: {item!r} is not STAGE.KEY=VALUE with STAGE one of "
                             f"{', '.join(ROW_STAGES)} (e.g. detector.model=PATH)")
        out.setdefault(kind, {})[field] = OmegaConf.from_dotlist([f"v={value}"])["v"]
    return out


def _fields(kind: str, name: str) -> set[str]:
    import dataclasses

    from physgraph_core.registry import load_registry

    return {f.name for f in dataclasses.fields(load_registry().spec(kind, name).config)}


def row_settings(row: BenchRow, settings: Settings | None) -> Settings:
    """The part of ``settings`` that ``row``'s backends take: a key goes to a stage's
    backend only where its config has that field (``detector.model`` reaches a learned
    detector, not the oracle beside it)."""
    out: Settings = {}
    for kind, values in (settings or {}).items():
        known = _fields(kind, getattr(row, kind))
        picked = {k: v for k, v in values.items() if k in known}
        if picked:
            out[kind] = picked
    return out


def check_settings(rows: Sequence[BenchRow], settings: Settings | None) -> None:
    """Every ``--set`` key must be a config field of some row's backend of that stage."""
    for kind, values in (settings or {}).items():
        names = sorted({getattr(r, kind) for r in rows})
        known = set().union(*(_fields(kind, n) for n in names))
        for key in values:
            if key not in known:
                raise ValueError(f"--set: no row's {kind.replace('_', ' ')} "
                                 f"({', '.join(names)}) has a config key {key!r}")


def _components(detector: str, part_segmenter: str = "geometric",
                embedder: str = DEFAULT_EMBEDDER, reasoner: str = DEFAULT_REASONER,
                settings: Settings | None = None) -> Any:
    from physgraph_core.pipeline.run import Components
    from physgraph_core.registry import load_registry

    reg = load_registry()
    extra = settings or {}

    def make(kind: str, name: str) -> Any:
        return reg.create(kind, {"name": name, **extra.get(kind, {})}, kind)

    return Components(make("detector", detector), make("embedder", embedder),
                      reg.create("map", {"name": "gaussian"}, "map"),
                      make("part_segmenter", part_segmenter), make("reasoner", reasoner))


def run_scene(scene_dir: str, detector: str, reasoning: bool = True, stride: int = 1,
              part_segmenter: str = "geometric", embedder: str = DEFAULT_EMBEDDER,
              reasoner: str = DEFAULT_REASONER, settings: Settings | None = None
              ) -> dict[str, Any]:
    """One benchmark run: timings, memory and metrics of one row's backends (with their
    ``settings``, ``row_settings``) on a scene (every ``stride``-th frame)."""
    from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

    from physgraph_core.metrics import evaluate
    from physgraph_core.metrics.files import load_ground_truth
    from physgraph_core.metrics.records import scene_records
    from physgraph_core.pipeline.run import SceneGraphBuilder
    from physgraph_core.point_sets import graph_points

    src = SceneFolderSource(SceneFolderConfig(path=scene_dir, stride=stride))
    comps = _components(detector, part_segmenter, embedder, reasoner, settings)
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
        "embedder": embedder, "reasoner": reasoner, "settings": settings or {},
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
        out["false_joints"] = scene_false_joints(out)
        out["records"] = scene_records(out["scene"], graph.objects, truth.graph.objects,
                                       truth.points, points)
        if truth.affordances is not None:  # the offline query reasoner on this graph
            from physgraph_core.queries import evaluate_affordance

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

    from physgraph_core.registry import load_registry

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
              part_segmenter: str = "geometric", embedder: str = DEFAULT_EMBEDDER,
              reasoner: str = DEFAULT_REASONER, settings: Settings | None = None
              ) -> dict[str, Any]:
    """``run_scene`` in a fresh process, so ``peak_rss_mb`` is that run's alone."""
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        return pool.apply(run_scene, (scene_dir, detector, reasoning, stride, part_segmenter,
                                      embedder, reasoner, settings))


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
    false = false_joints(runs)
    if false is not None:
        out["false_joints"], out["false_joints_per_scene"] = false
    return out


def scene_false_joints(run: dict[str, Any]) -> int | None:
    """Predicted joints of one scene that match no ground-truth joint (``n_pred -
    n_matched``): each is a door a robot would try to open where there is none."""
    art = run.get("metrics", {}).get("articulation")
    if not isinstance(art, dict) or "n_pred" not in art or "n_matched" not in art:
        return None
    return int(art["n_pred"]) - int(art["n_matched"])


def false_joints(runs: Sequence[dict[str, Any]]) -> tuple[int, float] | None:
    """(false joints in all, false joints per scene) over the scenes with articulation
    metrics; None where none has them (perception only)."""
    per = [f for f in (scene_false_joints(r) for r in runs) if f is not None]
    return (sum(per), sum(per) / len(per)) if per else None


def _default_on(flag: bool | None, n_suites: int) -> bool:
    """The scaling pair and the baseline run by default on a one-suite bench only: a
    dev + heldout bench is about the suites, not dominated by the extras."""
    return n_suites == 1 if flag is None else flag


def _row_keys(rows: Sequence[BenchRow]) -> dict[BenchRow, str]:
    """Keys of the legacy ``detectors`` view: the detector name where no other row has that
    detector (the old layout), else the ``det/seg`` label."""
    names = [r.detector for r in rows]
    return {r: r.detector if names.count(r.detector) == 1 else r.label for r in rows}


def run_bench(suites: str | Sequence[str], out: Path, data: Path | None = None,
              detectors: Sequence[str] | None = None, scaling: bool | None = None,
              isolate: bool = True, reasoning: bool = True, progress: bool = True,
              baseline: Sequence[str] | None = None, baseline_stride: int = BASELINE_STRIDE,
              part_segmenter: str | None = None,
              rows: Sequence[str | BenchRow] | None = None,
              oracle_row: bool = True, settings: Settings | None = None) -> dict[str, Any]:
    """Benchmark every suite of ``suites`` (each made under ``data`` if missing) with every
    row and write ``out/bench.json``.

    Rows (``resolve_rows``) run on every frame (timings, memory, metrics); the
    ``baseline`` detectors run on every ``baseline_stride``-th frame for the
    class-agnostic instance IoU comparison (``geometric`` against plain connected
    components). ``scaling`` and ``baseline`` left as None run for a single suite only.
    A one-suite result also keeps the old top-level keys (``suite``, the first row's
    summary, ``detectors``, ``baseline``) for the readers of the old layout."""
    from physgraph_core.atomic import write_json
    from .synth.suites import SUITES, suite_recipes, write_suite

    names = [suites] if isinstance(suites, str) else list(dict.fromkeys(suites))
    if not names:
        raise ValueError("--suites: give at least one suite")
    for name in names:
        if name not in SUITES:
            raise ValueError(f"--suites: unknown suite {name!r} (known: "
                             f"{', '.join(sorted(SUITES))})")
    bench_rows = resolve_rows(rows, detectors, part_segmenter, oracle_row)
    check_rows(bench_rows)
    check_settings(bench_rows, settings)
    per_row = {r: row_settings(r, settings) for r in bench_rows}
    base = tuple(BASELINE if baseline is None else baseline)
    if not _default_on(None if baseline is None else bool(base), len(names)):
        base = ()
    out = Path(out)
    data = Path(data) if data is not None else out / "data"
    run = _isolated if isolate else run_scene
    result: dict[str, Any] = {
        "suite_names": names,
        "rows": [r.label for r in bench_rows],
        "settings": settings or {},
        "machine": {"cpus": multiprocessing.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version()},
        "suites": {},
    }
    for suite in names:
        write_suite(suite, data / suite, progress=progress)
        recipes = suite_recipes(suite)
        runs: dict[BenchRow, list[dict[str, Any]]] = {r: [] for r in bench_rows}
        with progress_task(f"bench {suite}", len(recipes) * len(bench_rows),
                           progress) as task:
            for recipe in recipes:
                for row in bench_rows:
                    task.describe(f"bench {suite}/{recipe.name} {row.label}")
                    runs[row].append(run(str(data / suite / recipe.name), row.detector,
                                         reasoning, 1, row.part_segmenter, row.embedder,
                                         row.reasoner, per_row[row]))
                    task.advance()
        entry: dict[str, Any] = {
            "scene_names": [r.name for r in recipes],
            "rows": {row.label: {**row._asdict(), "settings": per_row[row], **summarise(rs),
                                 "scenes": rs} for row, rs in runs.items()},
        }
        if base:
            entry["baseline"] = _baseline(run, suite, recipes, data, base, baseline_stride,
                                          progress)
        result["suites"][suite] = entry
    if len(names) == 1:  # the old one-suite layout, for its readers
        entry = result["suites"][names[0]]
        keys = _row_keys(bench_rows)
        first = entry["rows"][bench_rows[0].label]
        result.update({
            "suite": names[0],
            "part_segmenter": bench_rows[0].part_segmenter,
            **{k: v for k, v in first.items()
               if k not in ("scenes", "settings") and k not in ROW_STAGES},
            "detectors": {keys[r]: entry["rows"][r.label] for r in bench_rows},
        })
        if "baseline" in entry:
            result["baseline"] = entry["baseline"]
    if _default_on(scaling, len(names)):
        write_suite("scaling", data / "scaling", progress=progress)
        head = bench_rows[0]
        scale_rows = []
        scaling = suite_recipes("scaling")
        with progress_task("bench scaling", len(scaling), progress) as task:
            for r in scaling:
                scale_rows.append(run(str(data / "scaling" / r.name), head.detector, False, 1,
                                      head.part_segmenter, head.embedder, head.reasoner,
                                      per_row[head]))
                task.advance()
        small, large = scale_rows[0], scale_rows[-1]
        result["scaling"] = {
            "scenes": scale_rows,
            "objects": [r["objects_mapped"] for r in scale_rows],
            "ms_per_frame": [r["perception_ms_per_frame"] for r in scale_rows],
            "associate_ms_per_frame": [r["per_stage_ms"]["associate"] for r in scale_rows],
            "detections_per_frame": [r["detections_per_frame"] for r in scale_rows],
            "ratio_large_to_small": large["perception_ms_per_frame"]
            / small["perception_ms_per_frame"],
        }
    write_json(out / "bench.json", result)
    return result


def _baseline(run: Any, suite: str, recipes: Sequence[Any], data: Path,
              detectors: Sequence[str], stride: int, progress: bool) -> dict[str, Any]:
    """Class-agnostic instance IoU of ``detectors`` on every ``stride``-th frame of a suite."""
    comp: dict[str, list[dict[str, Any]]] = {d: [] for d in detectors}
    with progress_task(f"baseline {suite}", len(recipes) * len(detectors), progress) as task:
        for recipe in recipes:
            for det in detectors:
                task.describe(f"baseline {suite}/{recipe.name} {det} (every {stride}th frame)")
                comp[det].append(run(str(data / suite / recipe.name), det, True, stride))
                task.advance()
    return {
        "stride": stride,
        "instance_iou": {d: summarise(r).get("instance_iou") for d, r in comp.items()},
        "per_scene": {d: [r["metrics"].get("segmentation", {}).get("instance_mean_iou")
                          for r in rs] for d, rs in comp.items()},
        "scenes": [r.name for r in recipes],
    }


# The side-by-side table: (key, header, scale, digits); fractions are shown in percent.
SIDE_BY_SIDE_COLUMNS: tuple[tuple[str, str, float, int], ...] = (
    ("objects_r3", "objects R3 %", 100.0, 1),
    ("functional_r3", "functional R3 %", 100.0, 1),
    ("edges_r5", "edges R5 %", 100.0, 1),
    ("affordance_success", "affordance success %", 100.0, 1),
    ("joint_type_accuracy", "joint type acc % (over Pred #)", 100.0, 1),
    ("pred_total", "Pred # / Total #", 1.0, 0),
    ("md_cm", "MD cm", 1.0, 2),
    ("oe_deg", "OE deg", 1.0, 2),
    ("alde", "ALDE", 1.0, 3),
    ("mnre", "MnRE", 1.0, 3),
    ("false_joints_per_scene", "false joints / scene", 1.0, 2),
)


def side_by_side(result: dict[str, Any]) -> list[dict[str, Any]]:
    """The headline figures of every (row, suite) of a bench result, rows grouped so one
    pipeline's suites sit next to each other (a dev figure beside its held-out twin).

    Pure (reads only ``result["suites"]``), so the table is testable without a run. False
    joints per scene are recomputed from the per-scene articulation counts where the
    scenes are there, else taken from the row's summary."""
    suites = result.get("suites", {})
    labels: list[str] = list(result.get("rows") or dict.fromkeys(
        label for s in suites.values() for label in s.get("rows", {})))
    out: list[dict[str, Any]] = []
    for label in labels:
        for suite, entry in suites.items():
            d = entry.get("rows", {}).get(label)
            if d is None:
                continue
            sg = d.get("scene_graph", {})
            a = d.get("articulation", {})
            m = d.get("mass", {})

            def rec(section: str, k: str, sg: dict[str, Any] = sg) -> float | None:
                return sg.get(section, {}).get("recall", {}).get(k)

            scenes = d.get("scenes")
            if scenes is not None:
                false = false_joints(scenes)
                n_scenes = len(scenes)
            else:
                false = ((d["false_joints"], d["false_joints_per_scene"])
                         if "false_joints_per_scene" in d else None)
                n_scenes = None
            md = a.get("hinge_min_distance_m")
            out.append({
                "suite": suite, "row": label, "scenes": n_scenes,
                "detector": d.get("detector", label.split("/")[0]),
                "part_segmenter": d.get("part_segmenter", label.split("/")[-1]),
                "objects_r3": rec("objects", "3"),
                "functional_r3": rec("functional", "3"),
                "edges_r5": rec("edges", "5"),
                "affordance_success": d.get("affordance", {}).get("success_rate"),
                "joint_type_accuracy": a.get("joint_type_accuracy"),
                "n_pred": a.get("n_pred"), "n_gt": a.get("n_gt"),
                "md_cm": None if md is None else 100.0 * md,
                "oe_deg": a.get("orientation_error_deg"),
                "alde": m.get("alde"), "mnre": m.get("mnre"),
                "false_joints": None if false is None else false[0],
                "false_joints_per_scene": None if false is None else false[1],
            })
    return out


def side_by_side_cells(rows: Sequence[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """``side_by_side`` rows as headers and strings ("-" where a figure is missing)."""
    headers = ["row", "suite", "scenes", *[h for _, h, _, _ in SIDE_BY_SIDE_COLUMNS]]
    cells = []
    for r in rows:
        line = [r["row"], r["suite"], "-" if r["scenes"] is None else str(r["scenes"])]
        for key, _, scale, digits in SIDE_BY_SIDE_COLUMNS:
            if key == "pred_total":
                line.append("-" if r["n_pred"] is None else f"{r['n_pred']} / {r['n_gt']}")
            else:
                v = r[key]
                line.append("-" if v is None else f"{scale * v:.{digits}f}")
        cells.append(line)
    return headers, cells


__all__ = ["BASELINE", "BASELINE_STRIDE", "DEFAULT_DETECTORS", "DEFAULT_ROWS", "ORACLE_ROW",
           "ROW_FORMAT", "ROW_STAGES", "SIDE_BY_SIDE_COLUMNS", "STAGES", "BenchRow",
           "Settings", "check_rows", "check_settings", "false_joints", "parse_row",
           "parse_settings", "resolve_rows", "row_settings", "run_bench", "run_scene",
           "scene_false_joints", "side_by_side", "side_by_side_cells", "summarise"]
