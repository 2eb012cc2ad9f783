"""The ``mujoco`` exporter: a self-contained MJCF folder a simulator loads as is.

Layout: ``<out_dir>/mujoco/scene.xml`` and ``<out_dir>/mujoco/meshes/*.stl`` (paths in the
XML are relative, so the folder can be moved). The folder is built in a temporary sibling
and renamed into place, and is loaded once by MuJoCo before that, so a broken scene is
never left behind. The model (bodies, shapes, masses) is ``sim_model``'s, shared with the
``urdf`` exporter; see ``docs/exporters.md``.

Model, in the world frame of the input poses (no rotation anywhere, so MuJoCo's world axes
are the scene graph's):

* one body per object (``obj_<id>``) at its AABB centre: furniture is welded to the
  world; a small object (no articulated part, at most ``movable_max_kg`` and
  ``movable_max_extent_m``: a mug, a book) gets a ``freejoint`` (``<body>_free``) so a
  robot can pick it up, and is lifted out of whatever it interpenetrates at the start (the
  reconstructed meshes of a mug and the table under it overlap by millimetres), or stays
  fixed if it sits deep inside another's hull (``lift_free_bodies``). One that does not
  rest where it is (it moves over 1 cm in 1 s of simulation: the table under it was not
  mapped) gets an inferred support pad (``support_pads``: a 1 cm collision-only box of its
  footprint under its lowest point, ``support_<body>``, noted ``support:<body>``) and
  stays free if it then rests, else fixed at its graph position
  (``fix_unsupported_bodies``); a floor plane under the lowest box and a light;
* fixed parts are geoms of that body (or of the articulated part they are attached to by a
  part edge); each articulated part is a child body (``part_<id>``) whose frame sits at the
  joint origin (body ``pos`` = the origin in the parent body's frame, joint ``pos`` = 0),
  with a ``hinge`` (revolute) or ``slide`` (prismatic) joint named like the body, ``axis``
  = the joint axis, ``range`` = its limits (radians / metres), ``limited="true"``, ``ref`` =
  the observed joint state when known, and some damping and armature for stability;
* geometry: per part a watertight marching-cubes mesh of its points, else their convex
  hull, else a box (``sim_model.part_shape``); the choice is kept as a ``shape:<geom>``
  custom text;
* inertials: explicit ``<inertial>`` per body (``inertiafromgeom="false"``): the part
  masses (``mass_kg`` split by density x volume) with the inertia of their meshes;
* actuators on request (``actuators=position|velocity``): one per joint (``act_<joint>``),
  ``ctrlrange`` from the joint limits (velocity: the range per second), gains for a
  critically damped ``actuator_hz`` response on the part's own inertia
  (``actuation_check.joint_gains``);
* contacts: material constants map to ``solref``/``solimp``/``friction`` (see
  ``contact_params``); parts of one object never collide with each other (the
  reconstruction lets them overlap);
* names come from sanitized ids only; labels and raw ids are kept as ``<custom><text>``
  entries (``label:<name>``, ``id:<name>``), escaped by ElementTree.

World up is ``config.up`` if set, else the graph's ``provenance["up"]`` if it is three
numbers, else +z; gravity points down it.
"""

from __future__ import annotations

import itertools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional

import numpy as np

from physgraph_core import atomic
from physgraph_core.interfaces import Exporter, PluginConfig
from physgraph_core.optional import require
from physgraph_core.pipeline.drawers import drawer_walls
from physgraph_core.types import Material, SceneGraph

from .sim_model import (  # noqa: F401  (convex_hull, NameTable: re-exported for callers)
    MeshSettings,
    NameTable,
    ObjectModel,
    PartModel,
    PartShape,
    convex_hull,
    fmt_numbers,
    object_model,
    safe_folder,
)

