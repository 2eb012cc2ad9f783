"""Articulated assets from URDF files (habitat-sim, PartNet-Mobility) as ``AssetSpec``.

The file is checked first with lxml (line numbers for every error a user can make: bad
XML, unknown links, zero axes, missing meshes), because yourdfpy, which then reads the
model, silently recovers from broken XML and keeps no lines. Links joined by fixed joints
become one part; meshes are loaded with trimesh at their visual origin and scale.

The normalisation, closed-state, label and material rules here are shared with
``mjcf_asset.py`` through ``RawPart`` / ``build_asset``:

* closed state: the file's zero configuration when it lies within a joint's limits, else
  the limit at which the moving subtree sits closest to the part it rides on (the
  PartNet bottle cap is modelled lifted, outside its own range); that state is baked into
  the meshes so the asset's zero configuration is closed, and a joint whose whole range
  is negative has its axis flipped so positive values open;
* frame: z up, front facing -y, centred in x and y, bottom at z = 0. Axes come from the
  frame of the largest part (its link or body frame), so small rounding in the files'
  rpy (habitat writes 1.565 for pi/2) does not tilt the asset; up is the axis of that
  frame nearest the file's up; front is the horizontal axis the joints open towards.
"""

from __future__ import annotations

import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from ..errors import InputError
from ..types import JointType
from .assets import RGB, AssetSpec, JointSpec, PartSpec
from .materials import FREECAD_ROWS

DEFAULT_RGB: RGB = (0.6, 0.6, 0.6)
KNOWN_MATERIALS = frozenset([*FREECAD_ROWS, "ceramic"])

# Functional part words, in priority order: "top_door" is a door, "drawer1_bottom" a drawer.
PART_WORDS = ("door", "drawer", "lid", "cap", "handle", "knob", "button", "switch", "wheel",
              "shelf", "seat", "leg", "frame", "body", "base", "top")
_SYNONYMS = {"cap": "lid", "base": "body"}

# Default material by asset label, then part label ("*": any part); MATERIAL_BY_PART
# applies to assets not listed. Habitat masses are annotated, so these drive only the
# physical constants, not those assets' ground-truth mass.
MATERIAL_BY_ASSET: dict[str, dict[str, str]] = {
    "fridge": {"*": "steel"},  # sheet-steel body and doors
    "refrigerator": {"*": "steel"},
    "kitchen_counter": {"handle": "steel", "*": "wood"},
    "cabinet": {"handle": "steel", "*": "wood"},
    "door": {"handle": "steel", "knob": "steel", "*": "wood"},
    "bottle": {"lid": "polypropylene", "*": "glass"},  # amber glass bottle, PP cap
}
MATERIAL_BY_PART: dict[str, str] = {"lid": "polypropylene", "handle": "steel",
                                    "knob": "plastic", "button": "plastic",
                                    "switch": "plastic", "wheel": "plastic"}
FALLBACK_MATERIAL = "wood"

_URDF_JOINTS = {"revolute", "continuous", "prismatic", "fixed"}
_GLTF = (".glb", ".gltf")
_VECTOR_ATTRS = ("xyz", "rpy", "scale", "size", "rgba")


# --- shared intermediate form ---------------------------------------------------------


@dataclass
class RawJoint:
    """A 1-DoF joint in the file frame at the file's zero configuration."""

    name: str
    type: JointType
    axis: np.ndarray
    origin: np.ndarray
    limits: tuple[float, float]  # file values (radians or file length units)


@dataclass
class RawPart:
    """A part as read from a file, everything in the file frame (zero configuration)."""

    name: str  # link / body whose geometry it carries (first of a merged group)
    label: str
    frame: np.ndarray  # 4x4 pose of that link / body frame
    meshes: list[trimesh.Trimesh]
    colors: list[RGB]
    mass_kg: float | None
    parent: int | None  # index of an earlier part, None: the asset frame
    joint: RawJoint | None = None
    links: list[str] = field(default_factory=list)  # all links / bodies merged into it


@dataclass
class LoadedAsset:
    """An asset and how it maps back to its file.

    ``frame_from_file`` takes file coordinates to asset coordinates (rotation, uniform
    ``scale``, translation). For part ``k`` with a joint named ``joint_names[k]``, a
    file joint value is ``file_values[name] + joint_signs[name] * q`` for asset value
    ``q`` (prismatic values also divided by ``scale``).
    """

    asset: AssetSpec
    frame_from_file: np.ndarray
    part_names: list[str]
    joint_names: list[str | None]
    file_values: dict[str, float]
    joint_signs: dict[str, float]
    scale: float = 1.0


def part_label(name: str, semantic: str | None = None) -> str:
    """A functional label from a link name or PartNet semantic ("rotation_lid" -> "lid").

    The highest-priority word of ``PART_WORDS`` among the name's alphabetic tokens wins;
    else the last token ("link_0_helper" -> "helper").
    """
    text = (semantic or name).lower()
    tokens = [t for t in re.split(r"[^a-z]+", text) if t]
    for word in PART_WORDS:
        if word in tokens:
            return _SYNONYMS.get(word, word)
    return tokens[-1] if tokens else "part"


