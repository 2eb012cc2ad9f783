"""``physgraph bench`` writes the figures it promises, and they are consistent."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from physgraph_bench.benchmark import (ORACLE_ROW, STAGES, BenchRow, false_joints, parse_row,
                                      resolve_rows, run_bench, side_by_side,
                                      side_by_side_cells, summarise)
from physgraph_core.metrics.objects import OBJECT_IOU_MIN


@pytest.fixture(scope="module")
def ci_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ci suite, written once for the real runs of this module (bench makes it)."""
    return tmp_path_factory.mktemp("bench_data")


@pytest.mark.slow
def test_bench_ci_writes_bench_json(tmp_path: Path, ci_data: Path) -> None:
    result = run_bench("ci", tmp_path / "out", data=ci_data, detectors=("oracle",),
                       scaling=False, isolate=False, baseline=("geometric",),
                       baseline_stride=2, progress=False)
    saved = json.loads((tmp_path / "out" / "bench.json").read_text())
    assert saved["suite"] == "ci" and saved["fps"] == pytest.approx(result["fps"])
    for key in ("fps", "peak_rss_mb", "per_stage_ms", "objects"):
        assert key in saved
    assert set(saved["per_stage_ms"]) == set(STAGES)
    rows = saved["detectors"]["oracle"]["scenes"]
    assert len(rows) == 3 and all(r["frames"] == 10 for r in rows)
    for r in rows:  # the stages add up to (at most) the perception time per frame
        total = sum(r["per_stage_ms"].values())
        assert 0 < total <= r["perception_ms_per_frame"] * 1.01
        assert r["fps"] == pytest.approx(1000.0 / r["perception_ms_per_frame"])
        assert r["metrics"]["objects"]["n_gt"] == r["objects_gt"] > 0
        assert r["reasoning_ms_per_object"] > 0
        ser = r["series"]  # growth with frames: a sample every SERIES_EVERY frames, and the last
        assert ser["frame"][0] == 0 and ser["frame"][-1] == r["frames"] - 1
        assert len(ser["frame"]) == len(ser["objects"]) == len(ser["rss_mb"])
        assert len(ser["ms_per_frame"]) == len(ser["frame"]) and min(ser["ms_per_frame"]) > 0
        assert ser["objects"][0] <= ser["objects"][-1] and ser["objects"][-1] >= 1
        assert min(ser["rss_mb"]) > 50
        act = r["actuation"]  # the export stage: MJCF/URDF joints, each driven through range
        assert act["joints"] == act["urdf_joints"] == act["graph_joints"] > 0
        assert act["passed"] + len(act["failed"]) == act["joints"] and r["export_s"] > 0
    assert saved["peak_rss_mb"] > 50
    pooled = saved["detectors"]["oracle"]["actuation"]
    assert pooled["joints"] == sum(r["actuation"]["joints"] for r in rows)
    base = saved["baseline"]
    assert base["stride"] == 2 and len(base["per_scene"]["geometric"]) == 3
    # the legacy --detectors form: exactly its rows, also under suites.<name>.rows
    assert saved["rows"] == ["oracle/geometric"] and saved["suite_names"] == ["ci"]
    assert saved["suites"]["ci"]["rows"]["oracle/geometric"]["scenes"] == rows
    assert saved["suites"]["ci"]["baseline"] == base
    for r in rows:
        art = r["metrics"]["articulation"]
        assert r["false_joints"] == art["n_pred"] - art["n_matched"] >= 0
        rec = r["records"]  # the per-object evidence agrees with the pooled counts
        assert len(rec["objects"]) == r["objects_gt"]
        assert sum(o["pred"] is not None for o in rec["objects"]) == \
            r["metrics"]["objects"]["n_matched"]
        assert len(rec["false_joints"]) == r["false_joints"]
        assert sum("pred" in j for j in rec["joints"]) == art["n_matched"]
        assert all(o["iou"] >= OBJECT_IOU_MIN for o in rec["objects"] if o["pred"] is not None)
    per = saved["detectors"]["oracle"]["false_joints_per_scene"]
    assert per == pytest.approx(sum(r["false_joints"] for r in rows) / 3)


