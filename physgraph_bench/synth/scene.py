"""The seeded demo scene: a room corner with a cabinet, a table, a mug and a box.

Layout (world frame, z up, metres): the back wall's inner face is the plane y = 1.2 and
faces -y; the cabinet stands against it with its front (drawer on top, door below) facing
-y; the table stands in front-right of it; the camera sweeps an arc on the -y side looking
at the furniture, so the cabinet front is seen in every frame. Floor and walls are
structure (instance id 0), not objects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from physgraph_core.types import (
    AABB,
    Intrinsics,
    Joint,
    Material,
    ObjectEdge,
    ObjectNode,
    PartEdge,
    PartNode,
    SceneGraph,
)
from .assets import RGB, AssetSpec, box
from .camera import CameraPath, Trajectory
from .furniture import make_box, make_cabinet, make_mug, make_table
from .materials import load_materials

if TYPE_CHECKING:
    from .appearance import Appearance
    from .sensor import SensorModel

BACK_WALL_Y = 1.2
FLOOR_COLOR: RGB = (0.55, 0.53, 0.50)
WALL_COLOR: RGB = (0.86, 0.85, 0.80)


def default_intrinsics(width: int = 640, height: int = 480) -> Intrinsics:
    """Kinect-like pinhole camera: fx = fy = 525 at 640 px wide, scaled with width."""
    f = 525.0 * width / 640.0
    return Intrinsics(width=width, height=height, fx=f, fy=f, cx=width / 2 - 0.5,
                      cy=height / 2 - 0.5)


@dataclass(eq=False)
class PlacedObject:
    """An asset placed in the world; ``part_ids[k]`` is the id of ``asset.parts[k]``.

    ``states`` holds joint values by part index (missing: 0 = closed); meshes, the AABB and
    ground-truth joints are all taken in that configuration.
    """

    id: int
    asset: AssetSpec
    transform: np.ndarray  # asset -> world, 4x4
    states: dict[int, float] = field(default_factory=dict)

    @property
    def label(self) -> str:
        return self.asset.label

    @property
    def part_ids(self) -> list[int]:
        return [100 * self.id + k + 1 for k in range(len(self.asset.parts))]

    def part_transforms(self) -> list[np.ndarray]:
        """Asset-to-world transform of every part in the posed configuration."""
        return [self.transform @ m for m in self.asset.part_motions(self.states)]

    def world_meshes(self) -> list[tuple[trimesh.Trimesh, RGB, int]]:
        """(world mesh, colour, part id) for every mesh of every part (posed)."""
        out = []
        for part, pid, tf in zip(self.asset.parts, self.part_ids, self.part_transforms()):
            for mesh, color in zip(part.meshes, part.colors):
                out.append((mesh.copy().apply_transform(tf), color, pid))
        return out

    def world_joint(self, k: int) -> Joint:
        """Part ``k``'s joint in the world frame, with its state, parents posed."""
        j = self.asset.joint_in_pose(k, self.states).transformed(self.transform)
        return Joint(j.type, j.axis, j.origin, j.limits, state=float(self.states.get(k, 0.0)))

    def aabb(self) -> AABB:
        pts = np.concatenate([m.vertices for m, _, _ in self.world_meshes()])
        return AABB.of_points(pts)


@dataclass(frozen=True)
class StructureMesh:
    """A room surface (floor or wall): rendered with instance and part id 0."""

    label: str
    mesh: trimesh.Trimesh
    color: RGB


@dataclass(frozen=True)
class Lighting:
    """Flat-shading light: a key light direction (towards the light) and three weights."""

    direction: tuple[float, float, float] = (0.35, -0.55, 0.76)
    ambient: float = 0.35
    key: float = 0.50
    headlight: float = 0.20


@dataclass(eq=False)
class SceneGeometry:
    """Everything static in the scene; shared by specs that differ only in the camera, so
    the renderer's ray-casting cache (keyed on this object) is reused.

    ``appearance`` (textures per mesh, coloured lights, specularity) is set only by the
    randomiser; None renders the flat-shaded look of the fixed suites."""

    objects: list[PlacedObject]
    structure: list[StructureMesh]
    relations: list[tuple[int, int, str]]  # (source id, target id, relation)
    materials: dict[str, Material]
    lighting: Lighting = field(default_factory=lambda: Lighting())
    appearance: "Appearance | None" = None