ACTUATOR_KINDS = ("none", "position", "velocity")
COLLISION_METHODS = ("hull", "vhacd")
SCENE_FILE = "scene.xml"
MESH_DIR = "meshes"
OBJECT_DIR = "objects"  # one MJCF per object, loadable alone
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
    mesh_resolution: int = 32  # marching-cubes voxels along a part's longest extent
    mesh_min_points: int = 20  # fewer points: convex hull instead of marching cubes
    mesh_max_faces: int = 0  # > 0: decimate larger meshes (kept only if still watertight)
    floor: bool = True
    up: Optional[List[float]] = None  # world up; None: provenance["up"] or +z
    check_load: bool = True  # load the scene with MuJoCo before publishing the folder
    movable_max_kg: float = 5.0  # objects this light (and small, and without joints) ...
    movable_max_extent_m: float = 0.6  # ... get a freejoint; 0 = every object is fixed
    actuators: str = "none"  # none | position | velocity: one actuator per joint
    actuator_hz: float = 2.0  # the actuators' (critically damped) response frequency
    collision: str = "hull"  # hull: MuJoCo collides each part mesh as its hull; vhacd:
    #                          a convex decomposition per part (hollow shells stay hollow)
    vhacd_max_hulls: int = 16  # at most this many convex pieces per part
    drawer_walls: bool = True  # a drawer's unseen box behind its front, from its travel
    support_pads: bool = True  # a free object whose support was not mapped rests on a pad


def mesh_settings(config) -> MeshSettings:
    """The shared meshing settings from a ``mujoco`` or ``urdf`` exporter config."""
    return MeshSettings(resolution=config.mesh_resolution, min_points=config.mesh_min_points,
                        max_faces=config.mesh_max_faces,
                        min_part_mass_kg=config.min_part_mass_kg)


def build_models(graph: SceneGraph, config) -> list[ObjectModel]:
    names = NameTable()
    settings = mesh_settings(config)
    return [object_model(obj, names, settings) for obj in graph.objects]


# --- physics ----------------------------------------------------------------------------


# sliding friction by material class (first keyword found in the material name wins)
FRICTION_BY_CLASS = (
    (("rubber", "silicone"), 1.0),
    (("fabric", "cloth", "textile", "leather", "foam"), 0.8),
    (("concrete", "stone", "brick"), 0.7),
    (("wood", "mdf", "plywood", "cardboard", "paper"), 0.5),
    (("aluminum", "aluminium"), 0.45),
    (("steel", "iron", "metal", "brass", "copper"), 0.4),
    (("ceramic", "porcelain"), 0.4),
    (("abs", "plastic", "pet", "polypropylene", "nylon"), 0.35),
    (("glass",), 0.3),
)


def material_friction(material: Material, s: float) -> float:
    """Sliding friction of the material's class; unknown classes: ``1 - 0.6 s``."""
    name = material.name.lower()
    for keys, mu in FRICTION_BY_CLASS:
        if any(k in name for k in keys):
            return mu
    return 1.0 - 0.6 * s


def contact_params(material: Material) -> dict[str, str]:
    """MuJoCo contact attributes from a material (a heuristic; MuJoCo has no elastic model).

    ``s = clip((log10(E) - 5) / 6, 0, 1)`` places E between 1e5 Pa (foam, soft rubber: s=0)
    and 1e11 Pa (steel: s=1). Stiffer -> smaller contact time constant and harder impedance:
    ``solref = [0.05 * 0.08**s, dampratio]`` (50 ms down to 4 ms, i.e. 2x the default
    step), ``dampratio = 1 + 0.5 * (nu - 0.3) / 0.2`` clipped to [0.8, 1.5] (near
    incompressible rubbers, nu ~ 0.5, dissipate more: 1.5; nu = 0.3, critical: 1);
    ``solimp = [0.9 + 0.05 s, 0.95 + 0.04 s, 0.001]``. Sliding friction by material class
    (``FRICTION_BY_CLASS``: rubber 1.0, wood 0.5, steel 0.4, glass 0.3, ...), else
    ``1 - 0.6 s``; MuJoCo's default torsional and rolling coefficients. (A time constant
    under 2x a larger ``timestep`` is clamped by MuJoCo's ``refsafe``.)
    """
    e = max(float(material.youngs_modulus_pa), 1.0)
    s = min(max((math.log10(e) - 5.0) / 6.0, 0.0), 1.0)
    nu = float(material.poisson_ratio) if math.isfinite(material.poisson_ratio) else 0.3
    damp = min(max(1.0 + 0.5 * (nu - 0.3) / 0.2, 0.8), 1.5)
    return {
        "solref": fmt_numbers([0.05 * 0.08**s, damp]),
        "solimp": fmt_numbers([0.9 + 0.05 * s, 0.95 + 0.04 * s, 0.001]),
        "friction": fmt_numbers([material_friction(material, s), 0.005, 0.0001]),
    }