def test_summarise_weights_by_frames() -> None:
    rows = [{"frames": 10, "perception_ms_per_frame": 100.0, "peak_rss_mb": 5.0,
             "objects_mapped": 2, "per_stage_ms": dict.fromkeys(STAGES, 10.0)},
            {"frames": 30, "perception_ms_per_frame": 50.0, "peak_rss_mb": 9.0,
             "objects_mapped": 3, "per_stage_ms": dict.fromkeys(STAGES, 2.0)}]
    s = summarise(rows)
    assert s["fps"] == pytest.approx(40 / (1.0 + 1.5))  # 40 frames in 2.5 s
    assert s["per_stage_ms"]["detect"] == pytest.approx((10 * 10 + 30 * 2) / 40)
    assert s["peak_rss_mb"] == 9.0 and s["objects"] == 5


def test_suite_articulation_counts_every_ground_truth_joint_once() -> None:
    from physgraph_core.metrics.pooled import pooled_articulation, pooled_mass

    a = {"n_pred": 3, "n_gt": 4, "n_matched": 3, "n_type_correct": 3, "n_revolute_pairs": 1,
         "hinge_min_distance_m": 0.10, "orientation_error_deg": 2.0}
    b = {"n_pred": 1, "n_gt": 1, "n_matched": 1, "n_type_correct": 0, "n_revolute_pairs": 3,
         "hinge_min_distance_m": 0.02, "orientation_error_deg": 8.0}
    p = pooled_articulation([a, b])
    assert p["joint_type_accuracy"] == 3 / 4  # over Pred #, not the mean of 1.0 and 0.0
    assert p["joint_type_recall"] == 3 / 5  # over Total #, not the mean of 0.75 and 0.0
    assert p["hinge_min_distance_m"] == (0.10 * 1 + 0.02 * 3) / 4
    assert p["orientation_error_deg"] == (2.0 * 3 + 8.0 * 1) / 4
    m = pooled_mass([{"alde": 1.0, "mnre": 0.5, "ade": 1, "ape": 1, "n_evaluated": 1},
                     {"alde": 0.0, "mnre": 1.0, "ade": 0, "ape": 0, "n_evaluated": 3}])
    assert m["alde"] == 0.25 and m["mnre"] == 0.875 and m["n_evaluated"] == 4


def test_suite_recall_counts_every_ground_truth_item_once() -> None:
    from physgraph_core.metrics.pooled import pooled_recall

    def row(n: int, r3: float) -> dict:
        sec = {"n_gt": n, "recall": {"3": r3, "5": r3}}
        return {"objects": sec, "functional": sec, "edges": sec, "triplets": sec}

    p = pooled_recall([row(1, 1.0), row(3, 0.0)])
    assert p["objects"]["recall"]["3"] == 0.25 and p["edges"]["n_gt"] == 4


def _art(n_pred: int, n_matched: int, n_gt: int = 4) -> dict:
    return {"n_pred": n_pred, "n_matched": n_matched, "n_gt": n_gt}


def _row_summary(scenes: list[dict], **extra: object) -> dict:
    """A row of a bench result as ``run_bench`` writes it, with only the read figures."""
    return {"scenes": scenes,
            "articulation": {"n_pred": 8, "n_gt": 9, "joint_type_accuracy": 0.75,
                             "hinge_min_distance_m": 0.031, "orientation_error_deg": 4.5},
            "mass": {"alde": 0.123, "mnre": 0.456},
            "affordance": {"success_rate": 0.2},
            "scene_graph": {"objects": {"recall": {"3": 0.5}},
                            "functional": {"recall": {"3": 0.25}},
                            "edges": {"recall": {"5": 0.1}}}, **extra}


def test_false_joints_per_scene_pools_over_scenes() -> None:
    scenes = [{"metrics": {"articulation": _art(5, 4)}},
              {"metrics": {"articulation": _art(3, 3)}}]
    assert false_joints(scenes) == (1, 0.5)
    assert false_joints([{"frames": 3}]) is None  # perception only: no figure, not 0
    assert summarise([{**r, "frames": 1, "perception_ms_per_frame": 1.0, "peak_rss_mb": 1.0,
                       "objects_mapped": 1, "per_stage_ms": dict.fromkeys(STAGES, 0.1)}
                      for r in scenes])["false_joints_per_scene"] == 0.5


