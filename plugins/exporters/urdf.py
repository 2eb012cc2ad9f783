"""The ``urdf`` exporter: one URDF for the whole scene, in a self-contained folder.

Layout: ``<out_dir>/urdf/scene.urdf``, ``<out_dir>/urdf/meshes/*.stl`` (referenced by
relative paths, ``meshes/<name>.stl``) and ``<out_dir>/urdf/names.json`` (raw id, label and
shape kind of every link). Built in a temporary sibling folder, loaded once with yourdfpy
and only then renamed into place.

The model is ``sim_model``'s, the same as the ``mujoco`` exporter's (same marching-cubes
meshes, masses and inertias); see ``docs/exporters.md``:

* a root link ``world``; per object a link ``obj_<id>`` fixed to it (joint
  ``fix_obj_<id>``) at the object's AABB centre: static furniture;
* one link per part ``part_<id>`` with a visual (the mesh, or a box), its collision (the
  same mesh, or with ``collision=vhacd`` one ``<collision>`` per V-HACD convex piece,
  ``meshes/<name>_c<k>.stl``) and an inertial (mass, COM origin, full inertia about the
  COM, world-aligned axes); a drawer's link also collides with the four walls behind its
  front that its travel implies (``drawer_walls``, as in the MJCF);
* an articulated part hangs from its parent body's link by a ``revolute`` / ``prismatic``
  joint named like the link: ``origin`` = the joint origin in the parent link's frame,
  ``axis`` = the unit joint axis, ``limit`` lower/upper = the limits with ``effort`` and
  ``velocity`` from the config, ``dynamics`` damping; a fixed part hangs from its body's
  link by a ``fixed`` joint ``fix_<name>`` with a zero origin;
* a known joint state ``s`` is the observed configuration: the joint origin is set back
  to ``q = 0`` (rotated by ``-s`` about the axis, or shifted by ``-s * axis``), so the
  link's geometry is in place at ``q = s``.

``names.json`` records each link's shape kind and, where it differs from the visual,
its collision set (``vhacd maxConvexHulls=N: K pieces``, ``walls: 4``).

Names are sanitized ids (``[A-Za-z0-9_]``), never labels; the documents are built with
ElementTree, so no label or id text can break the XML or name a file outside the folder.
"""

from __future__ import annotations

import copy
import json
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional

import numpy as np

from physgraph_core import atomic
from physgraph_core.interfaces import Exporter, PluginConfig
from physgraph_core.pipeline.drawers import drawer_walls
from physgraph_core.types import SceneGraph

from .mujoco_mjcf import build_models, check_collision, collision_pieces, world_up
from .sim_model import ObjectModel, PartModel, fmt_numbers, safe_folder

URDF_FILE = "scene.urdf"
NAMES_FILE = "names.json"
MESH_DIR = "meshes"
OBJECT_DIR = "objects"  # one URDF per object, loadable alone


@dataclass
class UrdfExporterConfig(PluginConfig):
    """Knobs of the URDF export (meshing fields as in the ``mujoco`` exporter)."""

    folder: str = "urdf"
    joint_effort: float = 100.0  # N*m (revolute) or N (prismatic)
    joint_velocity: float = 1.0  # rad/s or m/s
    joint_damping: float = 0.5
    min_part_mass_kg: float = 1e-3
    mesh_resolution: int = 32
    mesh_min_points: int = 20
    mesh_max_faces: int = 0
    check_load: bool = True  # load the URDF with yourdfpy before publishing the folder
    up: Optional[List[float]] = None  # world up (drawer walls); None: provenance["up"] or +z
    collision: str = "hull"  # hull: the visual mesh; vhacd: its convex pieces (as mujoco)
    vhacd_max_hulls: int = 16
    drawer_walls: bool = True  # a drawer's unseen box behind its front, from its travel


