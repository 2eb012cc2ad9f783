"""Articulated assets from MuJoCo MJCF files as ``AssetSpec``, compiled by mujoco itself.

MuJoCo resolves includes, defaults, compiler angle units and mesh files, so the model is
read from ``MjModel`` after ``mj_forward`` at ``qpos0`` (the pose the file describes):
bodies without joints are welded to their parent and merge into its part; each hinge or
slide joint gives a part (a body with several joints gets mesh-less intermediate parts,
one per extra joint, as URDF helper links do); masses are MuJoCo's ``body_mass``.
Closing, orienting (z up is MuJoCo's) and centring follow ``asset_frame.build_asset``,
labels and materials follow ``asset_labels.py``, as for URDF files.

Keyword options serve files written for a simulator scene rather than as one object
(Meta-World's, see ``metaworld.py``): ``exclude_bodies`` leaves out included scene
bodies (a table), ``geom_groups`` keeps only the visible geom groups (collision boxes
sit in group 4, half transparent), ``part_labels`` names parts the body names do not,
``free_lift`` turns a free joint (a loose lid) into a vertical slide, ``texture_colors``
tints colours by their textures' mean and ``scale`` multiplies lengths (masses by its
cube: same density). Their defaults keep the plain behaviour.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from physgraph_core.errors import InputError
from physgraph_core.types import JointType
from .asset_frame import LoadedAsset, RawJoint, RawPart, build_asset
from .asset_labels import part_label
from .assets import RGB, AssetSpec

_DEFAULT_RGBA = np.array([0.5, 0.5, 0.5, 1.0])


def _joint_line(path: Path, name: str | None) -> str:
    """' at line N' for a named joint in the top file, best effort (includes not read)."""
    try:
        from lxml import etree

        tree = etree.parse(str(path))
    except Exception:  # only a hint for the message; mujoco already parsed the file
        return ""
    for el in tree.iter("joint", "freejoint"):
        if el.get("name") == name or (name is None and el.tag == "freejoint"):
            return f" at line {el.sourceline}"
    return ""


def _geom_mesh(model: Any, g: int, path: Path) -> trimesh.Trimesh | None:
    """Geom ``g`` as a mesh in its own frame; None for planes (floors, walls)."""
    import mujoco

    gtype = int(model.geom_type[g])
    size = np.asarray(model.geom_size[g], dtype=np.float64)
    kind = mujoco.mjtGeom
    if gtype == kind.mjGEOM_PLANE:
        return None
    if gtype == kind.mjGEOM_BOX:
        return trimesh.creation.box(extents=2 * size)
    if gtype == kind.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=3, radius=size[0])
    if gtype == kind.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[24, 24])
    if gtype == kind.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=32)
    if gtype == kind.mjGEOM_ELLIPSOID:
        sphere = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
        sphere.apply_transform(np.diag([*size, 1.0]))
        return sphere
    if gtype == kind.mjGEOM_MESH:  # vertices are stored in the geom frame
        mid = int(model.geom_dataid[g])
        va, vn = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
        fa, fn = int(model.mesh_faceadr[mid]), int(model.mesh_facenum[mid])
        return trimesh.Trimesh(vertices=np.asarray(model.mesh_vert[va:va + vn], float),
                               faces=np.asarray(model.mesh_face[fa:fa + fn]), process=False)
    name = model.geom(g).name or f"#{g}"
    raise InputError(f"geom {name!r} has unsupported type {kind(gtype).name}", path=path,
                     field=name)


def _texture_mean(model: Any, mat: int) -> np.ndarray | None:
    """Mean RGB (0..1) of a material's colour texture; None without one."""
    import mujoco

    tex = int(model.mat_texid[mat][int(mujoco.mjtTextureRole.mjTEXROLE_RGB)])
    if tex < 0:
        return None
    nc = int(model.tex_nchannel[tex])
    n = int(model.tex_width[tex]) * int(model.tex_height[tex]) * nc
    adr = int(model.tex_adr[tex])
    px = np.asarray(model.tex_data[adr:adr + n], dtype=np.float64).reshape(-1, nc)
    return px[:, :3].mean(0) / 255.0 if nc >= 3 else np.repeat(px.mean() / 255.0, 3)


