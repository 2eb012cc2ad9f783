"""``physgraph report``: sweep folders built by hand (no Hydra), table, CSV, JSON and plots."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from physgraph_core.cli.main import main as cli_main
from physgraph_core.errors import InputError
from physgraph_core.report import (better, build_report, csv_text, find_runs, flatten_metrics,
                                   load_run, markdown_table, report_json, write_report)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def make_run(sweep: Path, name: str, overrides: list[str], metrics: dict[str, Any] | None = None,
             status: dict[str, Any] | None = None, config: dict[str, Any] | None = None,
             raw_metrics: str | None = None) -> Path:
    run = sweep / name
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    (run / ".hydra" / "config.yaml").write_text(yaml.safe_dump(config or {"detector": {}}))
    if metrics is not None:
        (run / "metrics.json").write_text(json.dumps(metrics))
    if raw_metrics is not None:
        (run / "metrics.json").write_text(raw_metrics)
    if status is not None:
        (run / "status.json").write_text(json.dumps(status))
    return run


def metrics(precision: float, alde: float, miou: float = 0.5, n_gt: int = 7) -> dict[str, Any]:
    return {"objects": {"precision": precision, "n_gt": n_gt, "labels": ["a", "b"]},
            "mass": {"alde": alde},
            "segmentation": {"miou": miou},
            "articulation": {"hinge_min_distance_m": None, "ok": True},
            "matching": {"iou_threshold": 0.25}}


@pytest.fixture
def sweep(tmp_path: Path) -> Path:
    """lambda_geo numeric (0.25, 0.5, 0.75), detector fixed, run 2 failed, run 10 sorts last."""
    s = tmp_path / "sweep"
    s.mkdir()
    (s / "multirun.yaml").write_text("hydra: {}\n")
    common = ["detector=oracle", "+experiment=articulation"]
    make_run(s, "0", [*common, "pipeline.association.lambda_geo=0.25"], metrics(0.8, 0.30, 0.6),
             {"state": "done", "config_digest": "a", "seconds": 1.5})
    make_run(s, "1", [*common, "pipeline.association.lambda_geo=0.5"], metrics(0.9, 0.20, 0.6))
    make_run(s, "2", [*common, "pipeline.association.lambda_geo=0.75"], metrics(0.99, 0.01),
             {"state": "failed", "config_digest": "c", "seconds": 0.1,
              "error": {"type": "ValueError", "message": "depth image missing | frame 3\nmore",
                        "traceback": "Traceback ..."}})
    make_run(s, "10", [*common, "pipeline.association.lambda_geo=1.0"], metrics(0.85, 0.25, 0.4))
    return s


def test_find_runs_job_order_nested_and_errors(tmp_path: Path, sweep: Path) -> None:
    make_run(sweep, "group/x", ["a=1"], metrics(0.1, 0.1))
    names = [p.relative_to(sweep).as_posix() for p in find_runs(sweep)]
    assert names == ["0", "1", "2", "10", "group/x"]
    with pytest.raises(InputError, match=str(tmp_path / "nope")):
        find_runs(tmp_path / "nope")
    empty = tmp_path / "empty"
    (empty / "0").mkdir(parents=True)
    with pytest.raises(InputError, match="no run folders") as info:
        build_report(empty)
    assert str(empty) in str(info.value)


def test_flatten_metrics_skips_non_metrics() -> None:
    flat = flatten_metrics({**metrics(0.8, 0.3), "per_scene": {"s0": {"x": 1.0}},
                            "scenes": [1, 2], "scene_graph": {"edges": {"recall": {"5": 0.4}}}})
    assert flat == {"objects.precision": 0.8, "objects.n_gt": 7.0, "mass.alde": 0.3,
                    "segmentation.miou": 0.5, "articulation.hinge_min_distance_m": None,
                    "scene_graph.edges.recall.5": 0.4}


@pytest.mark.parametrize("key, expected", [
    ("objects.precision", "max"), ("segmentation.miou", "max"), ("mass.mnre", "max"),
    ("articulation.joint_type_accuracy", "max"), ("scene_graph.objects.recall.3", "max"),
    ("affordance.success_rate", "max"), ("objects.mean_iou", "max"), ("bench.fps", "max"),
    ("mass.alde", "min"), ("mass.ade", "min"), ("mass.ape", "min"),
    ("articulation.hinge_min_distance_m", "min"), ("articulation.orientation_error_deg", "min"),
    ("bench.detect_ms", "min"), ("bench.total_s", "min"), ("bench.peak_rss_mb", "min"),
    ("articulation.n_invalid_pred", "min"),
    ("objects.n_gt", None), ("articulation.n_pred", None), ("objects.previous", None),
])
def test_better_direction(key: str, expected: str | None) -> None:
    assert better(key) == expected


def test_table_swept_columns_failed_run_and_best(sweep: Path) -> None:
    report = build_report(sweep)
    assert [r.name for r in report.runs] == ["0", "1", "2", "10"]
    assert report.swept_keys == ["pipeline.association.lambda_geo"]  # detector, experiment fixed
    failed = report.runs[2]
    assert failed.state == "failed" and failed.metrics == {}
    assert failed.status == "failed: depth image missing | frame 3"
    assert failed.error["type"] == "ValueError"
    # the failed run's 0.99 / 0.01 would win; it must not
    assert report.best["objects.precision"] == ["1"]          # max
    assert report.best["mass.alde"] == ["1"]                  # min
    assert report.best["segmentation.miou"] == ["0", "1"]     # tie: both marked
    assert "objects.n_gt" not in report.best                  # a count: no direction
    assert "articulation.hinge_min_distance_m" in report.metric_keys
    assert report.metric_keys == sorted(report.metric_keys)

    md = markdown_table(report)
    rows = {line.split("|")[1].strip(): line for line in md.splitlines()[2:]}
    assert list(rows) == ["0", "1", "2", "10"]
    assert "**0.9**" in rows["1"] and "**0.2**" in rows["1"] and "**0.6**" in rows["0"]
    assert "**" not in rows["10"]
    assert "detector" not in md.splitlines()[0] and "lambda_geo" in md.splitlines()[0]
    assert "failed: depth image missing \\| frame 3" in rows["2"]  # pipe escaped
    assert "0.99" not in rows["2"] and "**" not in rows["2"]
    cells = [c.strip() for c in re.split(r"(?<!\\)\|", rows["2"].strip())[1:-1]]
    assert cells[:3] == ["2", "failed: depth image missing \\| frame 3", "0.75"]
    assert cells[3:] == [""] * len(report.metric_keys)  # failed: metric cells empty


def test_error_message_first_line_truncated(tmp_path: Path) -> None:
    s = tmp_path / "s"
    make_run(s, "0", ["a=1"], metrics(0.5, 0.5))
    make_run(s, "1", ["a=2"], None, {"state": "failed", "error": {
        "type": "RuntimeError", "message": "x" * 200 + "\nsecond line", "traceback": ""}})
    status = build_report(s).runs[1].status
    assert status.startswith("failed: xxx") and len(status) == len("failed: ") + 80
    assert "second" not in status


def test_csv_full_precision_and_best_row(sweep: Path) -> None:
    report = build_report(sweep)
    rows = list(csv.DictReader(csv_text(report).splitlines()))
    assert [r["run"] for r in rows] == ["0", "1", "2", "10", "best"]
    assert rows[0]["pipeline.association.lambda_geo"] == "0.25"
    assert rows[2]["objects.precision"] == "" and rows[2]["status"].startswith("failed: ")
    best = rows[-1]
    assert best["objects.precision"] == "1" and best["mass.alde"] == "1"
    assert best["segmentation.miou"] == "0;1" and best["objects.n_gt"] == ""

    s = sweep.parent / "precise"
    make_run(s, "0", ["a=1"], {"v": {"error": 0.123456789}})
    make_run(s, "1", ["a=2"], {"v": {"error": 0.5}})
    rep = build_report(s)
    text = csv_text(rep)
    assert "0.123456789" in text
    assert "**0.1235**" in markdown_table(rep)  # 4 significant digits in Markdown


def test_report_json(sweep: Path, tmp_path: Path) -> None:
    files = write_report(build_report(sweep), tmp_path / "out")
    data = json.loads(files.json.read_text())
    assert data["swept_keys"] == ["pipeline.association.lambda_geo"]
    assert [r["run"] for r in data["runs"]] == ["0", "1", "2", "10"]
    r0, r2 = data["runs"][0], data["runs"][2]
    assert r0["overrides"] == {"detector": "oracle", "experiment": "articulation",
                               "pipeline.association.lambda_geo": "0.25"}
    assert r0["swept"] == {"pipeline.association.lambda_geo": "0.25"}
    assert r0["metrics"]["objects.precision"] == 0.8 and r0["status"] == "done"
    assert r0["seconds"] == 1.5 and r0["error"] is None
    assert r2["metrics"] == {} and r2["error"]["message"].startswith("depth image missing")
    assert data["best"]["segmentation.miou"] == ["0", "1"]
    assert set(data["metric_keys"]) >= {"objects.precision", "mass.alde"}


def _check_png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE and len(data) > 1024


def test_plots_numeric_and_categorical(tmp_path: Path) -> None:
    s = tmp_path / "grid"
    runs = [("oracle", "0.25"), ("oracle", "0.5"), ("yolo", "0.25"), ("yolo", "0.5")]
    for i, (det, lam) in enumerate(runs):
        make_run(s, str(i), [f"detector={det}", f"pipeline.lambda_geo={lam}"],
                 metrics(0.5 + 0.1 * i, 0.3))
    make_run(s, "4", ["detector=yolo", "pipeline.lambda_geo=0.75"], None,
             {"state": "failed", "error": {"type": "E", "message": "boom", "traceback": ""}})
    report = build_report(s, metrics=["objects.precision", "mass.alde"])
    files = write_report(report, tmp_path / "out")
    names = sorted(p.name for p in files.plots)
    assert names == ["mass.alde__vs__detector.png", "mass.alde__vs__pipeline.lambda_geo.png",
                     "objects.precision__vs__detector.png",
                     "objects.precision__vs__pipeline.lambda_geo.png"]
    for p in files.plots:
        assert p.parent == tmp_path / "out" / "plots"
        _check_png(p)
    md = files.markdown.read_text()
    assert "plots/objects.precision__vs__detector.png" in md


def test_plot_title_counts_failed_runs(sweep: Path, tmp_path: Path, monkeypatch) -> None:
    from matplotlib.axes import Axes

    titles: list[str] = []
    original = Axes.set_title
    monkeypatch.setattr(Axes, "set_title",
                        lambda self, label, *a, **k: (titles.append(label),
                                                      original(self, label, *a, **k))[1])
    files = write_report(build_report(sweep, metrics=["objects.precision"]), tmp_path / "out")
    assert [p.name for p in files.plots] == [
        "objects.precision__vs__pipeline.association.lambda_geo.png"]
    assert titles and "3 of 4 runs; 1 failed" in titles[0]


def test_report_metrics_from_config_choose_and_order(tmp_path: Path) -> None:
    s = tmp_path / "s"
    cfg = {"report": {"metrics": ["mass.alde", "objects.precision"]}}
    make_run(s, "0", ["a=1"], metrics(0.5, 0.5), config=cfg)
    make_run(s, "1", ["a=2"], metrics(0.6, 0.4),
             config={"report": {"metrics": ["objects.precision", "segmentation.miou"]}})
    report = build_report(s)
    assert report.metric_keys == ["mass.alde", "objects.precision", "segmentation.miou"]
    header = markdown_table(report).splitlines()[0]
    assert header.index("mass.alde") < header.index("objects.precision") < header.index("miou")
    assert "n_gt" not in header
    # --metrics wins over the config
    assert build_report(s, metrics=["objects.n_gt"]).metric_keys == ["objects.n_gt"]


def test_bad_metrics_json_and_other_states(tmp_path: Path) -> None:
    s = tmp_path / "s"
    make_run(s, "0", ["a=1"], metrics(0.5, 0.5))
    make_run(s, "1", ["a=2"], raw_metrics="{not json")
    make_run(s, "2", ["a=3"])                                   # neither file
    run3 = make_run(s, "3", ["a=4"])
    (run3 / "error.json").write_text(json.dumps({"error": "old style failure"}))
    make_run(s, "4", ["a=5"], None, {"state": "skipped"})
    make_run(s, "5", ["a=6"], metrics(0.9, 0.1), {"state": "running"})  # interrupted
    report = build_report(s)
    states = [r.state for r in report.runs]
    assert states == ["done", "bad metrics", "incomplete", "failed", "skipped", "running"]
    assert report.runs[5].metrics == {} and report.best["objects.precision"] == ["0"]
    assert report.runs[1].status.startswith("bad metrics.json: Expecting property name")
    assert report.runs[1].metrics == {}
    assert report.runs[3].status == "failed: old style failure"
    assert report.summary() == ("6 runs: 1 done, 1 bad metrics, 1 incomplete, 1 failed, "
                                "1 skipped, 1 running")


def test_bad_overrides_is_input_error(tmp_path: Path) -> None:
    s = tmp_path / "s"
    run = make_run(s, "0", ["a=1"])
    bad = run / ".hydra" / "overrides.yaml"
    bad.write_text("a: [unclosed\n")
    with pytest.raises(InputError, match="overrides.yaml"):
        load_run(run)
    bad.write_text(yaml.safe_dump({"a": 1}))
    with pytest.raises(InputError, match="list of strings"):
        build_report(s)


def test_single_run_shows_all_overrides(tmp_path: Path) -> None:
    s = tmp_path / "s"
    make_run(s, "0", ["detector=oracle", "++x.y=2", "~z"], metrics(0.5, 0.5))
    report = build_report(s)
    assert report.swept_keys == ["detector", "x.y", "z"]
    assert report_json(report)["runs"][0]["overrides"] == {"detector": "oracle", "x.y": "2",
                                                           "z": None}


def test_cli_writes_files_and_prints(sweep: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "rep"
    assert cli_main(["report", str(sweep), "--out", str(out)]) == 0
    for name in ("report.md", "report.csv", "report.json"):
        assert (out / name).is_file()
    assert any((out / "plots").glob("*.png"))
    printed = capsys.readouterr().out
    assert "| run | status |" in printed
    assert f"4 runs: 3 done, 1 failed -> {out / 'report.md'}" in printed
    # default output folder, and --metrics
    assert cli_main(["report", str(sweep), "--metrics", "mass.alde"]) == 0
    header = (sweep / "report" / "report.csv").read_text().splitlines()[0]
    assert header == "run,status,pipeline.association.lambda_geo,mass.alde"


def test_cli_missing_folder_names_path(tmp_path: Path, capsys) -> None:
    missing = tmp_path / "no_such_sweep"
    assert cli_main(["report", str(missing)]) == 2
    assert str(missing) in capsys.readouterr().err
