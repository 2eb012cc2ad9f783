"""Typed data exchanged between pipeline stages.

Stages pass these objects, never loose dicts, so a plugin author can see from the
signature what a stage receives and must return. Units: metres, kilograms, pascals,
radians; poses are camera-to-world 4x4 matrices with OpenCV camera axes
(x right, y down, z forward).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .text import clean_text

JointType = Literal["revolute", "prismatic"]
MotionType = Literal["revolute", "prismatic", "fixed"]


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of one camera (pixels)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def matrix(self) -> np.ndarray:
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]], dtype=np.float64
        )

    def cropped(self, x0: int, y0: int, x1: int, y1: int) -> "Intrinsics":
        """Intrinsics of the image window ``[y0:y1, x0:x1]``."""
        return Intrinsics(x1 - x0, y1 - y0, self.fx, self.fy, self.cx - x0, self.cy - y0)

    def scaled(self, factor: float) -> "Intrinsics":
        """Intrinsics of the same camera at another image resolution."""
        return Intrinsics(
            width=int(round(self.width * factor)),
            height=int(round(self.height * factor)),
            fx=self.fx * factor,
            fy=self.fy * factor,
            cx=(self.cx + 0.5) * factor - 0.5,
            cy=(self.cy + 0.5) * factor - 0.5,
        )


@dataclass
class Frame:
    """One RGB-D observation with its camera.

    ``depth`` is metric (float32, metres); 0 marks an invalid pixel. ``gt_instances`` and
    ``gt_parts`` are per-pixel ground-truth ids (0 = none) when the data carries them.
    """

    index: int
    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: Intrinsics
    pose: np.ndarray
    source: str = ""
    gt_instances: np.ndarray | None = None
    gt_parts: np.ndarray | None = None


@dataclass
class Detection:
    """One instance mask in one frame.

    ``track_id``: an identity a detector knows across frames (an oracle's ground-truth
    id, a tracker's track): association joins a detection to the object that already
    holds its track id, and never merges detections of different track ids.
    """

    mask: np.ndarray
    label: str
    score: float
    box: tuple[int, int, int, int]  # x0, y0, x1, y1 (inclusive-exclusive pixels)
    track_id: int | None = None

    def __post_init__(self) -> None:
        self.label = clean_text(self.label)  # every label source: text.py

    @property
    def area(self) -> int:
        return int(self.mask.sum())

    @staticmethod
    def box_of(mask: np.ndarray) -> tuple[int, int, int, int]:
        ys, xs = np.nonzero(mask)
        if len(xs) == 0:
            return (0, 0, 0, 0)
        return (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)


@dataclass
class Gaussians:
    """A set of 3D Gaussians in the world frame: the object-level map geometry."""

    means: np.ndarray  # (N, 3) float32
    covariances: np.ndarray  # (N, 3, 3) float32
    opacities: np.ndarray  # (N,) float32 in [0, 1]
    colors: np.ndarray  # (N, 3) float32 in [0, 1]
    features: np.ndarray  # (N, D) float32

    def __len__(self) -> int:
        return int(self.means.shape[0])

    def subset(self, keep: np.ndarray) -> "Gaussians":
        return Gaussians(
            self.means[keep],
            self.covariances[keep],
            self.opacities[keep],
            self.colors[keep],
            self.features[keep],
        )

    @staticmethod
    def concat(parts: list["Gaussians"]) -> "Gaussians":
        return Gaussians(
            np.concatenate([p.means for p in parts]),
            np.concatenate([p.covariances for p in parts]),
            np.concatenate([p.opacities for p in parts]),
            np.concatenate([p.colors for p in parts]),
            np.concatenate([p.features for p in parts]),
        )


@dataclass
class AABB:
    """Axis-aligned box in the world frame."""

    min: np.ndarray
    max: np.ndarray

    @staticmethod
    def of_points(points: np.ndarray) -> "AABB":
        if len(points) == 0:
            z = np.zeros(3)
            return AABB(z, z.copy())
        return AABB(points.min(axis=0).astype(np.float64), points.max(axis=0).astype(np.float64))

    @property
    def extent(self) -> np.ndarray:
        return np.maximum(self.max - self.min, 0.0)

    @property
    def center(self) -> np.ndarray:
        return (self.min + self.max) / 2.0

    @property
    def volume(self) -> float:
        return float(np.prod(self.extent))

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        return np.all((points >= self.min - margin) & (points <= self.max + margin), axis=1)

    def iou(self, other: "AABB") -> float:
        lo = np.maximum(self.min, other.min)
        hi = np.minimum(self.max, other.max)
        inter = float(np.prod(np.maximum(hi - lo, 0.0)))
        union = self.volume + other.volume - inter
        return inter / union if union > 0 else 0.0


@dataclass(frozen=True)
class Material:
    """Bulk material constants, with where the numbers come from."""

    name: str
    youngs_modulus_pa: float
    poisson_ratio: float
    density_kg_m3: float
    source: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", clean_text(self.name))


@dataclass
class Joint:
    """A one-degree-of-freedom joint between a part and its object's body."""

    type: JointType
    axis: np.ndarray  # unit vector, world frame
    origin: np.ndarray  # a point on the axis, world frame
    limits: tuple[float, float]  # radians (revolute) or metres (prismatic)
    state: float | None = None  # joint value in the observed configuration, when known


@dataclass
class PartNode:
    """A functional part of an object (body, door, drawer, handle, ...)."""

    id: str
    label: str
    joint: Joint | None
    material: Material
    material_candidates: list[tuple[Material, float]] = field(default_factory=list)
    points: np.ndarray | None = None  # (N, 3) world points observed on the part
    confidence: float = 1.0
    # the part's share of its object's mass (kg): by material and occupancy in the
    # pipeline, annotated or volume x density in ground truth; None: not estimated
    mass_kg: float | None = None

    def __post_init__(self) -> None:
        self.label = clean_text(self.label)


@dataclass
class PartEdge:
    """A functional relation between two parts of one object."""

    source: str
    target: str
    description: str

    def __post_init__(self) -> None:
        self.description = clean_text(self.description)


@dataclass
class ObjectNode:
    """An object of the scene with its part-level graph."""

    id: str
    label: str
    aabb: AABB
    mass_kg: float
    parts: list[PartNode] = field(default_factory=list)
    part_edges: list[PartEdge] = field(default_factory=list)
    mass_range_kg: tuple[float, float] | None = None
    feature: np.ndarray | None = None
    gaussians: Gaussians | None = None
    n_detections: int = 0
    keyframes: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.label = clean_text(self.label)


@dataclass
class ObjectEdge:
    """A spatial relation between two objects ("source relation target")."""

    source: str
    target: str
    relation: str
    confidence: float = 1.0

    def __post_init__(self) -> None:
        self.relation = clean_text(self.relation)


@dataclass
class SceneGraph:
    """The hierarchical, physics-aware scene graph: the pipeline's product."""

    objects: list[ObjectNode] = field(default_factory=list)
    edges: list[ObjectEdge] = field(default_factory=list)
    provenance: dict[str, object] = field(default_factory=dict)

    def object(self, object_id: str) -> ObjectNode:
        for obj in self.objects:
            if obj.id == object_id:
                return obj
        raise KeyError(object_id)


# --- what the reasoner sees and answers -------------------------------------------------


@dataclass
class PartView:
    """One part segment in one key frame, as shown to the reasoner.

    ``vertices_2d`` are the numbered hinge candidates (polygon vertices of the part mask,
    pixel x, y); ``vertices_3d`` are the same vertices lifted to the world frame (NaN where
    depth is missing). ``edge_directions`` are world-frame unit directions of the polygon
    edges: the candidates for sliding motion.
    """

    index: int
    mask: np.ndarray
    vertices_2d: np.ndarray  # (V, 2)
    vertices_3d: np.ndarray  # (V, 3)
    edge_directions: np.ndarray  # (E, 3)
    centroid: np.ndarray  # (3,) world
    normal: np.ndarray  # (3,) world, pointing towards the camera
    extent_2d: tuple[float, float]  # world width and height of the part in its plane (m)
    mean_color: np.ndarray  # (3,) in [0, 1]
    area_px: int
    points: np.ndarray | None = None  # (N, 3) world points of the part (every 2nd pixel)
    plane_share: float = 1.0  # share of its points on its main plane (an open drawer's
    #                            floor comes with its walls; a shelf board is flat)


@dataclass
class ReasoningView:
    """One key frame of one object with its parts: the visual prompt of the paper."""

    object_id: str
    detector_label: str
    frame: Frame
    object_mask: np.ndarray
    parts: list[PartView]
    object_aabb: AABB
    up: np.ndarray  # world up direction
    annotated_image: np.ndarray | None = None  # key frame with candidates drawn and numbered
    # the object's own axes (3, 3; columns: two level directions and up) and its size
    # along them (3,), from all its key frames; None where its faces give no axes (a
    # round object). An AABB of a turned object is larger than the object.
    object_axes: np.ndarray | None = None
    object_extent: np.ndarray | None = None


@dataclass
class PartAnswer:
    """The reasoner's answer for one part of one view."""

    part_index: int
    label: str
    motion: MotionType
    hinge: tuple[int, int] | None = None  # start, end vertex indices (right-hand rule)
    slide_edge: int | None = None  # index into edge_directions for sliding parts
    materials: list[tuple[Material, float]] = field(default_factory=list)
    # a revolute part with no hinge (knob, cap) turns about its supporting plane's normal:
    # the part's own normal ("normal": a knob on a panel) or the world up ("up": a cap);
    # "unseen": a hinged part whose hinge edge this view does not show (it votes for the
    # motion, but no joint is lifted from this view)
    spin_axis: Literal["normal", "up", "unseen"] = "normal"
    limits: tuple[float, float] | None = None  # joint range (rad or m); None: a default
    # how much this view's motion counts when key frames disagree (0-1]: a rule that
    # guessed (a door's hinge side from nothing but where it sits) says less than one
    # that saw its evidence (both panels of a sliding pair)
    confidence: float = 1.0


@dataclass
class ViewAnswer:
    """The reasoner's answer for one view: object category and its parts."""

    object_label: str
    parts: list[PartAnswer]
    provenance: dict[str, object] = field(default_factory=dict)
    # thickness of the object's walls or boards (m): furniture, appliances and containers
    # are shells, and their mass is surface area x thickness x density; None: solid (the
    # paper's occupied voxel volume x density)
    wall_thickness_m: float | None = None
    closed_shell: bool = False  # the walls enclose the object's box: unseen faces count too


@dataclass
class RelationQuery:
    """Two neighbouring objects (an MST edge) whose relation the reasoner names."""

    source: ObjectNode
    target: ObjectNode
    up: np.ndarray