def test_side_by_side_table_from_a_result_dict() -> None:
    dev = [{"metrics": {"articulation": _art(5, 4)}}, {"metrics": {"articulation": _art(3, 3)}}]
    held = [{"metrics": {"articulation": _art(2, 0)}}]
    result = {"rows": ["geometric/geometric", "oracle/oracle"], "suites": {
        "dev": {"rows": {"geometric/geometric": _row_summary(dev),
                         "oracle/oracle": _row_summary(held)}},
        "heldout": {"rows": {"geometric/geometric": _row_summary(held),
                             "oracle/oracle": {"scenes": []}}}}}
    rows = side_by_side(result)
    # one pipeline's suites next to each other
    assert [(r["row"], r["suite"]) for r in rows] == [
        ("geometric/geometric", "dev"), ("geometric/geometric", "heldout"),
        ("oracle/oracle", "dev"), ("oracle/oracle", "heldout")]
    g_dev, g_held = rows[0], rows[1]
    assert g_dev["false_joints_per_scene"] == 0.5 and g_dev["false_joints"] == 1
    assert g_held["false_joints_per_scene"] == 2.0 and g_held["scenes"] == 1
    assert g_dev["objects_r3"] == 0.5 and g_dev["functional_r3"] == 0.25
    assert g_dev["edges_r5"] == 0.1 and g_dev["affordance_success"] == 0.2
    assert g_dev["md_cm"] == pytest.approx(3.1) and g_dev["oe_deg"] == 4.5
    assert (g_dev["n_pred"], g_dev["n_gt"]) == (8, 9)
    assert g_dev["alde"] == 0.123 and g_dev["mnre"] == 0.456
    assert rows[3]["false_joints_per_scene"] is None and rows[3]["objects_r3"] is None
    headers, cells = side_by_side_cells(rows)
    line = dict(zip(headers, cells[0]))
    assert line["row"] == "geometric/geometric" and line["suite"] == "dev"
    assert line["objects R3 %"] == "50.0" and line["functional R3 %"] == "25.0"
    assert line["edges R5 %"] == "10.0" and line["affordance success %"] == "20.0"
    assert line["joint type acc % (over Pred #)"] == "75.0"
    assert line["Pred # / Total #"] == "8 / 9" and line["MD cm"] == "3.10"
    assert line["OE deg"] == "4.50" and line["ALDE"] == "0.123" and line["MnRE"] == "0.456"
    assert line["false joints / scene"] == "0.50"
    assert dict(zip(headers, cells[3]))["false joints / scene"] == "-"
    # a summary without its scenes: the figure it carries
    bare = {"suites": {"dev": {"rows": {"a/b": {"false_joints": 3,
                                                "false_joints_per_scene": 1.5}}}}}
    assert side_by_side(bare)[0]["false_joints_per_scene"] == 1.5


def test_rows_parse_and_resolve() -> None:
    assert parse_row("oracle/oracle") == ORACLE_ROW == BenchRow("oracle", "oracle")
    assert parse_row(" geometric / sam ").label == "geometric/sam"
    for bad in ("oracle", "a/b/c/d/e", "/geometric", "oracle/", "a//c", ""):
        with pytest.raises(ValueError, match="--rows.*DETECTOR/PART_SEGMENTER"):
            parse_row(bad)
    # embedder and reasoner: the offline defaults unless named, and named in the label then
    assert parse_row("a/b/color_hist/rules") == BenchRow("a", "b")
    three = parse_row("learned/learned/learned")
    assert (three.embedder, three.reasoner) == ("learned", "rules")
    assert three.label == "learned/learned/learned/rules"
    four = parse_row("learned/learned/learned/learned_rules")
    assert four.reasoner == "learned_rules" and parse_row(four.label) == four
    # default: the default pipeline and the oracle row beside it
    assert resolve_rows() == [BenchRow("geometric", "geometric"), ORACLE_ROW]
    assert resolve_rows(["oracle/geometric"]) == [BenchRow("oracle", "geometric"), ORACLE_ROW]
    assert resolve_rows(["oracle/oracle", "geometric/sam"]) == [ORACLE_ROW,
                                                                BenchRow("geometric", "sam")]
    assert resolve_rows(["geometric/geometric"], oracle_row=False) == [
        BenchRow("geometric", "geometric")]
    # legacy flags: exactly the old rows
    assert resolve_rows(detectors=["geometric", "oracle"], part_segmenter="sam") == [
        BenchRow("geometric", "sam"), BenchRow("oracle", "sam")]
    assert resolve_rows(detectors=["oracle"]) == [BenchRow("oracle", "geometric")]
    with pytest.raises(ValueError, match="--rows replaces --detectors"):
        resolve_rows(["oracle/oracle"], detectors=["geometric"])