@dataclass(eq=False)
class SceneSpec:
    """A renderable scene with its camera trajectory and ground truth."""

    seed: int
    geometry: SceneGeometry
    camera: Trajectory
    intrinsics: Intrinsics
    n_frames: int
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    renderer: str = "open3d"  # "open3d" (ray caster) or "mujoco" (OpenGL, textured)
    sensor: "SensorModel | None" = None  # depth-sensor model applied to written depth
    _poses: list[np.ndarray] = field(default_factory=list, repr=False)

    @property
    def objects(self) -> list[PlacedObject]:
        return self.geometry.objects

    @property
    def poses(self) -> list[np.ndarray]:
        """Camera-to-world poses (OpenCV axes), one per frame."""
        if len(self._poses) != self.n_frames:
            self._poses = self.camera.poses(self.n_frames)
        return self._poses

    def with_camera(self, n_frames: int | None = None, width: int | None = None,
                    height: int | None = None) -> "SceneSpec":
        """The same scene with another frame count or resolution (geometry shared)."""
        w = width or self.intrinsics.width
        h = height or self.intrinsics.height
        intr = self.intrinsics if (w, h) == (self.intrinsics.width, self.intrinsics.height) \
            else default_intrinsics(w, h)
        return replace(self, intrinsics=intr, n_frames=n_frames or self.n_frames, _poses=[])

    def object(self, object_id: int) -> PlacedObject:
        for obj in self.objects:
            if obj.id == object_id:
                return obj
        raise KeyError(object_id)

    def ground_truth(self) -> SceneGraph:
        """The ground-truth scene graph: posed AABBs, world joints with their state, object
        and part masses (annotated or volume x density), materials, relations and part edges. Parts with
        no mesh (kinematic helpers of URDF chains) are not listed."""
        mats = self.geometry.materials
        objects = []
        for obj in self.objects:
            parts = []
            for k, (part, pid) in enumerate(zip(obj.asset.parts, obj.part_ids)):
                if not part.meshes:
                    continue
                joint = obj.world_joint(k) if part.joint is not None else None
                parts.append(PartNode(id=str(pid), label=part.label, joint=joint,
                                      material=mats[part.material],
                                      mass_kg=part.mass(mats)))
            part_edges = [PartEdge(str(s), str(t), d) for s, t, d in functional_edges(obj)]
            objects.append(ObjectNode(id=str(obj.id), label=obj.label, aabb=obj.aabb(),
                                      mass_kg=obj.asset.mass(mats), parts=parts,
                                      part_edges=part_edges))
        edges = [ObjectEdge(str(s), str(t), rel) for s, t, rel in self.geometry.relations]
        sources = {str(o.id): o.asset.source for o in self.objects}
        return SceneGraph(objects=objects, edges=edges,
                          provenance={"generator": "physgraph_bench.synth", "seed": self.seed,
                                      "asset_sources": sources})


CONTROL_LABELS = ("handle", "knob", "button", "switch")


def functional_edges(obj: PlacedObject) -> list[tuple[int, int, str]]:
    """(source part id, target part id, description) of the functional part edges: a
    handle opens the moving part it rides on; a knob or button controls its object (its
    body, part 0) unless it rides on a moving part, which it then opens."""
    out = []
    parts, ids = obj.asset.parts, obj.part_ids
    for k, part in enumerate(parts):
        if part.label not in CONTROL_LABELS or not part.meshes:
            continue
        target = part.attached_to if part.attached_to is not None else 0
        if target == k:
            continue
        verb = "opens" if parts[target].joint is not None else (
            "controls" if part.label != "handle" else "attached to")
        out.append((ids[k], ids[target], verb))
    return out


def _pose_z(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    """Rigid transform: rotation ``yaw`` (rad) about z, then translation."""
    t = trimesh.transformations.rotation_matrix(yaw, (0.0, 0.0, 1.0))
    t[:3, 3] = (x, y, z)
    return t


def _room() -> list[StructureMesh]:
    """Floor plus back, left and right walls as large thin boxes."""
    wh, th = 2.6, 0.1
    x0, x1, y0, y1 = -3.4, 3.4, -4.0, BACK_WALL_Y
    return [
        StructureMesh("floor", box((x0, y0, -0.02), (x1, y1, 0.0)), FLOOR_COLOR),
        StructureMesh("wall", box((x0, y1, 0.0), (x1, y1 + th, wh)), WALL_COLOR),
        StructureMesh("wall", box((x0 - th, y0, 0.0), (x0, y1, wh)), WALL_COLOR),
        StructureMesh("wall", box((x1, y0, 0.0), (x1 + th, y1, wh)), WALL_COLOR),
    ]


def build_demo_scene(seed: int = 0, n_frames: int = 30, width: int = 640, height: int = 480,
                     with_box: bool = True) -> SceneSpec:
    """The demo scene for a seed: small seeded jitter of placements and colours.

    Object ids: 1 cabinet, 2 table, 3 mug, 4 box (if ``with_box``); part ids 100*id + k.
    """
    rng = np.random.default_rng(seed)
    cabinet = make_cabinet(rng)
    cab_depth = float(cabinet.bounds()[1, 1] * 2)  # body depth (fronts stick out at -y)
    cab_x = -0.65 + rng.uniform(-0.05, 0.05)
    objects = [PlacedObject(1, cabinet, _pose_z(cab_x, BACK_WALL_Y - cab_depth / 2 - 0.01, 0.0,
                                                0.0))]
    table = make_table(rng)
    table_h = float(table.bounds()[1, 2])
    t_tf = _pose_z(0.9 + rng.uniform(-0.05, 0.05), 0.3 + rng.uniform(-0.05, 0.05), 0.0,
                   math.radians(rng.uniform(-6.0, 6.0)))
    objects.append(PlacedObject(2, table, t_tf))
    mug_local = np.array([0.22 + rng.uniform(-0.04, 0.04), -0.08 + rng.uniform(-0.04, 0.04),
                          table_h, 1.0])
    objects.append(PlacedObject(3, make_mug(rng), _pose_z(*(t_tf @ mug_local)[:3], 0.0)))
    relations = [(3, 2, "on")]
    if with_box:
        box_local = np.array([-0.2 + rng.uniform(-0.04, 0.04), 0.06 + rng.uniform(-0.03, 0.03),
                              table_h, 1.0])
        yaw = math.radians(rng.uniform(-20.0, 20.0))
        objects.append(PlacedObject(4, make_box(rng), _pose_z(*(t_tf @ box_local)[:3], yaw)))
        relations.append((4, 2, "on"))
    geometry = SceneGeometry(objects, _room(), relations, load_materials())
    start = -60.0 + rng.uniform(-4.0, 4.0)
    camera = CameraPath(target=(0.1, 0.5, 0.45), angle_start_deg=start,
                        angle_end_deg=start + 90.0)
    return SceneSpec(seed=seed, geometry=geometry, camera=camera,
                     intrinsics=default_intrinsics(width, height), n_frames=n_frames)
