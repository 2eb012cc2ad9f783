"""The ``mujoco`` exporter: a self-contained MJCF folder a simulator loads as is.

Layout: ``<out_dir>/mujoco/scene.xml`` and ``<out_dir>/mujoco/meshes/*.stl`` (paths in the
XML are relative, so the folder can be moved). The folder is built in a temporary sibling
and renamed into place, and is loaded once by MuJoCo before that, so a broken scene is
never left behind.

Model, in the world frame of the input poses (no rotation anywhere, so MuJoCo's world axes
are the scene graph's):

* one static body per object (``obj_<id>``) at its AABB centre; no freejoint, the scene
  is a fixed environment; a floor plane under the lowest box and one light;
* parts without a joint are fixed geoms of that body; each articulated part is a child
  body (``part_<id>``) whose frame sits at the joint origin (so the joint ``pos`` is 0 in
  the child's frame), with a ``hinge`` (revolute) or ``slide`` (prismatic) joint named like
  the body, ``axis`` = the joint axis, ``range`` = its limits (radians / metres),
  ``limited="true"``, and some damping and armature for stability;
* geometry: the convex hull of the part's points (a watertight STL) when they span a
  volume; otherwise a box: the bounds of its points padded to 1 cm (flat scans), or with no
  points the object's AABB (fixed part) or a small cube at the joint origin (articulated);
* masses: the object's ``mass_kg`` split by geometry volume, articulated parts first (at
  least ``min_part_mass_kg`` each), fixed parts share the rest; set as ``mass`` on each
  geom so MuJoCo computes the inertia from the shape;
* contacts: material stiffness maps to ``solref``/``solimp``/``friction`` (see
  ``contact_params``); parts of one object never collide with each other (the reconstruction
  lets them overlap);
* names come from sanitized ids only; labels and raw ids are kept as ``<custom><text>``
  entries (``label:<name>``, ``id:<name>``), escaped by ElementTree.

World up is ``config.up`` if set, else the graph's ``provenance["up"]`` if it is three
numbers, else +z; gravity points down it.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import re
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional

import numpy as np

from physgraph_core import atomic
from physgraph_core.errors import ConfigError
from physgraph_core.interfaces import Exporter, PluginConfig
from physgraph_core.types import Material, ObjectNode, PartNode, SceneGraph

SCENE_FILE = "scene.xml"
MESH_DIR = "meshes"
_MIN_HALF_SIZE = 0.005  # m: MuJoCo rejects zero-size boxes; pads flat scans to 1 cm
_MIN_HULL_VOLUME = 1e-7  # m^3 (0.1 cm^3): flatter hulls give unusable inertia
_FIXED_RGBA = "0.7 0.7 0.7 1"
_PART_RGBA = ("0.85 0.45 0.2 1", "0.25 0.55 0.85 1", "0.35 0.7 0.35 1", "0.75 0.35 0.75 1")


@dataclass
class MujocoExporterConfig(PluginConfig):
    """Knobs of the MJCF export; defaults give a stable scene at MuJoCo's default step."""

    folder: str = "mujoco"
    timestep: float = 0.002
    joint_damping: float = 0.5  # N*m*s/rad (hinge) or N*s/m (slide)
    joint_armature: float = 0.01  # kg*m^2 or kg: added inertia, keeps light parts stable
    min_part_mass_kg: float = 1e-3
    floor: bool = True
    up: Optional[List[float]] = None  # world up; None: provenance["up"] or +z
    check_load: bool = True  # load the scene with MuJoCo before publishing the folder


@dataclass
class PartGeometry:
    """Where one part's collision shape is, in the world frame, before it is placed."""

    mesh: object | None  # trimesh.Trimesh (world vertices) or None for a box
    box_center: np.ndarray
    box_half: np.ndarray
    volume: float


# --- names ------------------------------------------------------------------------------


class NameTable:
    """MuJoCo names from ids: ``[A-Za-z0-9_]`` only (also safe as file names), unique."""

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


def _safe_folder(name: str) -> str:
    if not name or name in (".", "..") or Path(name).name != name or "\\" in name:
        raise ConfigError(f"exporter.mujoco.folder must be a bare folder name, got {name!r}")
    return name


def _fmt(values: object) -> str:
    """Numbers as MJCF attribute text; repr keeps full float precision."""
    flat = np.asarray(values, dtype=np.float64).reshape(-1)
    return " ".join(repr(float(v) + 0.0) for v in flat)  # + 0.0 turns -0.0 into 0.0