def _rotation_rpy(axis: np.ndarray, angle: float) -> np.ndarray:
    """URDF ``rpy`` (fixed-axis x, y, z) of a rotation by ``angle`` about unit ``axis``."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(axis * angle).as_euler("xyz")


class UrdfBuilder:
    def __init__(self, config: UrdfExporterConfig, name: str = "physgraph_scene",
                 mesh_dir: str = MESH_DIR, pieces: dict[str, list] | None = None,
                 up: np.ndarray | None = None, write_meshes: bool = True) -> None:
        self.config = config
        self.write_meshes = write_meshes  # False: the files exist (an object's own URDF)
        self.mesh_dir = mesh_dir  # as the URDF file sees the meshes folder
        self.pieces = pieces or {}  # part name -> convex collision pieces (collision=vhacd)
        self.up = np.array([0.0, 0.0, 1.0]) if up is None else up
        self.meshes: dict[str, bytes] = {}
        self.names: dict[str, dict[str, str]] = {}
        self.robot = ET.Element("robot", name=name)
        ET.SubElement(self.robot, "link", name="world")

    def _mesh(self, parent: ET.Element, tag: str, name: str, mesh, frame: np.ndarray) -> None:
        el = ET.SubElement(parent, tag)
        ET.SubElement(el, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(ET.SubElement(el, "geometry"), "mesh",
                      filename=f"{self.mesh_dir}/{name}.stl")
        if self.write_meshes:
            local = mesh.copy()
            local.apply_translation(-frame)
            self.meshes[f"{name}.stl"] = local.export(file_type="stl")

    def _box(self, parent: ET.Element, tag: str, center: np.ndarray, half: np.ndarray,
             rpy: np.ndarray | None = None) -> None:
        el = ET.SubElement(parent, tag)
        ET.SubElement(el, "origin", xyz=fmt_numbers(center),
                      rpy=fmt_numbers(np.zeros(3) if rpy is None else rpy))
        ET.SubElement(ET.SubElement(el, "geometry"), "box", size=fmt_numbers(2 * half))

    def _geometry(self, parent: ET.Element, part: PartModel, frame: np.ndarray) -> None:
        shape = part.shape
        if shape.mesh is None:
            for tag in ("visual", "collision"):
                self._box(parent, tag, shape.box_center - frame, shape.box_half)
            return
        self._mesh(parent, "visual", part.name, shape.mesh, frame)
        pieces = self.pieces.get(part.name)
        if not pieces:  # the visual's mesh
            collision = copy.deepcopy(parent[-1])
            collision.tag = "collision"
            parent.append(collision)
            return
        for k, piece in enumerate(pieces):
            self._mesh(parent, "collision", f"{part.name}_c{k}", piece, frame)
        self.names.setdefault(part.name, {})["collision"] = (
            f"vhacd maxConvexHulls={self.config.vhacd_max_hulls}: {len(pieces)} pieces")

    def _drawer_walls(self, link: ET.Element, model: ObjectModel, part: PartModel,
                      frame: np.ndarray) -> None:
        """Collision boxes for the drawer behind a drawer's front (``drawer_walls``)."""
        if not self.config.drawer_walls or part.part is None:
            return
        from scipy.spatial.transform import Rotation

        walls = drawer_walls(part.part, self.up)
        for w in walls:
            rot = np.stack([w.x_axis, w.y_axis, np.cross(w.x_axis, w.y_axis)], axis=1)
            self._box(link, "collision", w.center - frame, w.half,
                      Rotation.from_matrix(rot).as_euler("xyz"))
        if walls:
            self.names.setdefault(part.name, {})["walls"] = str(len(walls))

    def _inertial(self, link: ET.Element, part: PartModel, frame: np.ndarray) -> None:
        el = ET.SubElement(link, "inertial")
        ET.SubElement(el, "origin", xyz=fmt_numbers(part.com - frame), rpy="0 0 0")
        ET.SubElement(el, "mass", value=repr(float(part.mass)))
        i = part.inertia
        ET.SubElement(el, "inertia", ixx=repr(float(i[0, 0])), ixy=repr(float(i[0, 1])),
                      ixz=repr(float(i[0, 2])), iyy=repr(float(i[1, 1])),
                      iyz=repr(float(i[1, 2])), izz=repr(float(i[2, 2])))

    def _joint(self, name: str, kind: str, parent: str, child: str, xyz: np.ndarray,
               rpy: np.ndarray | None = None) -> ET.Element:
        el = ET.SubElement(self.robot, "joint", name=name, type=kind)
        ET.SubElement(el, "parent", link=parent)
        ET.SubElement(el, "child", link=child)
        ET.SubElement(el, "origin", xyz=fmt_numbers(xyz), rpy=fmt_numbers(np.zeros(3) if rpy is None else rpy))
        return el

    def add_object(self, model: ObjectModel) -> None:
        frames = {b.name: b.frame for b in model.bodies}
        root = model.bodies[0]
        self.names[root.name] = {"id": root.raw_id, "label": root.label, "kind": "object"}
        root_link = ET.SubElement(self.robot, "link", name=root.name)
        self._joint(f"fix_{root.name}", "fixed", "world", root.name, root.frame)
        for part in model.parts:
            if part.name == root.name:  # a part-less object: its box is the root link's
                self._inertial(root_link, part, root.frame)
                self._geometry(root_link, part, root.frame)
                self.names[root.name]["shape"] = part.shape.kind
        for body in model.bodies[1:]:  # articulated parts, parents first
            joint = body.joint
            assert joint is not None and body.parent is not None
            axis = np.asarray(joint.axis, float)
            axis = axis / np.linalg.norm(axis)
            xyz, rpy = body.frame - frames[body.parent], np.zeros(3)
            state = joint.state
            if state is not None and math.isfinite(float(state)) and float(state) != 0.0:
                if joint.type == "revolute":
                    rpy = _rotation_rpy(axis, -float(state))
                else:
                    xyz = xyz - float(state) * axis
            el = self._joint(body.name, joint.type, body.parent, body.name, xyz, rpy)
            ET.SubElement(el, "axis", xyz=fmt_numbers(axis))
            lo, hi = (float(v) for v in joint.limits)
            ET.SubElement(el, "limit", lower=repr(lo), upper=repr(max(hi, lo)),
                          effort=repr(float(self.config.joint_effort)),
                          velocity=repr(float(self.config.joint_velocity)))
            ET.SubElement(el, "dynamics", damping=repr(float(self.config.joint_damping)),
                          friction="0.0")
        articulated = {b.raw_id for b in model.bodies[1:]}
        for part in model.parts:
            if part.name == root.name:
                continue
            frame = frames[part.body]
            link = ET.SubElement(self.robot, "link", name=part.name)
            self.names[part.name] = {"id": part.raw_id, "label": part.label, "kind": "part",
                                     "shape": part.shape.kind}
            self._inertial(link, part, frame)
            self._geometry(link, part, frame)
            if part.raw_id in articulated:
                self._drawer_walls(link, model, part, frame)
            if part.name != part.body:  # a fixed part rides on its body's link
                self._joint(f"fix_{part.name}", "fixed", part.body, part.name, np.zeros(3))

    def xml_bytes(self) -> bytes:
        ET.indent(self.robot)
        return ET.tostring(self.robot, encoding="utf-8", xml_declaration=True)