def _geom_rgb(model: Any, g: int,
              textures: dict[int, np.ndarray | None] | None = None) -> RGB:
    """geom_rgba, or the material's rgba where the geom keeps the default colour; with
    ``textures`` (a cache: material -> texture mean), times the mean colour of the
    material's texture."""
    rgba = np.asarray(model.geom_rgba[g], dtype=np.float64)
    mat = int(model.geom_matid[g])
    if mat >= 0 and np.allclose(rgba, _DEFAULT_RGBA):
        rgba = np.asarray(model.mat_rgba[mat], dtype=np.float64)
    c = rgba[:3]
    if textures is not None and mat >= 0:
        if mat not in textures:
            textures[mat] = _texture_mean(model, mat)
        mean = textures[mat]
        if mean is not None:
            c = c * mean
    c = np.clip(c, 0.0, 1.0)
    return (float(c[0]), float(c[1]), float(c[2]))


def _excluded(model: Any, names: Collection[str], path: Path) -> set[int]:
    """Ids of the bodies named in ``names`` and of all their descendants."""
    ids = {b for b in range(1, model.nbody) if model.body(b).name in names}
    unknown = set(names) - {model.body(b).name for b in ids}
    if unknown:
        raise InputError(f"bodies to exclude not in the model: {sorted(unknown)}",
                         path=path, field="exclude_bodies")
    for b in range(1, model.nbody):  # parents come before children
        if int(model.body_parentid[b]) in ids:
            ids.add(b)
    return ids


def load_mjcf_details(path: str | Path, label: str | None = None,
                      materials: dict[str, str] | None = None, *, scale: float = 1.0,
                      exclude_bodies: Collection[str] = (),
                      geom_groups: Collection[int] | None = None,
                      part_labels: Mapping[str, str] | None = None,
                      free_lift: float | None = None,
                      texture_colors: bool = False) -> LoadedAsset:
    """``load_mjcf_asset`` plus how each part and joint maps back to the file."""
    import mujoco

    path = Path(path)
    if not path.is_file():
        raise InputError("MJCF file not found", path=path)
    if not (scale > 0 and math.isfinite(scale)):
        raise ValueError(f"scale must be positive, got {scale}")
    if free_lift is not None and not (free_lift > 0 and math.isfinite(free_lift)):
        raise ValueError(f"free_lift must be positive, got {free_lift}")
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as e:
        raise InputError(f"cannot load MJCF: {str(e).strip()}", path=path) from e
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)

    skip = _excluded(model, exclude_bodies, path) if exclude_bodies else set()
    J = mujoco.mjtJoint  # noqa: N806 (the enum)
    for j in range(model.njnt):
        jt = int(model.jnt_type[j])
        if int(model.jnt_bodyid[j]) in skip:
            continue
        if jt == J.mjJNT_FREE and free_lift is not None:
            continue
        if jt in (J.mjJNT_FREE, J.mjJNT_BALL):
            name = model.joint(j).name or None
            body = model.body(int(model.jnt_bodyid[j])).name
            kind = "free" if jt == J.mjJNT_FREE else "ball"
            raise InputError(f"{kind} joint {name or '(unnamed)'!r} on body {body!r}"
                             f"{_joint_line(path, name)} is not supported (only hinge and "
                             "slide joints)", path=path, field=name or kind)

    def frame(b: int) -> np.ndarray:
        f = np.eye(4)
        f[:3, :3] = np.asarray(data.xmat[b]).reshape(3, 3)
        f[:3, 3] = data.xpos[b]
        return f

    # Part 0 is the root: the world body and bodies welded to it; dropped if it has no
    # geometry (then the asset frame is the root).
    root = RawPart("world", "body", np.eye(4), [], [], None, None, None, [])
    parts: list[RawPart] = [root]
    part_of_body: dict[int, int] = {0: 0}  # body -> part that carries its geoms
    for b in range(1, model.nbody):  # MuJoCo orders parents before children
        if b in skip:
            continue
        name = model.body(b).name or f"body{b}"
        attach = part_of_body[int(model.body_parentid[b])]
        nj, adr = int(model.body_jntnum[b]), int(model.body_jntadr[b])
        for i in range(nj):
            j = adr + i
            jname = model.joint(j).name or f"{name}_joint{i}"
            q0 = float(model.qpos0[model.jnt_qposadr[j]])
            jtype: JointType = "revolute" if int(model.jnt_type[j]) == J.mjJNT_HINGE \
                else "prismatic"
            axis = np.array(data.xaxis[j], float)
            if int(model.jnt_type[j]) == J.mjJNT_FREE:  # free_lift: a vertical slide
                axis = np.array([0.0, 0.0, 1.0])
                lo, hi = 0.0, float(free_lift or 0.0)
            elif model.jnt_limited[j]:
                lo, hi = (float(v) - q0 for v in model.jnt_range[j])
            elif jtype == "revolute":
                lo, hi = -math.pi, math.pi
            else:
                raise InputError(f"slide joint {jname!r}{_joint_line(path, jname)} has no "
                                 "range", path=path, field=jname)
            last = i == nj - 1  # earlier joints of the body: mesh-less helper parts
            pname = name if last else f"{name}_{jname}"
            parts.append(RawPart(pname, part_label(pname if last else jname), frame(b),
                                 [], [], None, attach,
                                 RawJoint(jname, jtype, axis,
                                          np.array(data.xanchor[j], float), (lo, hi))))
            attach = len(parts) - 1
        part_of_body[b] = attach
        part = parts[attach]
        if attach == 0 and part.name == "world" and int(model.body_geomnum[b]):
            part.name, part.label, part.frame = name, part_label(name), frame(b)
        part.links.append(name)
        mass = float(model.body_mass[b])
        if mass > 0.0:
            part.mass_kg = (part.mass_kg or 0.0) + mass * scale ** 3
    tex_means: dict[int, np.ndarray | None] | None = {} if texture_colors else None
    for g in range(model.ngeom):
        if model.geom_rgba[g][3] <= 0.0:
            continue  # invisible (collision-only) geom
        if int(model.geom_bodyid[g]) in skip or (
                geom_groups is not None and int(model.geom_group[g]) not in geom_groups):
            continue
        mesh = _geom_mesh(model, g, path)
        if mesh is None:
            continue
        tf = np.eye(4)
        tf[:3, :3] = np.asarray(data.geom_xmat[g]).reshape(3, 3)
        tf[:3, 3] = data.geom_xpos[g]
        mesh.apply_transform(tf)
        part = parts[part_of_body[int(model.geom_bodyid[g])]]
        part.meshes.append(mesh)
        part.colors.append(_geom_rgb(model, g, tex_means))
    if part_labels:
        _relabel(parts, part_labels, path)
    if not root.meshes:
        parts = parts[1:]
        for p in parts:
            p.parent = None if not p.parent else p.parent - 1

    model_name = model.names.split(b"\0", 1)[0].decode() if model.names else ""
    name = label or (model_name.lower().replace(" ", "_")
                     if model_name and model_name != "MuJoCo Model" else path.stem.lower())
    return build_asset(parts, label=name, up=np.array([0.0, 0.0, 1.0]),
                       default_front=np.array([0.0, -1.0, 0.0]), source=f"mjcf:{path}",
                       path=path, materials=materials, scale=scale)