# --- geometry ---------------------------------------------------------------------------


def _finite_points(points: np.ndarray | None) -> np.ndarray:
    if points is None:
        return np.zeros((0, 3))
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return pts[np.all(np.isfinite(pts), axis=1)]


def convex_hull(points: np.ndarray | None, min_volume: float = _MIN_HULL_VOLUME):
    """A watertight hull of ``points``, or None when they span no usable volume."""
    import trimesh

    pts = np.unique(_finite_points(points), axis=0)
    if len(pts) < 4:
        return None
    centered = pts - pts.mean(axis=0)
    sv = np.linalg.svd(centered, compute_uv=False)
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


def _fallback_box(obj: ObjectNode, part: PartNode | None) -> tuple[np.ndarray, np.ndarray]:
    """Box (centre, half sizes) for a part without a usable hull.

    A flat or tiny point set gives its own bounds padded to 1 cm (a planar door scan stays
    a thin door); with no points a fixed part fills the object's AABB and an articulated
    part becomes a cube of 1-5 cm at its joint origin (it must have some mass to move).
    """
    pts = _finite_points(part.points if part is not None else None)
    if len(pts):
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return (lo + hi) / 2, np.maximum((hi - lo) / 2, _MIN_HALF_SIZE)
    lo, hi = np.asarray(obj.aabb.min, float), np.asarray(obj.aabb.max, float)
    if part is None or part.joint is None:
        return (lo + hi) / 2, np.maximum(np.abs(hi - lo) / 2, _MIN_HALF_SIZE)
    half = float(np.clip(0.05 * np.abs(hi - lo).max(), _MIN_HALF_SIZE, 0.025))
    return np.asarray(part.joint.origin, float), np.full(3, half)


def part_geometry(obj: ObjectNode, part: PartNode) -> PartGeometry:
    """The part's hull when its points span a volume, else its fallback box."""
    hull = convex_hull(part.points)
    if hull is not None:
        return PartGeometry(hull, np.zeros(3), np.zeros(3), float(hull.volume))
    center, half = _fallback_box(obj, part)
    return PartGeometry(None, center, half, float(np.prod(2 * half)))


def part_masses(obj: ObjectNode, geoms: list[PartGeometry], min_mass: float) -> list[float]:
    """``mass_kg`` split by volume share: articulated parts their share, fixed ones the rest."""
    total_volume = sum(g.volume for g in geoms) or 1.0
    masses = [0.0] * len(geoms)
    moving = [i for i, p in enumerate(obj.parts) if p.joint is not None]
    fixed = [i for i, p in enumerate(obj.parts) if p.joint is None]
    for i in moving:
        masses[i] = max(obj.mass_kg * geoms[i].volume / total_volume, min_mass)
    rest = max(obj.mass_kg - sum(masses[i] for i in moving), 0.0)
    fixed_volume = sum(geoms[i].volume for i in fixed) or 1.0
    for i in fixed:
        masses[i] = max(rest * geoms[i].volume / fixed_volume, min_mass)
    return masses


# --- physics ----------------------------------------------------------------------------


def contact_params(material: Material) -> dict[str, str]:
    """MuJoCo contact attributes from a material (a heuristic; MuJoCo has no elastic model).

    ``s = clip((log10(E) - 5) / 6, 0, 1)`` places E between 1e5 Pa (foam, soft rubber: s=0)
    and 1e11 Pa (steel: s=1). Stiffer -> smaller contact time constant and harder impedance:
    ``solref = [0.05 * 0.08**s, 1]`` (50 ms down to 4 ms, i.e. 2x the default step, critically
    damped); ``solimp = [0.9 + 0.05 s, 0.95 + 0.04 s, 0.001]``. Softer materials grip more:
    sliding ``friction = 1.0 - 0.6 s`` (rubber 1.0, wood ~0.5, steel 0.4), with MuJoCo's
    default torsional and rolling coefficients. (A time constant under 2x a larger
    ``timestep`` is clamped by MuJoCo's ``refsafe``.)
    """
    e = max(float(material.youngs_modulus_pa), 1.0)
    s = min(max((math.log10(e) - 5.0) / 6.0, 0.0), 1.0)
    return {
        "solref": _fmt([0.05 * 0.08**s, 1.0]),
        "solimp": _fmt([0.9 + 0.05 * s, 0.95 + 0.04 * s, 0.001]),
        "friction": _fmt([1.0 - 0.6 * s, 0.005, 0.0001]),
    }


