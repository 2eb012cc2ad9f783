"""Articulated assets from URDF files (habitat-sim, PartNet-Mobility) as ``AssetSpec``.

The file is checked first with lxml (line numbers for every error a user can make: bad
XML, unknown links, zero axes, missing meshes), because yourdfpy, which then reads the
model, silently recovers from broken XML and keeps no lines. Links joined by fixed joints
become one part; meshes are loaded with trimesh at their visual origin and scale.

The parts are closed, oriented and centred by ``asset_frame.build_asset`` (shared with
``mjcf_asset.py``), labelled and given default materials by ``asset_labels.py``.
"""

from __future__ import annotations

import io
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from physgraph_core.errors import InputError
from physgraph_core.types import JointType
from .asset_frame import LoadedAsset, RawJoint, RawPart, build_asset
from .asset_labels import default_material, part_label
from .assets import RGB, AssetSpec

DEFAULT_RGB: RGB = (0.6, 0.6, 0.6)

_URDF_JOINTS = {"revolute", "continuous", "prismatic", "fixed"}
_GLTF = (".glb", ".gltf")
_VECTOR_ATTRS = ("xyz", "rpy", "scale", "size", "rgba")


def mesh_color(mesh: trimesh.Trimesh, fallback: RGB = DEFAULT_RGB) -> RGB:
    """One RGB for a mesh (rendering is flat): base colour x mean texture colour.

    The texture mean is over the surface (seeded area samples looked up at their UVs),
    not over the image, since texture atlases hold unused or foreign regions.
    """
    visual = mesh.visual
    if isinstance(visual, trimesh.visual.ColorVisuals):
        if visual.kind is None:
            return fallback
        fc = np.asarray(visual.face_colors, dtype=np.float64)[:, :3] / 255.0
        w = mesh.area_faces
        return _rgb((fc * w[:, None]).sum(0) / w.sum() if w.sum() > 0 else fc.mean(0))
    if not isinstance(visual, trimesh.visual.TextureVisuals):
        return fallback
    mat = visual.material
    if isinstance(mat, trimesh.visual.material.PBRMaterial):
        factor, image = mat.baseColorFactor, mat.baseColorTexture
    else:
        factor, image = getattr(mat, "diffuse", None), getattr(mat, "image", None)
    base = np.ones(3)
    if factor is not None:
        arr = np.asarray(factor)
        base = arr[:3].astype(np.float64) / (255.0 if arr.dtype.kind in "ui" else 1.0)
    uv = visual.uv
    if image is not None and uv is not None and len(uv) == len(mesh.vertices) \
            and len(mesh.faces) and mesh.area > 0:
        pts, fidx = trimesh.sample.sample_surface(mesh, 2000, seed=0)
        bary = trimesh.triangles.points_to_barycentric(mesh.triangles[fidx], pts)
        corner_uv = np.asarray(uv, dtype=np.float64)[mesh.faces[fidx]]
        uvs = np.einsum("ij,ijk->ik", bary, corner_uv)
        tex = trimesh.visual.color.uv_to_color(uvs, image)[:, :3].mean(0) / 255.0
        base = base * tex
    elif factor is None:
        return fallback
    return _rgb(base)


def _rgb(c: np.ndarray) -> RGB:
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return (float(c[0]), float(c[1]), float(c[2]))


def _plain(mesh: trimesh.Trimesh, transform: np.ndarray) -> trimesh.Trimesh:
    """Geometry only (colour is kept separately), moved by ``transform``."""
    out = trimesh.Trimesh(vertices=np.asarray(mesh.vertices, dtype=np.float64),
                          faces=np.asarray(mesh.faces), process=False)
    out.apply_transform(transform)
    return out


def _line(elem: Any) -> int | None:
    return getattr(elem, "sourceline", None)


def _floats(elem: Any, attr: str, n: int, default: str, path: Path) -> np.ndarray:
    """``n`` numbers from an attribute (commas allowed, as habitat-sim allows them)."""
    text = elem.get(attr, default)
    try:
        vals = [float(t) for t in text.replace(",", " ").split()]
    except ValueError:
        vals = []
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise InputError(f"line {_line(elem)}: <{elem.tag}> {attr}={text!r} is not {n} "
                         "numbers", path=path, field=attr)
    return np.array(vals)


def resolve_mesh(filename: str, urdf_dir: Path) -> Path:
    """A mesh reference as a path: relative to the URDF, ``file://`` or ``package://``
    (the package folder is looked for among the URDF folder's parents)."""
    if filename.startswith("file://"):
        return Path(filename[7:])
    if filename.startswith("package://"):
        pkg, _, rest = filename[10:].partition("/")
        for d in [urdf_dir, *urdf_dir.parents]:
            if d.name == pkg:
                return d / rest
            if (d / pkg).is_dir():
                return d / pkg / rest
        return urdf_dir / rest
    p = Path(filename)
    return p if p.is_absolute() else urdf_dir / p


