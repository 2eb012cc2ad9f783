"""``physgraph bench`` writes the figures it promises, and they are consistent."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from physgraph_core.benchmark import STAGES, run_bench, summarise


def test_bench_ci_writes_bench_json(tmp_path: Path) -> None:
    result = run_bench("ci", tmp_path / "out", data=tmp_path / "data", detectors=("oracle",),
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