def world_up(config: MujocoExporterConfig, graph: SceneGraph) -> np.ndarray:
    """Unit up vector: config, then ``provenance["up"]``, then +z."""
    for candidate in (config.up, graph.provenance.get("up")):
        try:
            v = np.asarray(candidate, dtype=np.float64).reshape(3)
        except (TypeError, ValueError):
            continue
        n = float(np.linalg.norm(v))
        if np.all(np.isfinite(v)) and n > 1e-9:
            return v / n
    return np.array([0.0, 0.0, 1.0])


def quat_z_to(v: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) turning +z onto unit ``v`` (a plane's normal)."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, v))
    if c < -1 + 1e-12:
        return np.array([0.0, 1.0, 0.0, 0.0])
    q = np.array([1.0 + c, *np.cross(z, v)])
    return q / np.linalg.norm(q)


# --- XML --------------------------------------------------------------------------------


class SceneBuilder:
    """Accumulates the MJCF tree and the mesh files it references."""

    def __init__(self, config: MujocoExporterConfig) -> None:
        self.config = config
        self.names = NameTable()
        self.meshes: dict[str, bytes] = {}  # file name in meshes/ -> STL bytes
        self.root = ET.Element("mujoco", model="physgraph_scene")
        ET.SubElement(self.root, "compiler", angle="radian", meshdir=MESH_DIR,
                      inertiafromgeom="true")
        self.option = ET.SubElement(self.root, "option", timestep=repr(float(config.timestep)))
        self.custom = ET.SubElement(self.root, "custom")
        self.asset = ET.SubElement(self.root, "asset")
        self.world = ET.SubElement(self.root, "worldbody")
        self.contact = ET.SubElement(self.root, "contact")

    def note(self, name: str, raw_id: str, label: str) -> None:
        """Keep the raw id and label beside the sanitized name (MuJoCo rejects empty text)."""
        for key, value in (("id", raw_id), ("label", label)):
            if value:
                ET.SubElement(self.custom, "text", name=f"{key}:{name}", data=value)

    def add_geom(self, body: ET.Element, name: str, geom: PartGeometry, frame: np.ndarray,
                 mass: float, material: Material | None, rgba: str) -> None:
        """One geom in ``body`` (whose world position is ``frame``); meshes go to assets."""
        attrs = {"name": name, "mass": repr(float(mass)), "rgba": rgba}
        if material is not None:
            attrs.update(contact_params(material))
        if geom.mesh is not None:
            mesh = geom.mesh.copy()
            mesh.apply_translation(-frame)
            filename = f"{name}.stl"
            self.meshes[filename] = mesh.export(file_type="stl")
            ET.SubElement(self.asset, "mesh", name=name, file=filename)
            ET.SubElement(body, "geom", type="mesh", mesh=name, **attrs)
        else:
            ET.SubElement(body, "geom", type="box", pos=_fmt(geom.box_center - frame),
                          size=_fmt(geom.box_half), **attrs)

    def add_joint(self, body: ET.Element, name: str, part: PartNode) -> None:
        joint = part.joint
        assert joint is not None
        lo, hi = (float(v) for v in joint.limits)
        axis = np.asarray(joint.axis, dtype=np.float64)
        if not hi > lo:  # a zero range: keep it (nearly) locked but valid for MuJoCo
            hi = lo + 1e-6
        ET.SubElement(
            body, "joint", name=name, type="hinge" if joint.type == "revolute" else "slide",
            pos="0 0 0", axis=_fmt(axis / np.linalg.norm(axis)), range=_fmt([lo, hi]), limited="true",
            damping=repr(float(self.config.joint_damping)),
            armature=repr(float(self.config.joint_armature)),
        )

    def add_object(self, obj: ObjectNode) -> None:
        obj_name = self.names.make("obj", obj.id)
        self.note(obj_name, obj.id, obj.label)
        center = (np.asarray(obj.aabb.min, float) + np.asarray(obj.aabb.max, float)) / 2
        body = ET.SubElement(self.world, "body", name=obj_name, pos=_fmt(center))
        if not obj.parts:
            box_center, half = _fallback_box(obj, None)
            geom = PartGeometry(None, box_center, half, float(np.prod(2 * half)))
            self.add_geom(body, obj_name, geom, center,
                          max(obj.mass_kg, self.config.min_part_mass_kg), None, _FIXED_RGBA)
            return
        geoms = [part_geometry(obj, p) for p in obj.parts]
        masses = part_masses(obj, geoms, self.config.min_part_mass_kg)
        bodies = [obj_name]
        moving = 0
        for part, geom, mass in zip(obj.parts, geoms, masses):
            name = self.names.make("part", part.id)
            self.note(name, part.id, part.label)
            if part.joint is None:
                self.add_geom(body, name, geom, center, mass, part.material, _FIXED_RGBA)
                continue
            origin = np.asarray(part.joint.origin, float)
            child = ET.SubElement(body, "body", name=name, pos=_fmt(origin - center))
            self.add_joint(child, name, part)
            self.add_geom(child, name, geom, origin, mass, part.material,
                          _PART_RGBA[moving % len(_PART_RGBA)])
            bodies.append(name)
            moving += 1
        for a, b in itertools.combinations(bodies, 2):
            ET.SubElement(self.contact, "exclude", body1=a, body2=b)

    def add_environment(self, graph: SceneGraph) -> None:
        """Gravity along -up, a floor under the lowest box corner, one light above."""
        up = world_up(self.config, graph)
        self.option.set("gravity", _fmt(-9.81 * up))
        corners = [np.array(c, float) for o in graph.objects
                   for c in itertools.product(*zip(o.aabb.min, o.aabb.max))]
        pts = np.array(corners) if corners else np.zeros((1, 3))
        heights = pts @ up
        center = pts.mean(axis=0)
        if self.config.floor:
            floor_at = center + (heights.min() - 0.005 - float(center @ up)) * up
            ET.SubElement(self.world, "geom", name="floor", type="plane", size="0 0 0.05",
                          pos=_fmt(floor_at), quat=_fmt(quat_z_to(up)), rgba="0.8 0.8 0.8 1")
        top = center + (heights.max() + 2.0 - float(center @ up)) * up
        ET.SubElement(self.world, "light", name="sun", pos=_fmt(top), dir=_fmt(-up))

    def xml_bytes(self) -> bytes:
        for section in ("custom", "asset", "contact"):
            el = self.root.find(section)
            if el is not None and len(el) == 0:
                self.root.remove(el)
        ET.indent(self.root)
        return ET.tostring(self.root, encoding="utf-8", xml_declaration=True)


def build_scene(graph: SceneGraph, config: MujocoExporterConfig) -> tuple[bytes, dict[str, bytes]]:
    """The MJCF text and the mesh files (``meshes/<name>.stl``) for ``graph``."""
    builder = SceneBuilder(config)
    for obj in graph.objects:
        builder.add_object(obj)
    builder.add_environment(graph)
    return builder.xml_bytes(), builder.meshes


def _check_loads(xml_path: Path) -> None:
    """Fail the export (leaving nothing) if MuJoCo cannot compile what was written."""
    import mujoco

    try:
        mujoco.MjModel.from_xml_path(str(xml_path))
    except ValueError as exc:
        raise RuntimeError(f"MuJoCo rejected the exported scene {xml_path}: {exc}") from exc


class MujocoExporter(Exporter):
    """Writes ``<out_dir>/<folder>/scene.xml`` and its meshes (see the module docstring)."""

    def __init__(self, config: MujocoExporterConfig | None = None) -> None:
        self.config = config or MujocoExporterConfig(name="mujoco")
        self.folder = _safe_folder(self.config.folder)

    def export(self, graph: SceneGraph, out_dir: Path) -> list[Path]:
        xml, meshes = build_scene(graph, self.config)
        final = Path(out_dir) / self.folder
        with atomic.atomic_dir(final) as tmp:
            for filename, data in meshes.items():
                atomic.write_bytes(tmp / MESH_DIR / filename, data)
            atomic.write_bytes(tmp / SCENE_FILE, xml)
            if self.config.check_load:
                _check_loads(tmp / SCENE_FILE)
        return [final / SCENE_FILE, *(final / MESH_DIR / f for f in sorted(meshes))]


def register(registry) -> None:
    registry.register(
        kind="exporter",
        name="mujoco",
        factory=MujocoExporter,
        config=MujocoExporterConfig,
        description="MuJoCo MJCF folder (scene.xml + hull meshes): hinge/slide joints, "
                    "masses, material-derived contact parameters",
    )
