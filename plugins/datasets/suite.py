"""The ``suite`` reader: every scene folder under one folder, in one run.

A benchmark suite (``physgraph bench-data --suite full --out DIR`` writes ``DIR/full``
with ``suite.json``) or any folder of PhysGraph scene folders. ``physgraph run
dataset=suite dataset.path=DIR/full`` processes each scene into ``scenes/<name>/`` and
writes the pooled ``metrics.json`` (``docs/experiments.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import MISSING

from physgraph_core.errors import InputError
from physgraph_core.interfaces import DataSource, PluginConfig, SceneCollection

from .common import check_selection, resolve_root
from .scene_folder import SceneFolderConfig, SceneFolderSource


@dataclass
class SuiteConfig(PluginConfig):
    """A folder of scene folders; each scene is read as by the ``scene`` reader."""

    name: str = "suite"
    path: str = MISSING  # folder whose sub-folders hold scene.json
    scenes: list[str] = field(default_factory=list)  # only these (empty: all, sorted)
    stride: int = 1  # every scene: take every n-th frame
    max_frames: int = 0  # every scene: 0 = all (after stride)
    depth_trunc: float = 10.0


class SuiteSource(SceneCollection):
    """The scene folders under ``path`` (validated one by one when opened)."""

    def __init__(self, cfg: SuiteConfig) -> None:
        check_selection(cfg.stride, cfg.max_frames, cfg.depth_trunc, "dataset")
        self.cfg = cfg
        self.root = resolve_root(cfg.path, "dataset.path", "suite")
        found = sorted(p.name for p in self.root.iterdir() if (p / "scene.json").is_file())
        if not found:
            raise InputError("no scene folders (sub-folders with scene.json) here",
                             path=self.root, field="dataset.path")
        if cfg.scenes:
            missing = [s for s in cfg.scenes if s not in found]
            if missing:
                raise InputError(f"scenes not found: {missing} (found {found[:5]}...)",
                                 path=self.root, field="dataset.scenes")
            found = list(cfg.scenes)
        self._names = found

    def scene_names(self) -> list[str]:
        return list(self._names)

    def open(self, name: str) -> DataSource:
        if name not in self._names:
            raise InputError(f"not a scene of this suite: {name!r}", path=self.root)
        return SceneFolderSource(SceneFolderConfig(
            path=str(self.root / name), stride=self.cfg.stride,
            max_frames=self.cfg.max_frames, depth_trunc=self.cfg.depth_trunc))

    def scene_root(self, name: str) -> Path:
        return self.root / name


def register(registry) -> None:  # noqa: ANN001 - the registry of physgraph_core.registry
    registry.register(kind="dataset", name="suite", factory=SuiteSource, config=SuiteConfig,
                      description="every PhysGraph scene folder under one folder (a "
                                  "benchmark suite), processed scene by scene in one run")


__all__ = ["SuiteConfig", "SuiteSource", "register"]
