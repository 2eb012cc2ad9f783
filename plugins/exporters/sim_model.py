"""The simulation model shared by the ``mujoco`` and ``urdf`` exporters.

Both exporters describe the same articulated model, built here from a ``SceneGraph``:

* **Shapes** (``part_shape``): per part a watertight mesh by marching cubes on an occupancy
  field of the part's points (``marching_cubes_mesh``); the convex hull of the points when
  that field is degenerate (fewer than ``min_points`` points, points too sparse for the
  grid, or a surface that does not close); a box when the points span no volume. Which one
  was used is recorded (``PartShape.kind``) and written into each exported file.
* **Bodies** (``object_model``): the object's fixed parts belong to its root body (static,
  welded to the world); each articulated part is a child body whose frame sits at its joint
  origin; a part whose part edge points at an articulated part (``source`` = the part,
  ``target`` = the articulated one: a handle attached to a drawer, a knob on a door) rides
  on that part's body (nested joints for articulated sources).
* **Inertials** (``part_masses``, ``mesh_inertia``): each part's ``mass_kg`` from the graph
  (the pipeline's split by material and occupancy), or for a graph without part masses the
  object's ``mass_kg`` split by density x hull volume (articulated parts first, at least
  ``min_part_mass_kg``, fixed parts share the rest); each part's inertia is the mesh's
  (trimesh mass properties, uniform density) scaled to that mass, made positive definite
  and triangle-valid (``positive_inertia``).

Everything is in the world frame of the scene graph (no rotations): a body's frame is a
translation of the world frame, so an axis in the world is the same axis in every body.
"""

from __future__ import annotations

import hashlib
import itertools
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.types import Joint, Material, ObjectNode, PartNode

MIN_HALF_SIZE = 0.005  # m: boxes are at least 1 cm thick (simulators reject zero sizes)
MIN_HULL_VOLUME = 1e-7  # m^3 (0.1 cm^3): flatter shapes give unusable inertia
SHAPE_KINDS = ("marching_cubes", "convex_hull", "box")


@dataclass
class MeshSettings:
    """Marching-cubes knobs (the exporters' configs carry the same fields)."""

    resolution: int = 32  # voxels along the longest extent of a part
    min_points: int = 20  # fewer points: convex hull
    max_spacing: float = 0.25  # point spacing above this fraction of the extent: hull
    max_faces: int = 0  # decimate larger meshes (kept only if still watertight)
    min_part_mass_kg: float = 1e-3


@dataclass
class PartShape:
    """A part's collision/visual shape in the world frame, before it is placed."""

    kind: str  # one of SHAPE_KINDS
    mesh: object | None  # trimesh.Trimesh (world vertices) for meshes, None for a box
    box_center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    box_half: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def volume(self) -> float:
        if self.mesh is not None:
            return float(abs(self.mesh.volume))
        return float(np.prod(2 * self.box_half))


@dataclass
class PartModel:
    """One part (or a part-less object's box) with its body, mass and inertia."""

    name: str  # sanitized, unique in the scene: also the mesh file stem
    raw_id: str
    label: str
    part: PartNode | None
    shape: PartShape
    body: str  # name of the body it belongs to
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))  # world
    inertia: np.ndarray = field(default_factory=lambda: np.eye(3))  # world axes, about com

    @property
    def material(self) -> Material | None:
        return self.part.material if self.part is not None else None


@dataclass
class BodyModel:
    """A rigid body: the object's root or one articulated part."""

    name: str
    raw_id: str
    label: str
    parent: str | None  # None: the object's root (fixed to the world)
    frame: np.ndarray  # world position of the body frame (AABB centre / joint origin)
    joint: Joint | None


@dataclass
class ObjectModel:
    name: str
    obj: ObjectNode
    bodies: list[BodyModel]  # root first, parents before children
    parts: list[PartModel]

    def body(self, name: str) -> BodyModel:
        return next(b for b in self.bodies if b.name == name)

    def parts_of(self, body: str) -> list[PartModel]:
        return [p for p in self.parts if p.body == body]

    def body_inertial(self, body: str) -> tuple[float, np.ndarray, np.ndarray]:
        """Mass, world COM and inertia (world axes, about the COM) of a body's parts."""
        return combine_inertials([(p.mass, p.com, p.inertia) for p in self.parts_of(body)])


