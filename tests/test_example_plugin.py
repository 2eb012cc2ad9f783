"""The example third-party plugin, installed for real: discovered, configured, run.

``docs/examples/physgraph-example-plugin`` is built and installed offline, non-editable,
with pip (``--no-index --no-deps --no-build-isolation``) into a folder of its own that the
subprocesses below put on ``PYTHONPATH``. That proves discovery goes through the
package's ``physgraph`` entry point (its dist-info), as for any pip-installed plugin,
without touching the shared environment: other test runs never see it, and nothing needs
uninstalling afterwards. Then ``physgraph plugins`` must list ``depth_blobs`` from
``physgraph-example-plugin``, ``physgraph run detector=depth_blobs detector.min_area=20``
must produce a scene graph, an unknown detector must fail listing the available names,
and the example's own tests must pass against the installed package.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from physgraph_core.scene_io import load_graph
from physgraph_bench.synth import build_demo_scene, write_scene

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "docs" / "examples" / "physgraph-example-plugin"
DIST = "physgraph-example-plugin"
BIN = Path(sys.executable).parent  # the venv's bin/ (not resolved: keep the venv)
TIMEOUT = 120


def _offline_build_problem() -> str | None:
    """Why setuptools in this environment cannot build a wheel without isolation, if so."""
    try:
        import setuptools
    except ImportError:
        return "setuptools is not installed"
    version = tuple(int(p) for p in setuptools.__version__.split(".")[:2] if p.isdigit())
    if version >= (70, 1) or importlib.util.find_spec("wheel") is not None:
        return None
    return (f"setuptools {setuptools.__version__} needs the 'wheel' package to build a wheel "
            "offline (pip install wheel, or setuptools>=70.1)")


def _run(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(args, env=env, cwd=cwd, capture_output=True, text=True,
                          timeout=TIMEOUT, stdin=subprocess.DEVNULL)


def _clean_env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("MUJOCO_GL", None)  # the pipeline never renders; an odd value must not matter
    env.pop("HYDRA_FULL_ERROR", None)
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    env["PIP_NO_INPUT"] = "1"
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _output(proc: subprocess.CompletedProcess) -> str:
    return f"exit {proc.returncode}\n--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}"


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("example_plugin")


@pytest.fixture(scope="module")
def plugin_env(work) -> dict[str, str]:
    """An environment whose Python sees the example plugin installed from a wheel."""
    problem = _offline_build_problem()
    if problem:
        pytest.skip(problem)
    # build from a copy: an in-tree build would leave build/ and *.egg-info in the repo
    src = work / "src"
    shutil.copytree(EXAMPLE, src, ignore=shutil.ignore_patterns(
        "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache"))
    site = work / "site"
    env = _clean_env()
    proc = _run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
                 "--no-index", "--target", str(site), str(src)], env, work)
    assert proc.returncode == 0, f"pip install of the example failed:\n{_output(proc)}"
    assert any(site.glob("physgraph_example_plugin-*.dist-info/entry_points.txt")), \
        f"no dist-info with entry points in {site}: {sorted(p.name for p in site.iterdir())}"
    env["PYTHONPATH"] = os.pathsep.join([str(site), *filter(None, [env.get("PYTHONPATH")])])
    return env


@pytest.fixture(scope="module")
def scene(work) -> Path:
    return write_scene(build_demo_scene(seed=0, n_frames=4, width=160, height=120),
                       work / "scene", progress=False)


def test_installed_package_is_the_one_imported(plugin_env, work):
    proc = _run([sys.executable, "-c",
                 "import physgraph_example_plugin as m; print(m.__file__)"], plugin_env, work)
    assert proc.returncode == 0, _output(proc)
    assert Path(proc.stdout.strip()).is_relative_to(work / "site"), _output(proc)


def test_plugins_lists_depth_blobs_from_its_package(plugin_env, work):
    proc = _run([str(BIN / "physgraph"), "plugins"], plugin_env, work)
    assert proc.returncode == 0, _output(proc)
    rows = [line for line in proc.stdout.splitlines() if "depth_blobs" in line]
    assert rows, f"depth_blobs is not listed:\n{_output(proc)}"
    assert "detector" in rows[0] and DIST in rows[0], f"row: {rows[0]!r}\n{_output(proc)}"


@pytest.mark.slow
def test_run_with_the_plugin_detector(plugin_env, work, scene):
    run_dir = work / "run"
    proc = _run([str(BIN / "physgraph"), "run", f"dataset.path={scene}", "detector=depth_blobs",
                 "detector.min_area=20", "exporter=[json]", f"hydra.run.dir={run_dir}",
                 "progress=false"], plugin_env, work)
    assert proc.returncode == 0, _output(proc)
    graph_path = run_dir / "scene_graph.json"
    assert graph_path.is_file(), f"no scene_graph.json in {run_dir}:\n{_output(proc)}"
    load_graph(graph_path)  # valid against the schema
    assert not (run_dir / "mujoco").exists(), "exporter=[json] must select the json exporter only"
    cfg = OmegaConf.load(run_dir / ".hydra" / "config.yaml")
    assert cfg.detector.name == "depth_blobs"
    assert cfg.detector.min_area == 20
    assert cfg.detector.max_depth_quantile == 0.5  # the dataclass default, with no YAML


def test_unknown_detector_lists_the_available_ones(plugin_env, work, scene):
    run_dir = work / "run_nope"
    proc = _run([str(BIN / "physgraph"), "run", f"dataset.path={scene}", "detector=nope",
                 f"hydra.run.dir={run_dir}", "progress=false"], plugin_env, work)
    assert proc.returncode != 0, _output(proc)
    text = proc.stdout + proc.stderr
    assert "nope" in text, _output(proc)
    for name in ("depth_blobs", "geometric"):
        assert name in text, f"{name!r} not among the names offered:\n{_output(proc)}"
    assert not (run_dir / "scene_graph.json").exists()


def test_bad_plugin_config_value_is_refused(plugin_env, work, scene):
    proc = _run([str(BIN / "physgraph"), "run", f"dataset.path={scene}", "detector=depth_blobs",
                 "detector.min_area=lots", f"hydra.run.dir={work / 'run_bad'}",
                 "progress=false"], plugin_env, work)
    assert proc.returncode != 0, _output(proc)
    assert "min_area" in proc.stdout + proc.stderr, _output(proc)


@pytest.mark.slow
def test_the_example_packages_own_tests_pass(plugin_env, work):
    src = work / "src"
    proc = _run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rs"],
                plugin_env, src)
    assert proc.returncode == 0, _output(proc)
    assert "skipped" not in proc.stdout, \
        f"the registry test must run once the package is installed:\n{_output(proc)}"