def default_material(asset_label: str, label: str) -> str:
    """The default material short name for a part (see ``MATERIAL_BY_ASSET``)."""
    table = MATERIAL_BY_ASSET.get(asset_label)
    if table is not None:
        return table.get(label, table.get("*", FALLBACK_MATERIAL))
    return MATERIAL_BY_PART.get(label, FALLBACK_MATERIAL)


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


# --- normalisation (shared with mjcf_asset) ----------------------------------------------


def _children(parts: list[RawPart]) -> list[list[int]]:
    kids: list[list[int]] = [[] for _ in parts]
    for k, p in enumerate(parts):
        if p.parent is not None:
            kids[p.parent].append(k)
    return kids


def _subtree(k: int, kids: list[list[int]]) -> list[int]:
    out, todo = [], [k]
    while todo:
        i = todo.pop()
        out.append(i)
        todo.extend(kids[i])
    return out


def _centroid(meshes: list[trimesh.Trimesh]) -> np.ndarray | None:
    """Area-weighted surface centroid (open meshes have no volume centroid)."""
    meshes = [m for m in meshes if len(m.faces)]
    if not meshes:
        return None
    w = np.concatenate([m.area_faces for m in meshes])
    c = np.concatenate([m.triangles_center for m in meshes])
    if w.sum() <= 0:
        return c.mean(0)
    return (c * w[:, None]).sum(0) / w.sum()


def _meshed_ancestor(parts: list[RawPart], k: int) -> int | None:
    p = parts[k].parent
    while p is not None and not parts[p].meshes:
        p = parts[p].parent
    return p


def _raw_motion(j: RawJoint, value: float) -> np.ndarray:
    return JointSpec(j.type, j.axis, j.origin, j.limits).motion(value)


def _bake(parts: list[RawPart], k: int, motion: np.ndarray, kids: list[list[int]]) -> None:
    """Move part ``k``'s subtree by ``motion`` (its own joint stays with the parent)."""
    for i in _subtree(k, kids):
        p = parts[i]
        p.meshes = [m.copy().apply_transform(motion) for m in p.meshes]
        p.frame = motion @ p.frame
        if i != k and p.joint is not None:
            j = p.joint
            p.joint = RawJoint(j.name, j.type, motion[:3, :3] @ j.axis,
                               motion[:3, :3] @ j.origin + motion[:3, 3], j.limits)


def _close_joints(parts: list[RawPart], kids: list[list[int]]) -> tuple[dict[str, float],
                                                                         dict[str, float]]:
    """Bake each joint's closed state into the geometry; limits become asset values
    (positive opens). Returns file value at asset zero and sign, by joint name."""
    values: dict[str, float] = {}
    signs: dict[str, float] = {}
    for k, p in enumerate(parts):
        j = p.joint
        if j is None:
            continue
        lo, hi = j.limits
        closed = 0.0
        if not lo <= 0.0 <= hi:
            closed = min((lo, hi), key=abs)
            anc = _meshed_ancestor(parts, k)
            sub = [m for i in _subtree(k, kids) for m in parts[i].meshes]
            if anc is not None and sub:
                target = _centroid(parts[anc].meshes)
                dist = {}
                for v in (lo, hi):
                    mot = _raw_motion(j, v)
                    c = _centroid([m.copy().apply_transform(mot) for m in sub])
                    dist[v] = float(np.linalg.norm(c - target))
                closed = min((lo, hi), key=lambda v: (dist[v], abs(v)))
            _bake(parts, k, _raw_motion(j, closed), kids)
        rlo, rhi = lo - closed, hi - closed
        sign = 1.0
        if rhi <= 0.0 and rlo < 0.0:
            sign, rlo, rhi = -1.0, -rhi, -rlo
        p.joint = RawJoint(j.name, j.type, sign * j.axis, j.origin, (rlo + 0.0, rhi + 0.0))
        values[j.name], signs[j.name] = closed, sign
    return values, signs