def world_up(config, graph: SceneGraph) -> np.ndarray:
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


# --- XML ---------------------------------------------------------------------------


def full_inertia(inertia: np.ndarray) -> str:
    """MJCF ``fullinertia`` order: ixx iyy izz ixy ixz iyz."""
    i = np.asarray(inertia, float)
    return fmt_numbers([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]])


class SceneBuilder:
    """Accumulates the MJCF tree and the mesh files it references."""

    def __init__(self, config: MujocoExporterConfig, name: str = "physgraph_scene",
                 meshdir: str = MESH_DIR, pieces: dict[str, list] | None = None,
                 write_meshes: bool = True) -> None:
        self.config = config
        self.write_meshes = write_meshes  # False: the files exist (an object's own MJCF)
        self.pieces = pieces or {}  # part name -> convex collision pieces (collision=vhacd)
        self.up = np.array([0.0, 0.0, 1.0])  # set from the graph by build_scene
        self.meshes: dict[str, bytes] = {}  # file name in meshes/ -> STL bytes
        self.root = ET.Element("mujoco", model=name)
        ET.SubElement(self.root, "compiler", angle="radian", meshdir=meshdir,
                      inertiafromgeom="false")
        self.option = ET.SubElement(self.root, "option", timestep=repr(float(config.timestep)))
        self.custom = ET.SubElement(self.root, "custom")
        self.asset = ET.SubElement(self.root, "asset")
        self.world = ET.SubElement(self.root, "worldbody")
        self.contact = ET.SubElement(self.root, "contact")
        self.bounds: dict[str, tuple[np.ndarray, np.ndarray, int, bool]] = {}  # body -> box

    def note(self, name: str, **values: str) -> None:
        """Keep raw ids, labels, shape kinds beside the sanitized name (no empty text)."""
        for key, value in values.items():
            if value:
                ET.SubElement(self.custom, "text", name=f"{key}:{name}", data=value)

    def add_geom(self, body: ET.Element, part: PartModel, frame: np.ndarray, rgba: str) -> None:
        """One geom in ``body`` (whose world position is ``frame``); meshes go to assets."""
        attrs = {"name": part.name, "rgba": rgba}
        if part.material is not None:
            attrs.update(contact_params(part.material))
        shape: PartShape = part.shape
        self.note(part.name, shape=shape.kind)
        if shape.mesh is not None:
            self._mesh_asset(part.name, shape.mesh, frame)
            pieces = self.pieces.get(part.name)
            if pieces:  # the visual mesh collides with nothing; its convex pieces do
                ET.SubElement(body, "geom", type="mesh", mesh=part.name, rgba=rgba,
                              name=part.name, contype="0", conaffinity="0", group="1")
                self.note(part.name, collision=f"vhacd:{len(pieces)}")
                for k, piece in enumerate(pieces):
                    name = f"{part.name}_c{k}"
                    self._mesh_asset(name, piece, frame)
                    ET.SubElement(body, "geom", type="mesh", mesh=name, group="3",
                                  **{**attrs, "name": name, "rgba": "0.5 0.5 0.5 0"})
            else:
                ET.SubElement(body, "geom", type="mesh", mesh=part.name, **attrs)
        else:
            ET.SubElement(body, "geom", type="box", pos=fmt_numbers(shape.box_center - frame),
                          size=fmt_numbers(shape.box_half), **attrs)

    def add_drawer_walls(self, body: ET.Element, model: ObjectModel, part: PartModel,
                         frame: np.ndarray) -> None:
        """Collision boxes for the drawer body behind a drawer's front (``drawer_walls``)."""
        if not self.config.drawer_walls:
            return
        node = next((p for p in model.obj.parts if p.id == part.raw_id), None)
        walls = drawer_walls(node, self.up) if node is not None else []
        attrs = contact_params(part.material) if part.material is not None else {}
        for w in walls:
            ET.SubElement(body, "geom", name=f"{part.name}_{w.name}", type="box", group="3",
                          pos=fmt_numbers(w.center - frame), size=fmt_numbers(w.half),
                          xyaxes=fmt_numbers([*w.x_axis, *w.y_axis]),
                          rgba="0.5 0.5 0.5 0.3", **attrs)
        if walls:
            self.note(part.name, walls=str(len(walls)))

    def _mesh_asset(self, name: str, mesh, frame: np.ndarray) -> None:
        if self.write_meshes:
            local = mesh.copy()
            local.apply_translation(-frame)
            self.meshes[f"{name}.stl"] = local.export(file_type="stl")
        ET.SubElement(self.asset, "mesh", name=name, file=f"{name}.stl")

    def add_inertial(self, body: ET.Element, model: ObjectModel, name: str,
                     frame: np.ndarray) -> None:
        mass, com, inertia = model.body_inertial(name)
        if mass <= 0:  # a body with no parts of its own: a tiny point mass
            mass, com = self.config.min_part_mass_kg, frame
            inertia = np.eye(3) * mass * 1e-6
        ET.SubElement(body, "inertial", pos=fmt_numbers(com - frame), mass=repr(float(mass)),
                      fullinertia=full_inertia(inertia))

    def add_joint(self, body: ET.Element, name: str, joint) -> None:
        lo, hi = (float(v) for v in joint.limits)
        axis = np.asarray(joint.axis, dtype=np.float64)
        if not hi > lo:  # a zero range: keep it (nearly) locked but valid for MuJoCo
            hi = lo + 1e-6
        attrs = {}
        if joint.state is not None and math.isfinite(float(joint.state)):
            attrs["ref"] = repr(float(joint.state))
        ET.SubElement(
            body, "joint", name=name, type="hinge" if joint.type == "revolute" else "slide",
            pos="0 0 0", axis=fmt_numbers(axis / np.linalg.norm(axis)), range=fmt_numbers([lo, hi]),
            limited="true", damping=repr(float(self.config.joint_damping)),
            armature=repr(float(self.config.joint_armature)), **attrs,
        )

    def movable(self, model: ObjectModel) -> bool:
        """Small, light and without joints: free to be picked up (see the module docstring)."""
        c, obj = self.config, model.obj
        extent = float(np.max(obj.aabb.max - obj.aabb.min))
        return (len(model.bodies) == 1 and 0 < obj.mass_kg <= c.movable_max_kg
                and extent <= c.movable_max_extent_m)

    def add_object(self, model: ObjectModel) -> None:
        elements: dict[str, ET.Element] = {}
        frames: dict[str, np.ndarray] = {}
        noted: set[str] = set()
        for k, body in enumerate(model.bodies):
            self.note(body.name, id=body.raw_id, label=body.label)
            noted.add(body.name)
            parent = self.world if body.parent is None else elements[body.parent]
            parent_frame = np.zeros(3) if body.parent is None else frames[body.parent]
            el = ET.SubElement(parent, "body", name=body.name,
                               pos=fmt_numbers(body.frame - parent_frame))
            elements[body.name], frames[body.name] = el, body.frame
            if body.joint is not None:
                self.add_joint(el, body.name, body.joint)
            elif body.parent is None and self.movable(model):
                ET.SubElement(el, "freejoint", name=f"{body.name}_free")
            self.add_inertial(el, model, body.name, body.frame)
            rgba = _FIXED_RGBA if k == 0 else _PART_RGBA[(k - 1) % len(_PART_RGBA)]
            for part in model.parts_of(body.name):
                if part.name not in noted:
                    self.note(part.name, id=part.raw_id, label=part.label)
                    noted.add(part.name)
                self.add_geom(el, part, body.frame, rgba)
                self._grow_bounds(body.name, part.shape, id(model), body.joint is not None)
                if body.joint is not None and part.raw_id == body.raw_id:
                    self.add_drawer_walls(el, model, part, body.frame)
        for a, b in itertools.combinations([b.name for b in model.bodies], 2):
            ET.SubElement(self.contact, "exclude", body1=a, body2=b)

    def _grow_bounds(self, body: str, shape: PartShape, owner: int, moving: bool) -> None:
        if shape.mesh is not None:
            lo, hi = np.asarray(shape.mesh.bounds[0]), np.asarray(shape.mesh.bounds[1])
        else:
            lo, hi = shape.box_center - shape.box_half, shape.box_center + shape.box_half
        if body in self.bounds:
            plo, phi, _, _ = self.bounds[body]
            lo, hi = np.minimum(lo, plo), np.maximum(hi, phi)
        self.bounds[body] = (lo, hi, owner, moving)

    def exclude_resting_contacts(self, floor_height: float | None, up: np.ndarray,
                                 slack: float = 0.01) -> None:
        """A moving part does not collide with what it already touches at rest: the floor
        and neighbouring objects. Meshes from a point field stand a little proud of the
        surface, so a drawer at rest would otherwise press on the floor or on the object
        beside it, and friction would hold it shut. Contacts with anything it moves into
        later (a robot, other objects) stay."""
        pairs: set[tuple[str, str]] = set()
        for name, (lo, hi, owner, moving) in self.bounds.items():
            if not moving:
                continue
            if floor_height is not None and float(min(lo @ up, hi @ up)) < floor_height + slack:
                pairs.add(("world", name))
            for other, (olo, ohi, oowner, _) in self.bounds.items():
                touching = bool(np.all(lo - slack <= ohi) and np.all(olo - slack <= hi))
                if oowner != owner and touching:  # one object's pairs are excluded already
                    pairs.add((min(name, other), max(name, other)))
        for a, b in sorted(pairs):
            ET.SubElement(self.contact, "exclude", body1=a, body2=b)

    def add_environment(self, graph: SceneGraph) -> None:
        """Gravity along -up, a floor under the lowest box corner, one light above."""
        up = world_up(self.config, graph)
        self.option.set("gravity", fmt_numbers(-9.81 * up))
        corners = [np.array(c, float) for o in graph.objects
                   for c in itertools.product(*zip(o.aabb.min, o.aabb.max))]
        pts = np.array(corners) if corners else np.zeros((1, 3))
        heights = pts @ up
        center = pts.mean(axis=0)
        floor_height = None
        if self.config.floor:
            floor_at = center + (heights.min() - 0.005 - float(center @ up)) * up
            floor_height = float(floor_at @ up)
            ET.SubElement(self.world, "geom", name="floor", type="plane", size="0 0 0.05",
                          pos=fmt_numbers(floor_at), quat=fmt_numbers(quat_z_to(up)), rgba="0.8 0.8 0.8 1")
        self.exclude_resting_contacts(floor_height, up)
        top = center + (heights.max() + 2.0 - float(center @ up)) * up
        ET.SubElement(self.world, "light", name="sun", pos=fmt_numbers(top), dir=fmt_numbers(-up))

    def xml_bytes(self) -> bytes:
        for section in ("custom", "asset", "contact"):
            el = self.root.find(section)
            if el is not None and len(el) == 0:
                self.root.remove(el)
        ET.indent(self.root)
        return ET.tostring(self.root, encoding="utf-8", xml_declaration=True)