def test_cli_rejects_bad_rows_naming_the_flag(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    from physgraph_bench.cli.bench_cmd import main

    for argv, words in ((["--rows", "oracle"], ("--rows", "DETECTOR/PART_SEGMENTER")),
                        (["--rows", "nosuch/oracle"], ("--rows", "unknown detector")),
                        (["--rows", "oracle/nosuch"], ("--rows", "unknown part segmenter")),
                        (["--rows", "oracle/oracle", "--detectors", "geometric"],
                         ("--rows replaces",)),
                        ([], ("--suites",))):
        suite = [] if not argv else ["--suites", "ci"]
        with pytest.raises(SystemExit) as e:
            main("bench", [*suite, "--out", str(tmp_path), *argv])
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert all(w in err for w in words), err
    assert not (tmp_path / "bench.json").exists()


def test_bench_several_suites_layout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every suite made and run with every row; the baseline and scaling pair are skipped
    by default with several suites; no pipeline runs (a fake ``run_scene``)."""
    from types import SimpleNamespace

    import physgraph_bench.benchmark as bench
    import physgraph_bench.synth.suites as suites

    made, ran = [], []
    recipes = {"ci": ["c0", "c1"], "full": ["f0"], "scaling": ["s0", "s1"]}
    monkeypatch.setattr(suites, "write_suite", lambda name, out, progress=True: made.append(name))
    monkeypatch.setattr(suites, "suite_recipes",
                        lambda name: [SimpleNamespace(name=n) for n in recipes[name]])

    def fake_run(scene_dir: str, detector: str, reasoning: bool = True, stride: int = 1,
                 part_segmenter: str = "geometric", embedder: str = "color_hist",
                 reasoner: str = "rules", settings: dict | None = None) -> dict:
        ran.append((Path(scene_dir).parent.name, Path(scene_dir).name, detector,
                    part_segmenter, stride))
        art = _art(3, 2 if detector == "geometric" else 3)
        return {"scene": Path(scene_dir).name, "frames": 2, "perception_ms_per_frame": 10.0,
                "per_stage_ms": dict.fromkeys(STAGES, 1.0), "peak_rss_mb": 100.0,
                "objects_mapped": 2, "detections_per_frame": 1.0,
                "metrics": {"articulation": art, "segmentation": {"instance_mean_iou": 0.5}}}

    monkeypatch.setattr(bench, "run_scene", fake_run)
    result = run_bench(["ci", "full"], tmp_path / "out", isolate=False, progress=False)
    assert made == ["ci", "full"]  # no scaling suite
    assert "scaling" not in result and "detectors" not in result
    assert all("baseline" not in e for e in result["suites"].values())
    assert result["rows"] == ["geometric/geometric", "oracle/oracle"]
    assert len(ran) == 2 * 3 and {r[4] for r in ran} == {1}
    ci = result["suites"]["ci"]
    assert ci["scene_names"] == ["c0", "c1"]
    assert ci["rows"]["geometric/geometric"]["false_joints_per_scene"] == 1.0
    assert ci["rows"]["oracle/oracle"]["false_joints_per_scene"] == 0.0
    assert ci["rows"]["oracle/oracle"]["part_segmenter"] == "oracle"
    saved = json.loads((tmp_path / "out" / "bench.json").read_text())
    assert saved["suite_names"] == ["ci", "full"] and list(saved["suites"]) == ["ci", "full"]
    assert len(side_by_side(saved)) == 4
    # flags still allow the extras with several suites
    ran.clear()
    result = run_bench(["ci", "full"], tmp_path / "out2", isolate=False, progress=False,
                       rows=["geometric/geometric"], oracle_row=False,
                       baseline=["connected_components"], baseline_stride=3, scaling=True)
    assert result["suites"]["full"]["baseline"]["stride"] == 3
    assert result["scaling"]["objects"] == [2, 2]
    # one suite: the old top-level keys, the detectors keyed by name
    one = run_bench("ci", tmp_path / "out3", isolate=False, progress=False, scaling=False,
                    baseline=[])
    assert one["suite"] == "ci" and set(one["detectors"]) == {"geometric", "oracle"}
    assert one["fps"] == pytest.approx(100.0) and set(one["per_stage_ms"]) == set(STAGES)
    assert "baseline" not in one
    clash = run_bench("ci", tmp_path / "out4", isolate=False, progress=False, scaling=False,
                      baseline=[], rows=["oracle/geometric"])
    assert set(clash["detectors"]) == {"oracle/geometric", "oracle/oracle"}


@pytest.mark.slow
def test_bench_cli_suites_rows_on_ci(tmp_path: Path, ci_data: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    """``bench --suites ci --rows oracle/oracle``: the real pipeline, the tables printed."""
    from physgraph_bench.cli.bench_cmd import main

    out = tmp_path / "out"
    assert main("bench", ["--suites", "ci", "--rows", "oracle/oracle", "--out", str(out),
                          "--data", str(ci_data), "--no-isolate", "--baseline",
                          "--no-scaling"]) == 0
    printed = capsys.readouterr().out
    assert "suites side by side" in printed and "false joints" in printed  # headers wrap
    saved = json.loads((out / "bench.json").read_text())
    assert saved["rows"] == ["oracle/oracle"] and "baseline" not in saved
    row = saved["suites"]["ci"]["rows"]["oracle/oracle"]
    assert row["detector"] == row["part_segmenter"] == "oracle" and len(row["scenes"]) == 3
    assert saved["detectors"]["oracle"] == row
    (line,) = side_by_side(saved)
    assert line["suite"] == "ci" and line["n_pred"] == row["articulation"]["n_pred"]
    assert line["false_joints_per_scene"] == pytest.approx(
        sum(r["false_joints"] for r in row["scenes"]) / 3)
    assert line["objects_r3"] == row["scene_graph"]["objects"]["recall"]["3"] > 0


def test_check_rows_names_the_unknown_stage_backend() -> None:
    from physgraph_bench.benchmark import check_rows

    check_rows([BenchRow("geometric", "geometric"), ORACLE_ROW])  # installed: no error
    with pytest.raises(ValueError, match="unknown embedder 'nope'.*geometric/geometric/nope"):
        check_rows([parse_row("geometric/geometric/nope")])
    with pytest.raises(ValueError, match="unknown reasoner 'nah'"):
        check_rows([parse_row("geometric/geometric/color_hist/nah")])


def test_settings_reach_only_the_backends_that_take_them() -> None:
    from physgraph_bench.benchmark import check_settings, parse_settings, row_settings

    s = parse_settings(["detector.model=/m.onnx", "reasoner.motion_threshold=0.7",
                        "detector.fg_threshold=0.4"])
    assert s == {"detector": {"model": "/m.onnx", "fg_threshold": 0.4},
                 "reasoner": {"motion_threshold": 0.7}}
    learned = parse_row("learned/learned/learned/learned_rules")
    rows = [learned, ORACLE_ROW]
    check_settings(rows, s)
    assert row_settings(learned, s) == s
    assert row_settings(ORACLE_ROW, s) == {}  # the oracle detector has no model file
    with pytest.raises(ValueError, match="no row's detector .*geometric, oracle.*'model'"):
        check_settings([BenchRow("geometric", "geometric"), ORACLE_ROW], s)
    for bad in ("detector.model", "model=x", "mapper.k=1", "detector.=1"):
        with pytest.raises(ValueError, match="--set: .*STAGE.KEY=VALUE"):
            parse_settings([bad])