def _prevalidate(path: Path) -> tuple[str, bytes]:
    """Check the URDF with line numbers; returns the root link and the XML for yourdfpy."""
    from lxml import etree

    try:
        tree = etree.parse(str(path), etree.XMLParser(remove_comments=True))
    except etree.XMLSyntaxError as e:
        raise InputError(f"line {e.lineno}: URDF is not valid XML: {e.msg}",
                         path=path) from e
    except OSError as e:
        raise InputError(f"cannot read URDF: {e}", path=path) from e
    root = tree.getroot()
    if root.tag != "robot":
        raise InputError(f"line {_line(root)}: root element is <{root.tag}>, not <robot>",
                         path=path)
    links: dict[str, Any] = {}
    for el in root.findall("link"):
        name = el.get("name")
        if not name:
            raise InputError(f"line {_line(el)}: <link> without a name", path=path)
        if name in links:
            raise InputError(f"line {_line(el)}: link {name!r} defined twice", path=path)
        links[name] = el
        for vis in el.findall("visual"):
            for org in vis.findall("origin"):
                _floats(org, "xyz", 3, "0 0 0", path)
                _floats(org, "rpy", 3, "0 0 0", path)
            mesh = vis.find("geometry/mesh")
            if mesh is not None:
                fn = mesh.get("filename")
                if not fn:
                    raise InputError(f"line {_line(mesh)}: <mesh> without a filename",
                                     path=path)
                if mesh.get("scale") is not None:
                    _floats(mesh, "scale", 3, "1 1 1", path)
                target = resolve_mesh(fn, path.parent)
                if not target.is_file():
                    raise InputError(f"line {_line(mesh)}: mesh file {fn!r} not found "
                                     f"(looked for {target})", path=path, field="filename")
    if not links:
        raise InputError("URDF has no links", path=path)
    joints: dict[str, Any] = {}
    parent_of: dict[str, str] = {}
    for el in root.findall("joint"):
        name, jtype, ln = el.get("name"), el.get("type"), _line(el)
        if not name:
            raise InputError(f"line {ln}: <joint> without a name", path=path)
        if name in joints:
            raise InputError(f"line {ln}: joint {name!r} defined twice", path=path)
        joints[name] = el
        if jtype not in _URDF_JOINTS:
            raise InputError(f"line {ln}: joint {name!r} has type {jtype!r}; supported: "
                             f"{', '.join(sorted(_URDF_JOINTS))}", path=path, field="type")
        ends = {}
        for role in ("parent", "child"):
            e = el.find(role)
            link = None if e is None else e.get("link")
            if link is None:
                raise InputError(f"line {ln}: joint {name!r} has no <{role} link=...>",
                                 path=path, field=role)
            if link not in links:
                raise InputError(f"line {_line(e)}: joint {name!r} {role} link {link!r} "
                                 "does not exist", path=path, field=role)
            ends[role] = link
        if ends["child"] in parent_of:
            raise InputError(f"line {ln}: link {ends['child']!r} is the child of two "
                             "joints", path=path, field="child")
        parent_of[ends["child"]] = ends["parent"]
        for org in el.findall("origin"):
            _floats(org, "xyz", 3, "0 0 0", path)
            _floats(org, "rpy", 3, "0 0 0", path)
        if jtype != "fixed":
            ax = el.find("axis")
            axis = np.array([1.0, 0, 0]) if ax is None else _floats(ax, "xyz", 3, "1 0 0",
                                                                     path)
            if np.linalg.norm(axis) < 1e-9:
                raise InputError(f"line {_line(ax)}: joint {name!r} has a zero axis",
                                 path=path, field="axis")
        if jtype in ("revolute", "prismatic"):
            lim = el.find("limit")
            if lim is None:
                raise InputError(f"line {ln}: {jtype} joint {name!r} has no <limit>",
                                 path=path, field="limit")
            lo = _floats(lim, "lower", 1, "0", path)[0]
            hi = _floats(lim, "upper", 1, "0", path)[0]
            if lo > hi:
                raise InputError(f"line {_line(lim)}: joint {name!r} has lower {lo} > "
                                 f"upper {hi}", path=path, field="limit")
    roots = [n for n in links if n not in parent_of]
    if len(roots) != 1:
        raise InputError(f"URDF must have one root link, found {roots or 'none (a cycle)'}",
                         path=path)
    for n in links:  # every link must reach the root
        seen, cur = set(), n
        while cur in parent_of:
            if cur in seen:
                raise InputError(f"line {_line(links[n])}: links form a cycle through "
                                 f"{n!r}", path=path)
            seen.add(cur)
            cur = parent_of[cur]
    # habitat-sim accepts "1, 1, 1" (commas) in vectors; yourdfpy does not.
    for el in root.iter():
        for attr in _VECTOR_ATTRS:
            if el.get(attr) is not None:
                el.set(attr, el.get(attr).replace(",", " "))
    return roots[0], etree.tostring(tree)