def check_collision(config, exporter: str) -> None:
    """The collision fields of a ``mujoco`` or ``urdf`` exporter config, or ValueError."""
    if config.collision not in COLLISION_METHODS:
        raise ValueError(f"exporter.{exporter}.collision must be one of {COLLISION_METHODS}, "
                         f"got {config.collision!r}")
    if config.vhacd_max_hulls < 1:
        raise ValueError(f"exporter.{exporter}.vhacd_max_hulls must be >= 1")


def collision_pieces(models: list[ObjectModel], config) -> dict[str, list]:
    """Part name -> its convex collision pieces (``collision=vhacd``: V-HACD through
    trimesh and vhacdx, at most ``vhacd_max_hulls`` each); empty for ``hull``."""
    if config.collision != "vhacd":
        return {}
    import trimesh

    require("vhacdx", "exporter.mujoco.collision=vhacd")
    out = {}
    for model in models:
        for part in model.parts:
            if part.shape.mesh is None:
                continue
            hulls = trimesh.decomposition.convex_decomposition(
                part.shape.mesh, maxConvexHulls=int(config.vhacd_max_hulls))
            hulls = hulls if isinstance(hulls, list) else [hulls]
            pieces = solid_pieces([trimesh.Trimesh(h["vertices"], h["faces"]) for h in hulls])
            if pieces:  # none left: the part collides as its mesh (its hull)
                out[part.name] = pieces
    return out