def _relabel(parts: list[RawPart], labels: Mapping[str, str], path: Path) -> None:
    """Set the label of each part one of whose bodies, or whose joint, ``labels`` names."""
    used: set[str] = set()
    for p in parts:
        keys = [p.name, *p.links] + ([p.joint.name] if p.joint is not None else [])
        hit = next((k for k in keys if k in labels), None)
        if hit is not None:
            p.label = labels[hit]
            used.add(hit)
    unknown = set(labels) - used
    if unknown:
        raise InputError(f"part labels for bodies or joints not in the model: "
                         f"{sorted(unknown)}", path=path, field="part_labels")


def load_mjcf_asset(path: str | Path, label: str | None = None,
                    materials: dict[str, str] | None = None, *, scale: float = 1.0,
                    exclude_bodies: Collection[str] = (),
                    geom_groups: Collection[int] | None = None,
                    part_labels: Mapping[str, str] | None = None,
                    free_lift: float | None = None,
                    texture_colors: bool = False) -> AssetSpec:
    """An articulated asset from an MJCF file in the project's asset frame (z up, front
    -y, bottom at z = 0, centred) at its closed configuration; hinge -> revolute, slide
    -> prismatic; free and ball joints are refused (a free joint becomes a vertical slide
    of range ``free_lift`` file units where that is given). ``materials``: part label ->
    material short name over the defaults of ``asset_labels``; ``scale``: multiplies
    lengths and prismatic ranges, masses by its cube; ``exclude_bodies``: bodies left
    out with their subtrees; ``geom_groups``: the geom groups kept (default all);
    ``part_labels``: body or joint name -> part label over ``part_label``'s;
    ``texture_colors``: colours times their texture's mean (textured wood would be white
    otherwise)."""
    return load_mjcf_details(path, label, materials, scale=scale,
                             exclude_bodies=exclude_bodies, geom_groups=geom_groups,
                             part_labels=part_labels, free_lift=free_lift,
                             texture_colors=texture_colors).asset


__all__ = ["load_mjcf_asset", "load_mjcf_details"]