def _semantics(urdf_dir: Path) -> dict[str, str]:
    """PartNet-Mobility ``semantics.txt``: link name -> semantic label."""
    f = urdf_dir / "semantics.txt"
    out: dict[str, str] = {}
    if f.is_file():
        for line in f.read_text().splitlines():
            tok = line.split()
            if len(tok) >= 3:
                out[tok[0]] = tok[-1]
    return out


def _asset_label(robot_name: str, path: Path) -> str:
    """PartNet ``meta.json`` category, else the robot name, else the file stem."""
    meta = path.parent / "meta.json"
    if meta.is_file():
        import json

        try:
            cat = json.loads(meta.read_text()).get("model_cat")
        except (ValueError, AttributeError):
            cat = None
        if isinstance(cat, str) and cat:
            return cat.lower()
    name = (robot_name or "").strip().lower()
    if name and not name.startswith("partnet_"):
        return re.sub(r"[^a-z0-9]+", "_", name).strip("_")
    return path.stem.lower()


def _visual_meshes(vis: Any, link_frame: np.ndarray, urdf_dir: Path, path: Path,
                   cache: dict[Path, trimesh.Scene]) -> tuple[list[trimesh.Trimesh],
                                                              list[RGB]]:
    """One URDF <visual> (yourdfpy) as meshes in the file frame, and their colours;
    a mesh's own material wins over the URDF <material> colour."""
    origin = vis.origin if vis.origin is not None else np.eye(4)
    geo = vis.geometry
    urdf_rgb = DEFAULT_RGB
    mat = vis.material
    if mat is not None and mat.color is not None and mat.color.rgba is not None:
        urdf_rgb = _rgb(np.asarray(mat.color.rgba)[:3])
    base = link_frame @ origin
    if geo.mesh is not None:
        target = resolve_mesh(geo.mesh.filename, urdf_dir)
        scene = cache.get(target)
        if scene is None:
            try:
                scene = trimesh.load(str(target), force="scene")
            except Exception as e:  # trimesh raises many kinds on a corrupt file
                raise InputError(f"cannot load mesh {geo.mesh.filename!r}: {e}",
                                 path=path, field="filename") from e
            cache[target] = scene
        scale = np.ones(3) if geo.mesh.scale is None else np.broadcast_to(
            np.asarray(geo.mesh.scale, dtype=np.float64), (3,))
        tf = base @ np.diag([*scale, 1.0])
        meshes, colors = [], []
        for node in scene.graph.nodes_geometry:
            node_tf, gname = scene.graph[node]
            g = scene.geometry[gname]
            if not isinstance(g, trimesh.Trimesh) or not len(g.faces):
                continue
            meshes.append(_plain(g, tf @ node_tf))
            colors.append(mesh_color(g, urdf_rgb))
        return meshes, colors
    if geo.box is not None:
        m = trimesh.creation.box(extents=np.asarray(geo.box.size, dtype=np.float64))
    elif geo.cylinder is not None:
        m = trimesh.creation.cylinder(radius=geo.cylinder.radius,
                                      height=geo.cylinder.length, sections=32)
    elif geo.sphere is not None:
        m = trimesh.creation.icosphere(subdivisions=3, radius=geo.sphere.radius)
    else:
        return [], []
    m.apply_transform(base)
    return [m], [urdf_rgb]