def solid_pieces(pieces: list, min_thickness_m: float = 1e-4) -> list:
    """The convex pieces MuJoCo can take: V-HACD may return a flat piece (its vertices
    coplanar), which MuJoCo refuses to compile; a piece thinner than ``min_thickness_m``
    along its thinnest axis is dropped."""
    out = []
    for piece in pieces:
        v = np.asarray(piece.vertices, float)
        if len(v) < 4:
            continue
        spread = np.linalg.svd(v - v.mean(axis=0), compute_uv=False)
        if spread[-1] / np.sqrt(len(v)) * 2.0 >= min_thickness_m:  # ~ the thinnest extent
            out.append(piece)
    return out


def build_scene(graph: SceneGraph, config: MujocoExporterConfig,
                models: list[ObjectModel] | None = None,
                pieces: dict[str, list] | None = None) -> tuple[bytes, dict[str, bytes]]:
    """The MJCF text and the mesh files (``meshes/<name>.stl``) for ``graph``."""
    builder = SceneBuilder(config, pieces=pieces)
    builder.up = world_up(config, graph)
    if config.collision != "hull":  # what the collision set was made with, in the file
        builder.note("scene", collision=f"vhacd maxConvexHulls={config.vhacd_max_hulls}")
    for model in build_models(graph, config) if models is None else models:
        builder.add_object(model)
    builder.add_environment(graph)
    return builder.xml_bytes(), builder.meshes


