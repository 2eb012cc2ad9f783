"""Shared fixtures: a small rendered demo scene, made once per test session."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# Fixture modules, one per backend family, so their tiny test models are shared by the
# family's tests and the conformance test (fixtures named ``conformance_<kind>_<name>``).
pytest_plugins = ["fixtures_onnx", "fixtures_embedders", "fixtures_detectors", "fixtures_maps",
                  "fixtures_part_segmenters", "fixtures_litellm", "fixtures_learned"]
os.environ.setdefault("PHYSGRAPH_DATA", str(REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def small_scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 6-frame 320x240 demo scene folder with ground truth."""
    from physgraph_bench.synth import build_demo_scene, write_scene

    out = tmp_path_factory.mktemp("scenes") / "small"
    write_scene(build_demo_scene(seed=0, n_frames=6, width=320, height=240), out, progress=False)
    return out