def load_urdf_details(path: str | Path, label: str | None = None,
                      materials: dict[str, str] | None = None, up: str = "auto", *,
                      scale: float = 1.0) -> LoadedAsset:
    """``load_urdf_asset`` plus how each part and joint maps back to the file."""
    import yourdfpy

    path = Path(path)
    if not path.is_file():
        raise InputError("URDF file not found", path=path)
    if up not in ("auto", "y", "z"):
        raise ValueError(f"up must be 'auto', 'y' or 'z', got {up!r}")
    if not (scale > 0 and math.isfinite(scale)):
        raise ValueError(f"scale must be positive, got {scale}")
    root, xml = _prevalidate(path)
    try:
        robot = yourdfpy.URDF.load(io.BytesIO(xml), mesh_dir=str(path.parent),
                                   build_scene_graph=False, load_meshes=False,
                                   build_collision_scene_graph=False,
                                   load_collision_meshes=False).robot
    except Exception as e:  # yourdfpy raises assorted errors; the pre-pass found none
        raise InputError(f"cannot read URDF: {e}", path=path) from e

    links = {lk.name: lk for lk in robot.links}
    materials_by_name = {m.name: m for m in robot.materials if m.name}
    kids: dict[str, list[Any]] = {}
    for j in robot.joints:
        kids.setdefault(j.parent, []).append(j)

    # Link frames at zero configuration, breadth first from the root.
    frames: dict[str, np.ndarray] = {root: np.eye(4)}
    order, via = [root], {root: None}
    for name in order:
        for j in kids.get(name, []):
            org = j.origin if j.origin is not None else np.eye(4)
            frames[j.child] = frames[name] @ org
            via[j.child] = j
            order.append(j.child)

    # Groups: a non-fixed joint starts a group; fixed-joint children join their parent's.
    group_of: dict[str, int] = {}
    groups: list[list[str]] = []
    for name in order:
        j = via[name]
        if j is None or j.type != "fixed":
            group_of[name] = len(groups)
            groups.append([name])
        else:
            group_of[name] = group_of[j.parent]
            groups[group_of[name]].append(name)

    semantics = _semantics(path.parent)
    cache: dict[Path, trimesh.Scene] = {}
    data = []
    for members in groups:
        meshes, colors, masses = [], [], []
        for name in members:
            lk = links[name]
            for vis in lk.visuals:
                if vis.material is not None and vis.material.color is None \
                        and vis.material.name in materials_by_name:
                    vis.material = materials_by_name[vis.material.name]
                ms, cs = _visual_meshes(vis, frames[name], path.parent, path, cache)
                meshes += ms
                colors += cs
            if lk.inertial is not None and lk.inertial.mass is not None:
                masses.append(float(lk.inertial.mass))
        rep = next((n for n in members if links[n].visuals), members[0])
        data.append((members, rep, meshes, colors, sum(masses) if masses else None))

    # Keep groups with geometry in their subtree; the mesh-less root is the asset frame.
    has_geo = [bool(d[2]) for d in data]
    for gi in reversed(range(len(groups))):
        j = via[groups[gi][0]]
        if j is not None and has_geo[gi]:
            has_geo[group_of[j.parent]] = True
    index: dict[int, int] = {}
    parts: list[RawPart] = []
    for gi, (members, rep, meshes, colors, mass) in enumerate(data):
        j = via[members[0]]
        if not has_geo[gi] or (j is None and not meshes):
            continue
        raw_joint = None
        parent = None
        if j is not None:
            pg = group_of[j.parent]
            parent = index.get(pg)
            pf = frames[j.parent] @ (j.origin if j.origin is not None else np.eye(4))
            axis = pf[:3, :3] @ np.asarray(j.axis, dtype=np.float64)
            lim = (-math.pi, math.pi)
            if j.type != "continuous":  # missing lower / upper: 0, as the URDF spec says
                lim = (float(j.limit.lower or 0.0), float(j.limit.upper or 0.0))
            jtype: JointType = "prismatic" if j.type == "prismatic" else "revolute"
            raw_joint = RawJoint(j.name, jtype, axis / np.linalg.norm(axis),
                                 pf[:3, 3].copy(), lim)
        index[gi] = len(parts)
        parts.append(RawPart(rep, part_label(rep, semantics.get(rep)), frames[rep].copy(),
                             meshes, colors, mass, parent, raw_joint, list(members)))

    if up == "auto":
        gltf = [p for p in cache if p.suffix.lower() in _GLTF]
        up = "y" if gltf and len(gltf) == len(cache) else "z"
    # Y-up files (glTF meshes, habitat-sim) face +z; Z-up (ROS) files: -y as ours.
    up_vec = np.array([0.0, 1.0, 0.0]) if up == "y" else np.array([0.0, 0.0, 1.0])
    front = np.array([0.0, 0.0, 1.0]) if up == "y" else np.array([0.0, -1.0, 0.0])
    name = label or _asset_label(robot.name, path)
    return build_asset(parts, label=name, up=up_vec, default_front=front,
                       source=f"urdf:{path}", path=path, materials=materials, scale=scale)


def load_urdf_asset(path: str | Path, label: str | None = None,
                    materials: dict[str, str] | None = None, up: str = "auto", *,
                    scale: float = 1.0) -> AssetSpec:
    """An articulated asset from a URDF, in the project's asset frame (z up, front -y,
    bottom at z = 0, centred), at its closed configuration.

    ``label``: the asset's label (default: PartNet category, robot name or file stem);
    ``materials``: part label -> material short name, over the defaults; ``up``: the
    file's up axis, "auto" = y when all meshes are glTF (habitat-sim), else z (URDF);
    ``scale``: multiplies lengths (PartNet-Mobility objects are in normalised units).
    ``frame_from_file`` on the result maps file coordinates to the asset frame.
    """
    return load_urdf_details(path, label, materials, up, scale=scale).asset


__all__ = ["LoadedAsset", "RawJoint", "RawPart", "build_asset", "default_material",
           "load_urdf_asset", "load_urdf_details", "mesh_color", "part_label",
           "resolve_mesh"]