def object_scene(graph: SceneGraph, model: ObjectModel, config: MujocoExporterConfig,
                 pieces: dict[str, list] | None = None) -> bytes:
    """One object alone (``objects/<name>.xml``: its bodies, a floor under it, the light;
    meshes from the scene's ``../meshes``), so a robot can load just the cabinet."""
    builder = SceneBuilder(config, name=model.name, meshdir=f"../{MESH_DIR}", pieces=pieces,
                           write_meshes=False)
    builder.up = world_up(config, graph)
    builder.add_object(model)
    builder.add_environment(SceneGraph([model.obj], provenance=graph.provenance))
    return builder.xml_bytes()


def fix_unsupported_bodies(xml_path: Path, start: dict[str, str], seconds: float = 1.0,
                           max_move: float = 0.01, pads: bool = True) -> list[str]:
    """Simulate the scene for ``seconds``: a free body that moves more than ``max_move``
    has nothing under it in the reconstruction (its support was not mapped, or it leans on
    a hull it does not touch). With ``pads`` it gets a support pad under its footprint
    (``support_pad``) and stays free if it then rests; otherwise it stays fixed at its
    position ``start`` (before lifting). Returns the names of the bodies made fixed."""
    import mujoco

    root = ET.parse(xml_path).getroot()
    free = {b.get("name"): b for b in root.iter("body") if b.find("freejoint") is not None}
    if not free:
        return []
    from .robot_checks import free_bodies, gravity_up, settle_moves

    def unsettled() -> list[str]:
        model = mujoco.MjModel.from_xml_path(str(xml_path))
        moved = dict(zip((model.body(b).name for b in free_bodies(model)),
                         settle_moves(model, seconds)))
        return [name for name in free if not moved[name] <= max_move]

    unsupported = unsettled()
    if unsupported and pads:
        model = mujoco.MjModel.from_xml_path(str(xml_path))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        up = gravity_up(model)
        world, custom = root.find("worldbody"), root.find("custom")
        for name in unsupported:
            pad = support_pad(model, data, name, up)
            ET.SubElement(world, "geom", name=f"support_{name}", type="box", group="3",
                          rgba="0.5 0.5 0.5 0", **pad)
            ET.SubElement(custom, "text", name=f"support:{name}",
                          data="inferred pad: nothing mapped under it")
        _write_tree(root, xml_path)
        still = set(unsettled())
        for name in unsupported:
            if name not in still:
                continue
            world.remove(next(g for g in world.iter("geom") if g.get("name") == f"support_{name}"))
            custom.remove(next(t for t in custom.iter("text")
                               if t.get("name") == f"support:{name}"))
        unsupported = [n for n in unsupported if n in still]
    for name in unsupported:
        free[name].remove(free[name].find("freejoint"))
        if name in start:
            free[name].set("pos", start[name])
    if unsupported:
        _write_tree(root, xml_path)
    return unsupported


