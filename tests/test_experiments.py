"""Sweeps as users run them: failures recorded, resumable, same results on every launcher,
dataset-level runs, provenance, and the experiment presets (docs/experiments.md)."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

BIN = Path(sys.executable).parent / "physgraph"
RAY = Path(sys.executable).parent / "ray"
SWEEP = ("exporter=[json]", "pipeline.association.lambda_geo=0.1,0.5", "progress=false")


def _run(*args: str, timeout: int = 300, env: dict[str, str] | None = None):
    return subprocess.run([str(BIN), *args], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})


def _graphs(sweep: Path) -> dict[str, bytes]:
    return {j: (sweep / j / "scene_graph.json").read_bytes() for j in ("0", "1")}


@pytest.fixture(scope="module")
def serial_sweep(small_scene: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    sweep = tmp_path_factory.mktemp("serial")
    res = _run("run", "-m", f"dataset.path={small_scene}", f"hydra.sweep.dir={sweep}", *SWEEP)
    assert res.returncode == 0, res.stderr[-3000:]
    return sweep


@pytest.fixture(scope="module")
def two_scene_suite(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from physgraph_bench.synth import build_demo_scene, write_scene

    root = tmp_path_factory.mktemp("suite")
    for seed in (0, 1):
        write_scene(build_demo_scene(seed=seed, n_frames=6, width=320, height=240),
                    root / f"demo_{seed}", progress=False)
    return root


@pytest.mark.slow
def test_same_config_and_data_give_an_identical_scene_graph(serial_sweep: Path,
                                                            small_scene: Path,
                                                            tmp_path: Path) -> None:
    res = _run("run", f"dataset.path={small_scene}", f"hydra.run.dir={tmp_path}",
               "exporter=[json]", "pipeline.association.lambda_geo=0.1", "progress=false")
    assert res.returncode == 0, res.stderr[-3000:]
    assert (tmp_path / "scene_graph.json").read_bytes() == _graphs(serial_sweep)["0"]
    # the two sweep values really give different runs (so equality above means something)
    cfgs = [yaml.safe_load((serial_sweep / j / ".hydra" / "config.yaml").read_text())
            for j in ("0", "1")]
    assert [c["pipeline"]["association"]["lambda_geo"] for c in cfgs] == [0.1, 0.5]
    prov = [json.loads((serial_sweep / j / "provenance.json").read_text()) for j in ("0", "1")]
    assert prov[0]["config_digest"] != prov[1]["config_digest"]


@pytest.mark.slow
def test_provenance_records_config_seeds_versions_git_and_input_hashes(
        serial_sweep: Path, small_scene: Path) -> None:
    from physgraph_core.provenance import input_digest

    prov = json.loads((serial_sweep / "0" / "provenance.json").read_text())
    assert prov["config"]["pipeline"]["association"]["lambda_geo"] == 0.1
    assert prov["seeds"]["pipeline.seed"] == 0 and "detector.seed" in prov["seeds"]
    for package in ("numpy", "hydra-core", "omegaconf", "open3d", "mujoco"):
        assert prov["packages"][package]
    head = subprocess.run(["git", "-C", str(Path(__file__).parent), "rev-parse", "HEAD"],
                          capture_output=True, text=True)
    if head.returncode == 0:  # a checkout (CI clones one)
        assert prov["git"]["revision"] == head.stdout.strip()
    assert prov["input"] == input_digest(small_scene)
    assert prov["input"]["files"]["scene.json"] and prov["input"]["n_files"] > 12
    assert prov["llm_cache"] is None  # the rules reasoner calls no model
    assert prov["timings"]["perception_s"] > 0  # times live here, not in the graph
    graph = json.loads((serial_sweep / "0" / "scene_graph.json").read_text())
    assert "timings" not in graph["provenance"] and "stage_seconds" not in graph["provenance"]


def test_input_digest_changes_with_any_frame(tmp_path: Path, small_scene: Path) -> None:
    from physgraph_core.provenance import input_digest

    copy = tmp_path / "scene"
    shutil.copytree(small_scene, copy)
    before = input_digest(copy)
    depth = sorted((copy / "depth").iterdir())[3]
    depth.write_bytes(depth.read_bytes() + b"\0")
    after = input_digest(copy)
    assert after["sha256"] != before["sha256"] and after["files"] == before["files"]


@pytest.mark.slow
def test_joblib_launcher_gives_the_serial_results(serial_sweep: Path, small_scene: Path,
                                                  tmp_path: Path) -> None:
    res = _run("run", "-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
               f"dataset.path={small_scene}", f"hydra.sweep.dir={tmp_path}", *SWEEP)
    assert res.returncode == 0, res.stderr[-3000:]
    assert _graphs(tmp_path) == _graphs(serial_sweep)
    states = {json.loads((tmp_path / j / "status.json").read_text())["state"] for j in ("0", "1")}
    assert states == {"done"}


@pytest.mark.slow
def test_ray_launcher_on_a_local_cluster_gives_the_serial_results(
        serial_sweep: Path, small_scene: Path, tmp_path: Path) -> None:
    """The test starts a one-node Ray cluster, sweeps through hydra-ray-launcher onto it,
    and stops it. Ray 2.61 starts clusters with token authentication: the test's cluster
    and its sweep share a token of their own (``RAY_AUTH_TOKEN``), so no ``~/.ray`` token
    is needed or written."""
    env = {"RAY_ADDRESS": "", "RAY_USAGE_STATS_ENABLED": "0",
           "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    start = subprocess.run([str(RAY), "start", "--head", "--num-cpus=2", "--port=0",
                            "--include-dashboard=false", "--disable-usage-stats"],
                           capture_output=True, text=True, timeout=120,
                           env={**os.environ, **env})
    assert start.returncode == 0, start.stderr[-2000:]
    try:
        res = _run("run", "-m", "hydra/launcher=ray", "hydra.launcher.ray.init.address=auto",
                   "+hydra.launcher.ray.init.object_store_memory=null",
                   f"dataset.path={small_scene}", f"hydra.sweep.dir={tmp_path}", *SWEEP,
                   env={"RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_TOKEN": env["RAY_AUTH_TOKEN"]})
        assert res.returncode == 0, res.stderr[-3000:]
        assert "Connecting to existing Ray cluster" in res.stderr + res.stdout
        assert _graphs(tmp_path) == _graphs(serial_sweep)
    finally:
        subprocess.run([str(RAY), "stop", "--force"], capture_output=True, timeout=120,
                       env={**os.environ, **env})


@pytest.mark.slow
def test_a_failed_run_is_recorded_and_the_others_finish(small_scene: Path,
                                                        tmp_path: Path) -> None:
    """Through joblib: the runs happen in worker processes, the exit status and
    sweep.json in the launching one."""
    missing = tmp_path / "no_such_scene"
    sweep = tmp_path / "sweep"
    res = _run("run", "-m", "hydra/launcher=joblib", f"dataset.path={missing},{small_scene}",
               f"hydra.sweep.dir={sweep}", "exporter=[json]", "progress=false")
    assert res.returncode == 2
    failed = json.loads((sweep / "0" / "status.json").read_text())
    assert failed["state"] == "failed" and str(missing) in failed["error"]["message"]
    assert failed["error"]["type"] == "InputError" and failed["error"]["traceback"]
    done = json.loads((sweep / "1" / "status.json").read_text())
    assert done["state"] == "done" and (sweep / "1" / "scene_graph.json").is_file()
    summary = json.loads((sweep / "sweep.json").read_text())
    assert summary["counts"] == {"done": 1, "failed": 1}
    assert "run 0: failed" in res.stdout
    rep = _run("report", str(sweep))
    assert rep.returncode == 0, rep.stderr
    table = (sweep / "report" / "report.md").read_text()
    assert "failed" in table and "scene folder not found" in table


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_without_redoing_finished_runs(small_scene: Path,
                                                                    tmp_path: Path) -> None:
    args = ("run", "-m", f"dataset.path={small_scene}", f"hydra.sweep.dir={tmp_path}",
            "exporter=[json]", "progress=false")
    assert _run(*args, "pipeline.association.lambda_geo=0.1,0.5").returncode == 0
    # a folder left from an earlier, larger sweep into the same folder: not this sweep's
    stale = tmp_path / "5"
    shutil.copytree(tmp_path / "1" / ".hydra", stale / ".hydra")
    (stale / "status.json").write_text(json.dumps({"state": "failed", "error": {}}))
    os.utime(stale / ".hydra" / "overrides.yaml", (1e9, 1e9))
    # run 1 was cut short: its status still says running
    (tmp_path / "1" / "status.json").write_text(json.dumps({"state": "running"}))
    kept = (tmp_path / "0" / "scene_graph.json").stat().st_mtime_ns
    res = _run(*args, "pipeline.association.lambda_geo=0.1,0.5")
    assert res.returncode == 0, res.stderr[-3000:]
    log = (tmp_path / "0" / "physgraph.log").read_text()  # the run log says why it was kept
    assert f"{tmp_path / '0'}: done before with this config, kept" in log
    assert (tmp_path / "0" / "scene_graph.json").stat().st_mtime_ns == kept
    assert json.loads((tmp_path / "1" / "status.json").read_text())["state"] == "done"
    counted = [r["run"] for r in json.loads((tmp_path / "sweep.json").read_text())["runs"]]
    assert counted == ["0", "1"]  # the stale folder 5 is not counted (nor fails the exit)
    # a run whose config changed is redone, even though its folder says done
    redo = _run(*args, "pipeline.association.lambda_geo=0.1,0.9")
    assert redo.returncode == 0
    assert "1: done before" not in (tmp_path / "1" / "physgraph.log").read_text()
    cfg = yaml.safe_load((tmp_path / "1" / ".hydra" / "config.yaml").read_text())
    prov = json.loads((tmp_path / "1" / "provenance.json").read_text())
    assert cfg["pipeline"]["association"]["lambda_geo"] == 0.9
    assert prov["config"]["pipeline"]["association"]["lambda_geo"] == 0.9


def test_a_run_on_data_without_ground_truth_writes_no_metrics(small_scene: Path,
                                                               tmp_path: Path) -> None:
    scene = tmp_path / "scene"
    shutil.copytree(small_scene, scene)
    shutil.rmtree(scene / "gt")
    res = _run("run", f"dataset.path={scene}", f"hydra.run.dir={tmp_path / 'run'}",
               "exporter=[json]", "progress=false")
    assert res.returncode == 0, res.stderr[-3000:]
    run = tmp_path / "run"
    assert (run / "scene_graph.json").is_file() and not (run / "metrics.json").exists()
    assert not (run / "affordances.json").exists()
    assert json.loads((run / "status.json").read_text())["state"] == "done"


@pytest.mark.slow
def test_a_secret_in_the_config_is_in_no_output_file(small_scene: Path, tmp_path: Path) -> None:
    res = _run("run", f"dataset.path={small_scene}", f"hydra.run.dir={tmp_path}",
               "exporter=[json]", "progress=false", "+api_token=sk-not-for-files",
               "+reasoner_url=https://ann:pw-not-for-files@host/v1")
    assert res.returncode == 0, res.stderr[-3000:]
    for name in ("scene_graph.json", "provenance.json", "metrics.json", "status.json",
                 ".hydra/config.yaml", ".hydra/overrides.yaml", ".hydra/hydra.yaml",
                 "physgraph.log"):
        text = (tmp_path / name).read_text()
        assert "sk-not-for-files" not in text and "pw-not-for-files" not in text, name
    snapshot = yaml.safe_load((tmp_path / ".hydra" / "config.yaml").read_text())
    assert snapshot["api_token"] == "<redacted>"
    assert snapshot["reasoner_url"] == "https://<redacted>@host/v1"
    assert "+api_token=<redacted>" in (tmp_path / ".hydra" / "overrides.yaml").read_text()
    graph = json.loads((tmp_path / "scene_graph.json").read_text())
    assert graph["provenance"]["config"]["api_token"] == "<redacted>"


def test_secrets_never_reach_provenance_and_the_digest_ignores_non_results(
        tmp_path: Path) -> None:
    from physgraph_core.provenance import config_digest, git_revision, redact

    cfg = {"reasoner": {"name": "litellm", "api_key": "sk-123", "api_key_env": "OPENAI_API_KEY",
                        "api_base": "https://user:pw@host/v1", "token": None},
           "progress": True, "report": {"metrics": ["a"]}, "pipeline": {"seed": 0}}
    safe = redact(cfg)
    assert safe["reasoner"]["api_key"] == "<redacted>" and "sk-123" not in json.dumps(safe)
    assert safe["reasoner"]["api_key_env"] == "OPENAI_API_KEY"  # a name, not a secret
    assert safe["reasoner"]["api_base"] == "https://<redacted>@host/v1"
    assert cfg["reasoner"]["api_key"] == "sk-123"  # the input is not changed
    same = {**cfg, "progress": False, "report": {"metrics": ["b"]}}
    assert config_digest(cfg) == config_digest(same)
    assert config_digest(cfg) != config_digest({**cfg, "pipeline": {"seed": 1}})
    assert config_digest(cfg, scene="a") != config_digest(cfg, scene="b")
    other = tmp_path / "repo"  # some other checkout: not PhysGraph's revision
    subprocess.run(["git", "init", "-q", str(other)], check=True)
    assert git_revision(other) is None


@pytest.mark.slow
def test_a_dataset_level_run_processes_every_scene_and_pools(two_scene_suite: Path,
                                                             tmp_path: Path) -> None:
    res = _run("run", "dataset=suite", f"dataset.path={two_scene_suite}",
               f"hydra.run.dir={tmp_path}", "exporter=[json]", "progress=false")
    assert res.returncode == 0, res.stderr[-3000:]
    per_scene = {}
    for name in ("demo_0", "demo_1"):
        folder = tmp_path / "scenes" / name
        assert (folder / "scene_graph.json").is_file()
        assert json.loads((folder / "status.json").read_text())["state"] == "done"
        per_scene[name] = json.loads((folder / "metrics.json").read_text())
    pooled = json.loads((tmp_path / "metrics.json").read_text())
    assert pooled["n_scenes"] == 2 and set(pooled["per_scene"]) == set(per_scene)
    assert pooled["objects"]["n_gt"] == sum(m["objects"]["n_gt"] for m in per_scene.values())
    assert pooled["articulation"]["n_gt"] == sum(m["articulation"]["n_gt"]
                                                 for m in per_scene.values())
    prov = json.loads((tmp_path / "provenance.json").read_text())
    assert set(prov["input"]["scenes"]) == {"demo_0", "demo_1"}
    assert all(len(h) == 64 for h in prov["input"]["scenes"].values())


@pytest.mark.slow
def test_a_failed_scene_is_recorded_the_rest_finish_and_a_rerun_resumes(
        two_scene_suite: Path, tmp_path: Path) -> None:
    suite = tmp_path / "suite"
    shutil.copytree(two_scene_suite, suite)
    broken = sorted((suite / "demo_1" / "depth").iterdir())[2]
    good = broken.read_bytes()
    broken.write_bytes(b"not a png")
    run_dir = tmp_path / "run"
    args = ("run", "dataset=suite", f"dataset.path={suite}", f"hydra.run.dir={run_dir}",
            "exporter=[json]", "progress=false")
    res = _run(*args)
    assert res.returncode == 2
    assert broken.name in res.stderr  # the message names the file
    status = json.loads((run_dir / "scenes" / "demo_1" / "status.json").read_text())
    assert status["state"] == "failed" and broken.name in status["error"]["message"]
    assert json.loads((run_dir / "scenes.json").read_text())["failed"].keys() == {"demo_1"}
    pooled = json.loads((run_dir / "metrics.json").read_text())
    assert pooled["n_scenes"] == 1  # what finished is kept and pooled
    kept = (run_dir / "scenes" / "demo_0" / "scene_graph.json").stat().st_mtime_ns
    broken.write_bytes(good)
    assert _run(*args).returncode == 0
    assert (run_dir / "scenes" / "demo_0" / "scene_graph.json").stat().st_mtime_ns == kept
    assert json.loads((run_dir / "metrics.json").read_text())["n_scenes"] == 2


EXPERIMENTS = sorted(p.stem for p in (Path(__file__).parents[1] / "conf" / "experiment")
                     .glob("*.yaml"))


@pytest.mark.slow
def test_experiment_presets_compose_and_name_real_metrics(two_scene_suite: Path,
                                                          tmp_path: Path) -> None:
    """Every preset composes onto the suite reader, its report columns are metrics a
    dataset-level run writes, and its swept keys exist in the config."""
    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    from physgraph_core.registry import load_registry
    from physgraph_core.report import flatten_metrics

    assert {"segmentation", "mass", "articulation", "scene_graph", "affordance",
            "ablation_backends", "ablation_lambda", "ablation_delta_s", "ablation_n_voxels",
            "ablation_keyframes"} <= set(EXPERIMENTS)
    res = _run("run", "dataset=suite", f"dataset.path={two_scene_suite}",
               f"hydra.run.dir={tmp_path}", "exporter=[json]", "progress=false",
               "dataset.scenes=[demo_0]")
    assert res.returncode == 0, res.stderr[-3000:]
    written = set(flatten_metrics(json.loads((tmp_path / "metrics.json").read_text())))
    load_registry().store_configs()
    with initialize_config_module(version_base="1.3", config_module="physgraph_conf"):
        for name in EXPERIMENTS:
            cfg = compose("config", [f"+experiment={name}", f"dataset.path={two_scene_suite}"],
                          return_hydra_config=True)
            assert cfg.dataset.name == "suite" and list(cfg.exporter) == ["json"], name
            columns = list(cfg.report.metrics)
            assert columns and set(columns) <= written, (name, set(columns) - written)
            for key in (cfg.hydra.sweeper.params or {}):
                assert OmegaConf.select(cfg, key) is not None, (name, key)
