"""Installing like a package: optional imports, readiness, light registry, base-install fallbacks."""

from __future__ import annotations

import json
import logging
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from physgraph_core.interfaces import Detector, PluginConfig
from physgraph_core.optional import MissingDependency, install_hint, missing, require
from physgraph_core.registry import PluginSpec, load_registry, readiness

# --- one helper for optional imports ---------------------------------------------------------


def test_require_names_the_user_and_the_extra() -> None:
    with pytest.raises(MissingDependency) as err:
        require("no_such_module_physgraph_xyz", "embedder 'mine'", extra="clip")
    msg = str(err.value)
    assert "embedder 'mine' needs no_such_module_physgraph_xyz" in msg
    assert "pip install 'physgraph[clip]'" in msg and "\n" not in msg
    assert install_hint(["open_clip"]) == "pip install 'physgraph[clip]'"
    assert install_hint(["something_else"]) == "pip install something_else"


def test_require_tells_a_broken_install_from_a_missing_one(tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "pg_broken_pkg.py").write_text("import pg_absent_dependency_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(MissingDependency, match="installed but does not import"):
        require("pg_broken_pkg", "detector 'x'")
    assert require("json", "anyone") is json


def test_missing_finds_modules_without_importing_them(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "pg_heavy_probe.py").write_text("raise SystemExit('imported')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert missing(["pg_heavy_probe", "no_such_module_physgraph_xyz"]) == [
        "no_such_module_physgraph_xyz"]
    assert "pg_heavy_probe" not in sys.modules


# --- readiness and the registry's check -------------------------------------------------------


@dataclass
class _WeightsConfig(PluginConfig):
    name: str = "weighty"
    weights: str = ""

    def model_files(self) -> dict[str, str]:
        return {"weights": self.weights}


class _Never(Detector):
    def __init__(self, cfg: _WeightsConfig) -> None:  # pragma: no cover - must not be built
        raise AssertionError("built although its package is missing")

    def detect(self, frame):  # type: ignore[no-untyped-def]
        return []


def test_readiness_names_missing_packages_and_model_files(tmp_path: Path) -> None:
    spec = PluginSpec("detector", "weighty", _Never, _WeightsConfig, "d",
                      requires=("no_such_module_physgraph_xyz", "json"))
    assert readiness(spec) == ("needs: no_such_module_physgraph_xyz, "
                               "detector.weights=PATH")

    @dataclass
    class Present(_WeightsConfig):
        weights: str = str(tmp_path / "w.onnx")

    (tmp_path / "w.onnx").write_bytes(b"x")
    assert readiness(PluginSpec("detector", "weighty", _Never, Present, "d")) == "ready"
    (tmp_path / "w.onnx").unlink()
    assert "is missing" in readiness(PluginSpec("detector", "weighty", _Never, Present, "d"))


def test_a_backend_without_its_package_fails_in_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "litellm", None)  # import litellm -> ImportError
    with pytest.raises(MissingDependency) as err:
        load_registry().create("reasoner", {"name": "litellm"})
    assert str(err.value) == ("reasoner 'litellm' needs litellm, which is not installed: "
                              "pip install 'physgraph[vlm]'")


def test_first_party_readiness() -> None:
    reg = load_registry()
    for kind, name in [("detector", "geometric"), ("embedder", "color_hist"),
                       ("map", "gaussian"), ("reasoner", "rules"), ("exporter", "mujoco")]:
        assert readiness(reg.spec(kind, name)) == "ready"
    assert "detector.model_path=PATH" in readiness(reg.spec("detector", "yolo_world"))
    assert "embedder.model_path=PATH" in readiness(reg.spec("embedder", "dino"))
    learned = readiness(reg.spec("detector", "learned"))  # the shipped model is package data
    assert learned == ("ready" if not missing(["onnxruntime"]) else "needs: onnxruntime")


def test_plugins_command_shows_a_readiness_column() -> None:
    res = subprocess.run([str(Path(sys.executable).parent / "physgraph"), "plugins"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "readiness" in res.stdout
    rows = [line for line in res.stdout.splitlines() if "│ onnx " in line]
    assert rows and all("needs:" in r for r in rows), rows


def test_building_the_registry_imports_no_heavy_package() -> None:
    code = ("import sys; from physgraph_core.registry import load_registry; load_registry(); "
            "print(sorted(m for m in ('open3d', 'torch', 'onnxruntime', 'sentence_transformers', "
            "'transformers', 'mujoco', 'trimesh') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


# --- the base install's text matching ---------------------------------------------------------


def test_queries_fall_back_to_lexical_matching_saying_so_once(
        monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    from physgraph_plugins.embedders import text

    monkeypatch.setattr(text, "_DEFAULT", None)
    monkeypatch.setattr(text, "missing", lambda modules: ["sentence_transformers"])
    with caplog.at_level(logging.WARNING):
        first = text.default_text_embedder()
        second = text.default_text_embedder()
    assert isinstance(first, text.LexicalTextEmbedder) and first is second
    warnings = [r for r in caplog.records if "word and character overlap" in r.getMessage()]
    assert len(warnings) == 1 and "physgraph[text]" in warnings[0].getMessage()


def test_lexical_text_embedder_ranks_by_shared_words_and_spellings() -> None:
    from physgraph_plugins.embedders.text import LexicalTextEmbedder

    e = LexicalTextEmbedder()
    cands = ["door of the cabinet", "left door of the cupboard", "drawer of the table", "mug"]
    sims = e.similarities(["open the cupboard door", "the mugs", "drawers"], cands)
    assert sims.argmax(axis=1).tolist() == [1, 3, 2]
    assert e.similarity("drawer", "drawer") == 1.0
    assert e.embed_texts(["the of"]).shape == (1, e.dim)  # stop words only: a zero row


# --- progress ----------------------------------------------------------------------------------


def test_nested_progress_shares_one_live_bar_and_removes_finished_lines() -> None:
    from physgraph_core import progress

    with progress.progress_task("outer", 2) as outer:
        bar = progress._LIVE[-1]
        with progress.progress_task("inner", 3) as inner:
            assert progress._LIVE == [bar] and len(bar.tasks) == 2  # one display, two lines
            inner.advance(3)
        assert [t.description for t in bar.tasks] == ["outer"]  # the nested line is gone
        outer.advance()
        outer.describe("outer: half")
        assert bar.tasks[0].completed == 1 and bar.tasks[0].description == "outer: half"
    assert progress._LIVE == []
    with progress.progress_task("off", 5, enabled=False) as off:
        off.advance()  # a no-op, and no live display
        assert progress._LIVE == []


@pytest.mark.slow
def test_a_run_shows_progress_for_export_and_scoring(small_scene: Path, tmp_path: Path) -> None:
    res = subprocess.run([str(Path(sys.executable).parent / "physgraph"), "run",
                          f"dataset.path={small_scene}", f"hydra.run.dir={tmp_path / 'r'}",
                          "exporter=[json,urdf]"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    bars = {line.split(" ━")[0] for line in res.stdout.splitlines() if "━" in line}
    assert {"perception", "physical reasoning", "export", "scoring"} <= bars, bars
