"""The interfaces a backend implements: one abstract class per pipeline stage.

A plugin subclasses one of these, declares a config dataclass deriving from
``PluginConfig`` and registers a factory (see ``physgraph_core.registry``). The core calls
only the methods below, so any backend honouring them can be swapped in from the command
line.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .types import (
    AABB,
    Detection,
    Frame,
    Gaussians,
    Intrinsics,
    ReasoningView,
    RelationQuery,
    SceneGraph,
    ViewAnswer,
)

if TYPE_CHECKING:  # the query types import the graph types; annotations only
    from .queries import QueryAnswer, SceneIndex


@dataclass
class PluginConfig:
    """Base of every plugin's config dataclass; ``name`` selects the plugin's factory."""

    name: str = ""

    def model_files(self) -> dict[str, str]:
        """The model files this config needs, by field name ('' = not set): what
        ``physgraph plugins`` checks for readiness. Weight-backed backends override it."""
        return {}


class DataSource(ABC):
    """A sequence of posed RGB-D frames, optionally with ground truth."""

    @property
    @abstractmethod
    def intrinsics(self) -> Intrinsics: ...

    @abstractmethod
    def __len__(self) -> int: ...

    @abstractmethod
    def frame(self, index: int) -> Frame:
        """Load frame ``index``; raise ``InputError`` naming the file on bad data."""

    def __iter__(self) -> Iterator[Frame]:
        for i in range(len(self)):
            yield self.frame(i)

    def camera_poses(self) -> np.ndarray:
        """(N, 4, 4) camera-to-world poses of the frames in order (the viewer's camera
        path); readers with a pose file answer without decoding any image."""
        if len(self) == 0:
            return np.zeros((0, 4, 4))
        return np.stack([np.asarray(self.frame(i).pose, np.float64) for i in range(len(self))])

    def ground_truth(self) -> SceneGraph | None:
        """The scene's ground-truth graph, where the data carries one."""
        return None


class SceneCollection(ABC):
    """Many scenes in one run (a benchmark suite, a dataset split). A dataset plugin may
    build one of these instead of a ``DataSource``; ``physgraph run`` then processes each
    scene into ``scenes/<name>/`` and pools the metrics (``docs/experiments.md``)."""

    root: Path | None = None  # the folder the scenes are in (provenance)

    @abstractmethod
    def scene_names(self) -> list[str]:
        """The scenes, in processing order (names are folder-safe)."""

    @abstractmethod
    def open(self, name: str) -> DataSource:
        """One scene's frames; raise ``InputError`` naming the file on bad data."""


class Detector(ABC):
    """Finds object instances in one frame."""

    needs_ground_truth: bool = False  # an oracle: the reader must decode gt id images

    @abstractmethod
    def detect(self, frame: Frame) -> list[Detection]: ...


class Embedder(ABC):
    """Describes each detection by one L2-normalised feature vector."""

    @property
    @abstractmethod
    def dim(self) -> int: ...

    @abstractmethod
    def embed(self, frame: Frame, detections: list[Detection]) -> np.ndarray:
        """Return an (N, dim) float32 array, one unit row per detection."""


@dataclass
class Render:
    """What a map backend renders from one camera: alpha-composited front to back."""

    depth: np.ndarray  # (H, W) metres, 0 where nothing
    color: np.ndarray  # (H, W, 3) in [0, 1]
    feature: np.ndarray  # (H, W, D)
    alpha: np.ndarray  # (H, W) accumulated opacity


class MapBackend(ABC):
    """Builds and maintains per-object 3D Gaussians."""

    @abstractmethod
    def lift(self, frame: Frame, detection: Detection, feature: np.ndarray) -> Gaussians:
        """Gaussians for one detection, from its masked depth, in the world frame."""

    @abstractmethod
    def merge(self, existing: Gaussians, new: Gaussians) -> Gaussians:
        """The union of two observations of one object (and any compaction)."""

    @abstractmethod
    def render(self, gaussians: Gaussians, intrinsics: Intrinsics, pose: np.ndarray) -> Render: ...

    def aabb(self, gaussians: Gaussians, min_opacity: float = 0.1) -> AABB:
        """The paper's object box: AABB of the Gaussians with opacity >= ``min_opacity``."""
        keep = gaussians.opacities >= min_opacity
        return AABB.of_points(gaussians.means[keep])


class PartSegmenter(ABC):
    """Splits one object's mask in one key frame into part masks."""

    needs_ground_truth: bool = False  # an oracle: the reader must decode gt id images

    @abstractmethod
    def segment(self, frame: Frame, object_mask: np.ndarray) -> list[np.ndarray]:
        """Return boolean part masks, disjoint, each inside ``object_mask``."""


class Reasoner(ABC):
    """Names objects and parts, their motion, materials and object relations."""

    @abstractmethod
    def reason(self, view: ReasoningView) -> ViewAnswer:
        """Answer for one key frame of one object (the paper's visual prompt)."""

    @abstractmethod
    def relate(self, query: RelationQuery) -> tuple[str, float]:
        """The relation ``source -> target`` ("on", "in", ...) and its confidence."""

    def set_run_dir(self, run_dir: Path) -> Path | None:
        """Where the run's outputs go: a model-backed reasoner writes its per-call usage
        log there and returns the file; the offline ones write nothing (None)."""
        return None

    def usage(self) -> dict[str, Any] | None:
        """A model-backed reasoner's token and cost totals so far; None for offline ones."""
        return None


class QueryReasoner(ABC):
    """Answers a task phrase ("open the top drawer") over an indexed scene graph
    (``physgraph query``, the benchmark's affordance figure)."""

    name: str = "query_reasoner"  # recorded with each answer and score

    @abstractmethod
    def answer(self, index: SceneIndex, query: str, top_k: int = 3) -> QueryAnswer:
        """Ranked candidates (at most ``top_k``), interaction point, joint and warnings;
        ``queries.NoMatchError`` when nothing in the graph matches."""


class Exporter(ABC):
    """Writes the scene graph in one format into the run directory."""

    @abstractmethod
    def export(self, graph: SceneGraph, out_dir: Path) -> list[Path]:
        """Write files under ``out_dir`` (never outside it); return their paths."""