# --- names ------------------------------------------------------------------------------


class NameTable:
    """Names from ids: ``[A-Za-z0-9_]`` only (safe in XML and as file names), unique."""

    def __init__(self) -> None:
        self._used: set[str] = set()

    def make(self, prefix: str, raw_id: str) -> str:
        stem = re.sub(r"[^A-Za-z0-9_]+", "_", raw_id).strip("_")
        name = stem if stem.startswith(f"{prefix}_") else f"{prefix}_{stem}"
        if len(name) > 48:
            name = f"{name[:39]}_{hashlib.sha1(raw_id.encode()).hexdigest()[:8]}"
        unique = name
        for k in itertools.count(2):
            if unique not in self._used:
                break
            unique = f"{name}_{k}"
        self._used.add(unique)
        return unique


# --- shapes -----------------------------------------------------------------------------


def finite_points(points: np.ndarray | None) -> np.ndarray:
    if points is None:
        return np.zeros((0, 3))
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return pts[np.all(np.isfinite(pts), axis=1)]


def convex_hull(points: np.ndarray | None, min_volume: float = MIN_HULL_VOLUME):
    """A watertight hull of ``points``, or None when they span no usable volume."""
    import trimesh

    pts = np.unique(finite_points(points), axis=0)
    if len(pts) < 4:
        return None
    sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    if sv[0] <= 0 or sv[2] / sv[0] < 1e-6:  # collinear or coplanar
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            hull = trimesh.convex.convex_hull(pts)
    except Exception:  # qhull refuses near-degenerate input
        return None
    if not hull.is_watertight or not hull.volume > min_volume:
        return None
    return hull


def _spacing(pts: np.ndarray) -> float:
    """90th percentile nearest-neighbour distance (on at most 4000 points)."""
    from scipy.spatial import cKDTree

    if len(pts) > 4000:
        pts = pts[np.random.default_rng(0).choice(len(pts), 4000, replace=False)]
    d, _ = cKDTree(pts).query(pts, k=2)
    return float(np.percentile(d[:, 1], 90))


def _isosurface(field_: np.ndarray, h: float, origin: np.ndarray):
    """Marching cubes (Open3D) of ``field_ < 0`` on a grid with spacing ``h``.

    ``field_[i, j, k]`` is the value at ``origin + (i, j, k) * h``; it must be positive on
    the grid border, so every surface closes. Open3D's volume is cubic: the field is padded
    with +1 to ``n^3``.
    """
    import open3d as o3d
    import trimesh

    n = int(max(field_.shape))
    cube = np.ones((n, n, n), dtype=np.float64)
    cube[: field_.shape[0], : field_.shape[1], : field_.shape[2]] = field_
    vol = o3d.pipelines.integration.UniformTSDFVolume(
        length=n * h, resolution=n, sdf_trunc=4 * h,
        color_type=o3d.pipelines.integration.TSDFVolumeColorType.NoColor)
    vals = cube.ravel(order="C")
    vol.inject_volume_tsdf(o3d.utility.Vector2dVector(np.stack([vals, np.ones_like(vals)], 1)))
    mesh = vol.extract_triangle_mesh()
    verts = np.asarray(mesh.vertices)
    faces = np.asarray(mesh.triangles)
    if len(faces) == 0:
        return None
    # Open3D puts voxel i at (i + 0.5) * h
    return trimesh.Trimesh(verts + origin - 0.5 * h, faces, process=True)


def _decimate(mesh, max_faces: int):
    """Quadric decimation to ``max_faces``; the input when the result is not watertight."""
    import open3d as o3d
    import trimesh

    if max_faces <= 0 or len(mesh.faces) <= max_faces:
        return mesh
    o3 = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mesh.vertices),
                                   o3d.utility.Vector3iVector(mesh.faces))
    small = o3.simplify_quadric_decimation(int(max_faces))
    out = trimesh.Trimesh(np.asarray(small.vertices), np.asarray(small.triangles), process=True)
    if out.is_watertight and out.is_winding_consistent and out.volume > 0:
        return out
    return mesh