def support_pad(model, data, body: str, up: np.ndarray, thickness: float = 0.01
                ) -> dict[str, str]:
    """MJCF attributes of a box under ``body``'s footprint (its geoms' bounds across
    ``up``), its top at the body's lowest point."""
    import mujoco

    b = model.body(body).id
    corners = []
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    for g in range(model.ngeom):
        if int(model.geom_bodyid[g]) != b:
            continue
        mesh = int(model.geom_dataid[g])
        if int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_MESH) and mesh >= 0:
            start, n = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
            local = model.mesh_vert[start:start + n]  # the vertices: a hull's box is looser
        else:
            local = model.geom_aabb[g][:3] + signs * model.geom_aabb[g][3:]
        corners.append(data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T)
    pts = np.concatenate(corners)
    u = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(up, u)
    pu, pv, pz = pts @ u, pts @ v, pts @ up
    mid = (pu.max() + pu.min()) / 2 * u + (pv.max() + pv.min()) / 2 * v
    center = mid + (pz.min() - thickness / 2) * up
    half = [(pu.max() - pu.min()) / 2, (pv.max() - pv.min()) / 2, thickness / 2]
    return {"pos": fmt_numbers(center), "size": fmt_numbers(half),
            "xyaxes": fmt_numbers([*u, *v])}


def _finish(xml_path: Path, config: MujocoExporterConfig) -> None:
    """Free bodies lifted clear and kept free only where they rest, actuators added, the
    file loaded once by MuJoCo."""
    fix_unsupported_bodies(xml_path, lift_free_bodies(xml_path), pads=config.support_pads)
    if config.actuators != "none":
        add_scene_actuators(xml_path, config.actuators, config.actuator_hz)
    if config.check_load:
        _check_loads(xml_path)


def _write_tree(root: ET.Element, path: Path) -> None:
    ET.indent(root)
    atomic.write_bytes(path, ET.tostring(root, encoding="utf-8", xml_declaration=True))