def _front_cue(parts: list[RawPart], kids: list[list[int]], up: np.ndarray) -> np.ndarray:
    """Sum of the horizontal directions the joints open towards (closed -> open).

    Drawers: their slide axis. Hinged doors: the start velocity of the door's centroid.
    A panel sliding sideways in its own plane (sliding cabinet doors) says nothing by its
    motion; it counts for the side of the parent it sits on. Joints that can move both
    ways from closed (a continuous cap) or move vertically are skipped.
    """

    def horizontal(v: np.ndarray) -> np.ndarray:
        return v - (v @ up) * up

    allc = _centroid([m for p in parts for m in p.meshes])
    cue = np.zeros(3)
    for k, p in enumerate(parts):
        j = p.joint
        if j is None or j.limits[0] < 0.0 or j.limits[1] <= 0.0:
            continue
        sub = [m for i in _subtree(k, kids) for m in parts[i].meshes]
        c = _centroid(sub)
        if c is None:
            continue
        if j.type == "prismatic":
            a = horizontal(j.axis)
            if np.linalg.norm(a) < 0.7:
                continue
            a /= np.linalg.norm(a)
            b = np.cross(up, a)
            verts = np.concatenate([m.vertices for m in sub])
            ext_a, ext_b = np.ptp(verts @ a), np.ptp(verts @ b)
            if ext_b < 0.3 * ext_a:  # a panel sliding in its own plane
                anc = _meshed_ancestor(parts, k)
                ref = _centroid(parts[anc].meshes) if anc is not None else allc
                s = float(np.sign(b @ (c - ref)))
                cue += s * b
            else:
                cue += a
        else:
            v = np.cross(j.axis, c - j.origin)
            vh = horizontal(v)
            n, nh = float(np.linalg.norm(v)), float(np.linalg.norm(vh))
            if n < 1e-9 or nh < 0.5 * n:
                continue
            cue += vh / nh
    return horizontal(cue)


def build_asset(parts: list[RawPart], *, label: str, up: np.ndarray,
                default_front: np.ndarray, source: str, path: Path,
                materials: dict[str, str] | None = None, scale: float = 1.0) -> LoadedAsset:
    """Close, orient, centre and label ``parts`` (file frame) into an ``AssetSpec``."""
    if not any(p.meshes for p in parts):
        raise InputError("asset has no visual geometry", path=path)
    for k, p in enumerate(parts):
        if p.parent is not None and p.parent >= k:
            raise ValueError("parts must come parent first")
    materials = dict(materials or {})
    for lab, mat in materials.items():
        if mat not in KNOWN_MATERIALS:
            raise InputError(f"unknown material {mat!r} for part label {lab!r}; known: "
                             f"{', '.join(sorted(KNOWN_MATERIALS))}", path=path,
                             field="materials")
    kids = _children(parts)
    file_values, signs = _close_joints(parts, kids)

    # Axes: those of the largest part's own frame (its extent measured in that frame).
    def extent(p: RawPart) -> float:
        inv = np.linalg.inv(p.frame)
        v = np.concatenate([trimesh.transform_points(m.vertices, inv) for m in p.meshes])
        return float(np.linalg.norm(np.ptp(v, axis=0)))

    ref = max((p for p in parts if p.meshes), key=extent)
    rot = ref.frame[:3, :3] / np.linalg.norm(ref.frame[:3, 0])
    cands = [s * rot[:, i] for i in range(3) for s in (1.0, -1.0)]
    up_a = max(cands, key=lambda c: float(c @ up))
    horiz = [c for c in cands if abs(float(c @ up_a)) < 0.5]
    cue = _front_cue(parts, kids, up_a)
    if np.linalg.norm(cue) < 1e-6:
        cue = default_front - (default_front @ up_a) * up_a
    front = max(horiz, key=lambda c: float(c @ cue))
    y_a = -front
    x_a = np.cross(y_a, up_a)
    rmat = np.stack([x_a, y_a, up_a])  # rows: asset axes in file coordinates
    tf = np.eye(4)
    tf[:3, :3] = scale * rmat
    allv = np.concatenate([trimesh.transform_points(m.vertices, tf)
                           for p in parts for m in p.meshes])
    lo, hi = allv.min(0), allv.max(0)
    tf[:3, 3] = [-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]]

    out: list[PartSpec] = []
    asset_label = label
    for p in parts:
        jspec = None
        if p.joint is not None:
            j = p.joint
            lim = j.limits if j.type == "revolute" else (scale * j.limits[0],
                                                        scale * j.limits[1])
            jspec = JointSpec(j.type, rmat @ j.axis, trimesh.transform_points(
                j.origin[None], tf)[0], (float(lim[0]), float(lim[1])))
        plabel = p.label
        if p.joint is None and p.parent is None and plabel not in PART_WORDS:
            plabel = "body"  # the fixed root: "cabinet", "world", "base_link" ...
        if plabel == "body" and p.joint is not None and p.parent is None \
                and asset_label in PART_WORDS:
            plabel = asset_label  # a hinged "body" that is the object itself: a door slab
        mat = materials.get(plabel, default_material(asset_label, plabel))
        mass = None if p.mass_kg is None else float(p.mass_kg)
        out.append(PartSpec(plabel, [m.copy().apply_transform(tf) for m in p.meshes],
                            list(p.colors), mat, jspec, p.parent, mass))
    asset = AssetSpec(asset_label, out, source=source, frame_from_file=tf.copy())
    return LoadedAsset(asset, tf, [p.name for p in parts],
                       [None if p.joint is None else p.joint.name for p in parts],
                       file_values, signs, scale)


# --- URDF -------------------------------------------------------------------------------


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