def marching_cubes_mesh(points: np.ndarray | None, settings: MeshSettings | None = None):
    """A watertight mesh of the solid the points sample, or None when the field is degenerate.

    The field: points are splatted into a grid of ``resolution`` voxels along the longest
    extent (voxel ``h``); voxels within ``r`` of a point are occupied (so neighbouring
    samples join into a sheet), enclosed cavities are filled (a closed scan becomes a
    solid; ``r = max(1.5 h, k * spacing)`` with the smallest ``k`` of 2, 3, 4.5 whose
    filled cavities add 10 % to the occupied voxels, else 2, where ``spacing`` is the 90th percentile point spacing), and the solid's signed distance is offset by
    ``sqrt(r^2 - spacing^2) - h/2`` (a morphological closing, less the dip of the union of
    balls between samples: the surface comes back to about half a voxel outside the points
    instead of ``r``; thin parts keep at least about a voxel of thickness). Marching cubes at 0 on a grid with a positive
    border gives closed surfaces; the mesh is kept only if trimesh finds it watertight.
    """
    from scipy import ndimage

    settings = settings or MeshSettings()
    pts = np.unique(finite_points(points), axis=0)
    if len(pts) < max(settings.min_points, 4):
        return None
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    extent = float((hi - lo).max())
    if extent <= 0:
        return None
    spacing = _spacing(pts)
    if spacing > settings.max_spacing * extent:
        return None
    h = max(extent / max(int(settings.resolution), 4), 1e-4)
    radii = [max(1.5 * h, k * spacing) for k in (2.0, 3.0, 4.5)]
    pad = int(np.ceil(radii[-1] / h)) + 2
    origin = lo - pad * h
    shape = np.ceil((hi - lo) / h).astype(int) + 2 * pad + 1
    idx = np.clip(np.round((pts - origin) / h).astype(int), 0, shape - 1)
    hits = np.zeros(shape, dtype=bool)
    hits[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    gap = ndimage.distance_transform_edt(~hits) * h
    r, solid = radii[0], None
    for radius in radii:  # the smallest radius that closes a cavity, else the first
        near = gap <= radius
        filled = ndimage.binary_fill_holes(near)
        if solid is None:
            r, solid = radius, filled
        if filled.sum() > 1.1 * near.sum():  # a real cavity, not a few stray voxels
            r, solid = radius, filled
            break
    assert solid is not None
    if not solid.any():
        return None
    # signed distance to the solid's boundary (voxel centres are h/2 off the boundary)
    sdf = (np.where(solid, 0.5 - ndimage.distance_transform_edt(solid),
                    ndimage.distance_transform_edt(~solid) - 0.5)) * h
    # erode back by r less the dip of a union of balls between samples ~2 spacings apart
    field_ = sdf + max(float(np.sqrt(max(r * r - spacing * spacing, 0.0))) - 0.5 * h, 0.0)
    field_[[0, -1], :, :] = field_[:, [0, -1], :] = field_[:, :, [0, -1]] = h  # closed border
    field_ = np.maximum(field_, -4 * h) / (4 * h)
    mesh = _isosurface(field_, h, origin)
    if mesh is None or not mesh.is_watertight or not mesh.volume > MIN_HULL_VOLUME:
        return None
    return _decimate(mesh, settings.max_faces)


def fallback_box(obj: ObjectNode, part: PartNode | None) -> tuple[np.ndarray, np.ndarray]:
    """Box (centre, half sizes) for a part without a usable mesh.

    A flat or tiny point set gives its own bounds padded to 1 cm (a planar door scan stays
    a thin door); with no points a fixed part fills the object's AABB and an articulated
    part becomes a cube of 1-5 cm at its joint origin (it must have some mass to move).
    """
    pts = finite_points(part.points if part is not None else None)
    if len(pts):
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return (lo + hi) / 2, np.maximum((hi - lo) / 2, MIN_HALF_SIZE)
    lo, hi = np.asarray(obj.aabb.min, float), np.asarray(obj.aabb.max, float)
    if part is None or part.joint is None:
        return (lo + hi) / 2, np.maximum(np.abs(hi - lo) / 2, MIN_HALF_SIZE)
    half = float(np.clip(0.05 * np.abs(hi - lo).max(), MIN_HALF_SIZE, 0.025))
    return np.asarray(part.joint.origin, float), np.full(3, half)


def part_shape(obj: ObjectNode, part: PartNode | None,
               settings: MeshSettings | None = None) -> PartShape:
    """Marching cubes, else the convex hull, else the fallback box (see the module doc)."""
    if part is not None:
        mesh = marching_cubes_mesh(part.points, settings)
        if mesh is not None:
            return PartShape("marching_cubes", mesh)
        hull = convex_hull(part.points)
        if hull is not None:
            return PartShape("convex_hull", hull)
    center, half = fallback_box(obj, part)
    return PartShape("box", None, center, half)


# --- inertia ----------------------------------------------------------------------------


def positive_inertia(inertia: np.ndarray, mass: float) -> np.ndarray:
    """A symmetric inertia with eigenvalues >= a floor and the triangle inequality.

    The floor is ``max(mass * (1 mm)^2, 1e-6 * largest, 1e-12)``; when the two smaller
    principal moments sum to less than the largest, both are raised to close the gap.
    """
    sym = (np.asarray(inertia, float) + np.asarray(inertia, float).T) / 2
    if not np.all(np.isfinite(sym)):
        sym = np.eye(3) * mass * 1e-4
    w, v = np.linalg.eigh(sym)
    floor = max(mass * 1e-6, 1e-6 * float(max(w.max(), 0.0)), 1e-12)
    w = np.maximum(w, floor)  # ascending
    gap = w[2] - w[0] - w[1]
    if gap > 0:
        w[0] += gap / 2 + floor
        w[1] += gap / 2 + floor
    return (v * w) @ v.T


def box_inertia(half: np.ndarray, mass: float) -> np.ndarray:
    a, b, c = (2 * np.asarray(half, float)) ** 2
    return mass / 12.0 * np.diag([b + c, a + c, a + b])


def shape_inertial(shape: PartShape, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """World COM and inertia (world axes, about the COM) of a uniform ``shape`` of ``mass``."""
    if shape.mesh is not None:
        mesh = shape.mesh
        volume = float(mesh.volume)
        if volume > 0:
            com = np.asarray(mesh.center_mass, float)
            inertia = np.asarray(mesh.moment_inertia, float) * (mass / volume)
            return com, positive_inertia(inertia, mass)
        lo, hi = mesh.bounds
        return (lo + hi) / 2, positive_inertia(box_inertia((hi - lo) / 2, mass), mass)
    return shape.box_center.copy(), positive_inertia(box_inertia(shape.box_half, mass), mass)


def combine_inertials(items: list[tuple[float, np.ndarray, np.ndarray]]
                      ) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass, COM and inertia about it (parallel axis theorem)."""
    mass = float(sum(m for m, _, _ in items))
    if mass <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com = sum(m * np.asarray(c, float) for m, c, _ in items) / mass
    total = np.zeros((3, 3))
    for m, c, inertia in items:
        d = np.asarray(c, float) - com
        total += inertia + m * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return mass, com, positive_inertia(total, mass)


def part_masses(obj: ObjectNode, parts: list[PartNode], shapes: list[PartShape],
                min_mass: float) -> list[float]:
    """The parts' masses: the graph's own (by material and occupancy) when every part has
    one, else ``mass_kg`` split by density x hull volume, articulated parts first, fixed
    ones the rest. Either way at least ``min_mass`` each."""
    if parts and all(p.mass_kg is not None and p.mass_kg > 0 for p in parts):
        return [max(float(p.mass_kg or 0.0), min_mass) for p in parts]
    weights = [max(p.material.density_kg_m3, 1e-6) * s.volume for p, s in zip(parts, shapes)]
    total = sum(weights) or 1.0
    masses = [0.0] * len(parts)
    moving = [i for i, p in enumerate(parts) if p.joint is not None]
    fixed = [i for i, p in enumerate(parts) if p.joint is None]
    for i in moving:
        masses[i] = max(obj.mass_kg * weights[i] / total, min_mass)
    rest = max(obj.mass_kg - sum(masses[i] for i in moving), 0.0)
    fixed_total = sum(weights[i] for i in fixed) or 1.0
    floored = [i for i in fixed if rest * weights[i] / fixed_total < min_mass]
    free = [i for i in fixed if i not in floored]
    for i in floored:
        masses[i] = min_mass
    rest = max(rest - min_mass * len(floored), 0.0)  # the others share what is left
    free_total = sum(weights[i] for i in free) or 1.0
    for i in free:
        masses[i] = max(rest * weights[i] / free_total, min_mass)
    return masses


# --- the body tree ----------------------------------------------------------------------


def _parents(obj: ObjectNode) -> dict[str, str | None]:
    """Articulated part id a part rides on (None: the object's root), from part edges.

    An edge reads "source <relation> target" ("handle attached to drawer", "knob mounted
    on door", "door hinged to body"): the source rides on the target when the target is
    articulated (and that makes no cycle); the first such edge wins.
    """
    moving = {p.id for p in obj.parts if p.joint is not None}
    parent: dict[str, str | None] = {p.id: None for p in obj.parts}
    for edge in obj.part_edges:
        child, other = edge.source, edge.target
        if child not in parent or other not in moving or child == other:
            continue
        if parent[child] is not None:
            continue
        seen, up = {child}, other  # no cycles
        while up is not None and up not in seen:
            seen.add(up)
            up = parent[up]
        if up is None:
            parent[child] = other
    return parent


def object_model(obj: ObjectNode, names: NameTable,
                 settings: MeshSettings | None = None) -> ObjectModel:
    """The bodies and parts of one object (see the module doc)."""
    settings = settings or MeshSettings()
    root_name = names.make("obj", obj.id)
    root = BodyModel(root_name, obj.id, obj.label, None,
                     (np.asarray(obj.aabb.min, float) + np.asarray(obj.aabb.max, float)) / 2,
                     None)
    model = ObjectModel(root_name, obj, [root], [])
    if not obj.parts:
        shape = part_shape(obj, None, settings)
        mass = max(obj.mass_kg, settings.min_part_mass_kg)
        com, inertia = shape_inertial(shape, mass)
        model.parts.append(PartModel(root_name, obj.id, obj.label, None, shape, root_name,
                                     mass, com, inertia))
        return model
    parent = _parents(obj)
    part_names = {p.id: names.make("part", p.id) for p in obj.parts}
    body_of: dict[str, str] = {}

    def body_for(pid: str | None) -> str:
        return root_name if pid is None else part_names[pid]

    pending = [p for p in obj.parts if p.joint is not None]
    while pending:  # parents before children
        ready = [p for p in pending if parent[p.id] is None or parent[p.id] in body_of]
        for p in ready:
            assert p.joint is not None
            model.bodies.append(BodyModel(part_names[p.id], p.id, p.label,
                                          body_for(parent[p.id]),
                                          np.asarray(p.joint.origin, float), p.joint))
            body_of[p.id] = part_names[p.id]
        pending = [p for p in pending if p.id not in body_of]
    shapes = [part_shape(obj, p, settings) for p in obj.parts]
    masses = part_masses(obj, obj.parts, shapes, settings.min_part_mass_kg)
    for p, shape, mass in zip(obj.parts, shapes, masses):
        com, inertia = shape_inertial(shape, mass)
        body = body_of.get(p.id) or body_for(parent[p.id])
        model.parts.append(PartModel(part_names[p.id], p.id, p.label, p, shape, body,
                                     mass, com, inertia))
    return model


def shape_counts(models: list[ObjectModel]) -> dict[str, int]:
    counts = dict.fromkeys(SHAPE_KINDS, 0)
    for m in models:
        for p in m.parts:
            counts[p.shape.kind] += 1
    return counts


def safe_folder(name: str, exporter: str) -> str:
    """The exporter's output folder: a bare name, never a path out of the run directory."""
    if not name or name in (".", "..") or Path(name).name != name or "\\" in name:
        raise ConfigError(f"exporter.{exporter}.folder must be a bare folder name, got {name!r}")
    return name


def fmt_numbers(values: object) -> str:
    """Numbers as XML attribute text; repr keeps full float precision."""
    flat = np.asarray(values, dtype=np.float64).reshape(-1)
    return " ".join(repr(float(v) + 0.0) for v in flat)  # + 0.0 turns -0.0 into 0.0