def lift_free_bodies(xml_path: Path, max_lift: float = 0.06, max_rounds: int = 8,
                     clearance: float = 1e-3) -> dict[str, str]:
    """Raise each freejoint body (along -gravity) until it penetrates nothing: meshes
    rebuilt from points overlap their support by millimetres, and an overlap at the start
    makes MuJoCo shoot the object away. A body that would rise more than ``max_lift`` sits
    inside another's convex hull (a bottle in a cabinet: MuJoCo collides meshes as hulls)
    and stays fixed where it was. Returns every free body's position before lifting."""
    import mujoco

    root = ET.parse(xml_path).getroot()
    free = {b.get("name"): b for b in root.iter("body") if b.find("freejoint") is not None}
    if not free:
        return {}
    gravity = np.array(root.find("option").get("gravity", "0 0 -9.81").split(), float)
    up = -gravity / (np.linalg.norm(gravity) or 1.0)
    start = {name: b.get("pos") for name, b in free.items()}
    lifted = dict.fromkeys(free, 0.0)
    for _ in range(max_rounds):
        model = mujoco.MjModel.from_xml_path(str(xml_path))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        depth = dict.fromkeys(free, 0.0)
        for i in range(data.ncon):
            c = data.contact[i]
            if c.dist >= -1e-4:
                continue
            for geom in (c.geom1, c.geom2):
                name = model.body(int(model.geom_bodyid[geom])).name
                if name in depth:
                    depth[name] = max(depth[name], -float(c.dist))
        if not any(depth.values()):
            break
        for name, d in depth.items():
            if d <= 0:
                continue
            body = free[name]
            lifted[name] += d + clearance
            if lifted[name] > max_lift:  # inside another's hull: not free after all
                body.remove(body.find("freejoint"))
                body.set("pos", start[name])
                del free[name]
            else:
                body.set("pos", fmt_numbers(np.array(body.get("pos").split(), float)
                                            + up * (d + clearance)))
        _write_tree(root, xml_path)
    return start


def add_scene_actuators(xml_path: Path, kind: str, hz: float) -> None:
    """``act_<joint>`` actuators on every hinge and slide joint (``actuation_check``)."""
    import mujoco

    from .actuation_check import add_actuators

    root = ET.parse(xml_path).getroot()
    add_actuators(root, mujoco.MjModel.from_xml_path(str(xml_path)), kind, hz, "act_")
    _write_tree(root, xml_path)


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
        c = self.config
        if c.actuators not in ACTUATOR_KINDS:
            raise ValueError(f"exporter.mujoco.actuators must be one of {ACTUATOR_KINDS}, "
                             f"got {c.actuators!r}")
        check_collision(c, "mujoco")
        if c.actuator_hz <= 0 or c.movable_max_kg < 0 or c.movable_max_extent_m < 0:
            raise ValueError("exporter.mujoco.actuator_hz must be > 0 and movable_max_kg, "
                             "movable_max_extent_m >= 0")
        self.folder = safe_folder(c.folder, "mujoco")

    def export(self, graph: SceneGraph, out_dir: Path) -> list[Path]:
        models = build_models(graph, self.config)
        pieces = collision_pieces(models, self.config)
        xml, meshes = build_scene(graph, self.config, models, pieces)
        objects = {f"{OBJECT_DIR}/{m.name}.xml": object_scene(graph, m, self.config, pieces)
                   for m in models}
        final = Path(out_dir) / self.folder
        with atomic.atomic_dir(final) as tmp:
            for filename, data in meshes.items():
                atomic.write_bytes(tmp / MESH_DIR / filename, data)
            for rel, data in {SCENE_FILE: xml, **objects}.items():
                atomic.write_bytes(tmp / rel, data)
                _finish(tmp / rel, self.config)
        return [final / SCENE_FILE, *(final / rel for rel in objects),
                *(final / MESH_DIR / f for f in sorted(meshes))]


def register(registry) -> None:
    registry.register(
        kind="exporter",
        name="mujoco",
        factory=MujocoExporter,
        config=MujocoExporterConfig,
        description="MuJoCo MJCF folder (scene.xml + marching-cubes meshes): hinge/slide "
                    "joints, mesh inertials, material-derived contact parameters",
    )
