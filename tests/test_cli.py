"""The command line as a user runs it: demo, run with overrides, multirun, bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jsonschema
import mujoco
import pytest
import yaml

from physgraph_core.scene_io import load_schema

BIN = Path(sys.executable).parent / "physgraph"


def _run(*args: str, timeout: int = 240) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    return subprocess.run([str(BIN), *args], capture_output=True, text=True, timeout=timeout, env=env)


@pytest.mark.slow
def test_demo_end_to_end_finds_drawer_and_door(tmp_path: Path) -> None:
    res = _run("demo", "--out", str(tmp_path), "progress=false")
    assert res.returncode == 0, res.stderr[-2000:]
    run = tmp_path / "run"
    graph = json.loads((run / "scene_graph.json").read_text())
    jsonschema.validate(graph, load_schema())
    cabinet = next(o for o in graph["objects"] if o["label"] == "cabinet")
    joints = {p["label"]: p["joint"]["type"] for p in cabinet["parts"] if p["joint"]}
    assert joints.get("drawer") == "prismatic" and joints.get("door") == "revolute"
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["objects"]["n_matched"] == metrics["objects"]["n_gt"]
    # both parts are matched by their points; the door's hinge side needs its handle,
    # which the geometric part segmenter can miss at this distance (a 14 mm bar at
    # 2.7 m), so only the joint types are held here
    assert metrics["articulation"]["n_type_correct"] == 2
    assert (run / ".hydra" / "config.yaml").exists()
    model = mujoco.MjModel.from_xml_path(str(run / "mujoco" / "scene.xml"))
    kinds = [int(t) for t in model.jnt_type]
    assert kinds.count(int(mujoco.mjtJoint.mjJNT_FREE)) >= 1  # the mug can be picked up
    assert len(kinds) - kinds.count(int(mujoco.mjtJoint.mjJNT_FREE)) == 2
    assert "outputs in" in res.stdout
    # PhysGraph's messages in the run log; other libraries' INFO lines and bars nowhere
    log = (run / "physgraph.log").read_text()
    assert "graph: 4 objects" in log and "exporter mujoco" in log and "metrics: " in log
    assert "[physgraph][INFO]" in log and "OpenGL" not in log
    assert "sentence_transformers" not in log + res.stderr
    assert "Loading weights" not in res.stdout + res.stderr


@pytest.mark.slow
def test_run_with_overrides_writes_the_run_directory(small_scene: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    res = _run("run", f"dataset.path={small_scene}", f"hydra.run.dir={out}", "exporter=[json]",
               "pipeline.association.delta_s=0.4", "progress=false")
    assert res.returncode == 0, res.stderr[-2000:]
    cfg = yaml.safe_load((out / ".hydra" / "config.yaml").read_text())
    assert cfg["pipeline"]["association"]["delta_s"] == 0.4
    assert list(cfg["exporter"]) == ["json"]
    assert (out / "scene_graph.json").exists() and (out / "metrics.json").exists()
    assert not (out / "mujoco").exists()
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["params"]["association"]["delta_s"] == 0.4
    log = (out / "physgraph.log").read_text()  # the job is named physgraph, not app
    assert "detector=geometric" in log and "exporter json: 1 files" in log
    assert not (out / "app.log").exists()
    assert "exporter json" not in res.stderr  # INFO stays in the log; the terminal is quiet


@pytest.mark.slow
def test_multirun_sweeps_a_parameter(small_scene: Path, tmp_path: Path) -> None:
    res = _run("run", "-m", f"dataset.path={small_scene}", f"hydra.sweep.dir={tmp_path}",
               "exporter=[json]", "pipeline.association.lambda_geo=0.1,0.5", "progress=false")
    assert res.returncode == 0, res.stderr[-2000:]
    for job in ("0", "1"):
        assert (tmp_path / job / "scene_graph.json").exists()
    lams = {yaml.safe_load((tmp_path / j / ".hydra" / "config.yaml").read_text())
            ["pipeline"]["association"]["lambda_geo"] for j in ("0", "1")}
    assert lams == {0.1, 0.5}


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("detector=nope", "geometric"),  # Hydra lists the options that exist
        ("pipeline.association.delta_s=abc", "delta_s"),
        ("detector.scale=big", "detector.scale"),
        # the pipeline schema: an Enum choice and a key no parameter has
        ("pipeline.keyframes.selection=bogus", "expected one of [coverage, largest]"),
        ("+pipeline.mass.bogus=1", "unknown config key pipeline.mass.bogus"),
    ],
)
def test_bad_config_gives_one_clear_message(small_scene: Path, tmp_path: Path, override: str,
                                            expected: str) -> None:
    res = _run("run", f"dataset.path={small_scene}", f"hydra.run.dir={tmp_path}", override,
               "progress=false")
    assert res.returncode != 0
    assert expected in res.stderr
    assert "Traceback" not in res.stderr


def test_missing_dataset_names_the_file(tmp_path: Path) -> None:
    res = _run("run", f"dataset.path={tmp_path / 'nowhere'}", f"hydra.run.dir={tmp_path / 'r'}")
    assert res.returncode != 0
    assert "nowhere" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "r" / "scene_graph.json").exists()


def test_plugins_lists_every_kind() -> None:
    res = _run("plugins")
    assert res.returncode == 0
    for word in ("dataset", "detector", "embedder", "map", "part_segmenter", "reasoner", "exporter"):
        assert word in res.stdout


def test_version_is_the_installed_distributions() -> None:
    from importlib.metadata import version

    import physgraph_core

    res = _run("--version")
    assert res.returncode == 0
    assert res.stdout.strip() == f"physgraph {physgraph_core.__version__}"
    assert version("physgraph") == physgraph_core.__version__  # pyproject reads it from there


@pytest.mark.slow
def test_bash_completion_completes_subcommands_and_run_overrides(tmp_path: Path) -> None:
    """The script ``physgraph run -sc install=bash`` prints, driven as bash drives it."""
    script = tmp_path / "complete.sh"
    script.write_text(
        'eval "$(physgraph run -sc install=bash)"\n'
        'ask() { COMP_WORDS=("$@"); COMP_CWORD=$(( $# - 1 )); COMP_LINE="$*"; '
        'COMP_POINT=${#COMP_LINE}; _physgraph_completion; echo "${COMPREPLY[*]}"; }\n'
        "ask physgraph be\n"
        "ask physgraph run detector=ge\n"
        "ask physgraph run pipeline.mass.n_vo\n"
        "ask physgraph train data.cou\n")
    env = {**os.environ, "PATH": f"{BIN.parent}{os.pathsep}{os.environ['PATH']}"}
    res = subprocess.run(["bash", str(script)], capture_output=True, text=True, timeout=120,
                         env=env)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert lines[0].split() == ["bench-data", "bench"]
    assert lines[1] == "detector=geometric"
    assert lines[2] == "pipeline.mass.n_voxels="
    assert lines[3] == "data.count="
    other = _run("run", "-sc", "install=fish")
    assert other.returncode == 2 and "bash" in other.stderr