def build_urdf(graph: SceneGraph, config: UrdfExporterConfig,
               models: list[ObjectModel] | None = None,
               pieces: dict[str, list] | None = None
               ) -> tuple[bytes, dict[str, bytes], dict[str, dict[str, str]]]:
    """The URDF text, the mesh files (``meshes/<name>.stl``) and the name table."""
    models = build_models(graph, config) if models is None else models
    pieces = collision_pieces(models, config) if pieces is None else pieces
    builder = UrdfBuilder(config, pieces=pieces, up=world_up(config, graph))
    for model in models:
        builder.add_object(model)
    return builder.xml_bytes(), builder.meshes, builder.names


def object_urdf(graph: SceneGraph, model: ObjectModel, config: UrdfExporterConfig,
                pieces: dict[str, list] | None = None) -> bytes:
    """One object alone (``objects/<name>.urdf``, meshes from ``../meshes``)."""
    builder = UrdfBuilder(config, name=model.name, mesh_dir=f"../{MESH_DIR}", pieces=pieces,
                          up=world_up(config, graph), write_meshes=False)
    builder.add_object(model)
    return builder.xml_bytes()


def _check_loads(path: Path) -> None:
    import yourdfpy

    try:
        robot = yourdfpy.URDF.load(str(path), build_collision_scene_graph=False,
                                   load_meshes=False, load_collision_meshes=False)
    except Exception as exc:
        raise RuntimeError(f"yourdfpy rejected the exported URDF {path}: {exc}") from exc
    if not robot.validate():
        raise RuntimeError(f"the exported URDF {path} does not validate")


class UrdfExporter(Exporter):
    """Writes ``<out_dir>/<folder>/scene.urdf``, its meshes and ``names.json``."""

    def __init__(self, config: UrdfExporterConfig | None = None) -> None:
        self.config = config or UrdfExporterConfig(name="urdf")
        check_collision(self.config, "urdf")
        self.folder = safe_folder(self.config.folder, "urdf")

    def export(self, graph: SceneGraph, out_dir: Path) -> list[Path]:
        models = build_models(graph, self.config)
        pieces = collision_pieces(models, self.config)
        xml, meshes, names = build_urdf(graph, self.config, models, pieces)
        objects = {f"{OBJECT_DIR}/{m.name}.urdf": object_urdf(graph, m, self.config, pieces)
                   for m in models}
        final = Path(out_dir) / self.folder
        with atomic.atomic_dir(final) as tmp:
            for filename, data in meshes.items():
                atomic.write_bytes(tmp / MESH_DIR / filename, data)
            atomic.write_text(tmp / NAMES_FILE, json.dumps(names, indent=2) + "\n")
            for rel, data in {URDF_FILE: xml, **objects}.items():
                atomic.write_bytes(tmp / rel, data)
                if self.config.check_load:
                    _check_loads(tmp / rel)
        return [final / URDF_FILE, final / NAMES_FILE, *(final / rel for rel in objects),
                *(final / MESH_DIR / f for f in sorted(meshes))]


def register(registry) -> None:
    registry.register(
        kind="exporter",
        name="urdf",
        factory=UrdfExporter,
        config=UrdfExporterConfig,
        description="URDF scene folder (scene.urdf + marching-cubes meshes): revolute/"
                    "prismatic/fixed joints, mesh inertials",
    )
