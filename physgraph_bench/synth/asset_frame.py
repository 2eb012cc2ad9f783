"""Normalisation of articulated assets read from files into the project's asset frame,
shared by ``urdf_asset.py`` and ``mjcf_asset.py``: each loader reads its file into
``RawPart``s (file frame, file zero configuration) and ``build_asset`` turns them
into an ``AssetSpec`` plus the ``LoadedAsset`` map back to the file.

* closed state: the file's zero configuration when it lies within a joint's limits, else
  the limit at which the moving subtree sits closest to the part it rides on (the
  PartNet bottle cap is modelled lifted, outside its own range); that state is baked into
  the meshes so the asset's zero configuration is closed, and a joint whose whole range
  is negative has its axis flipped so positive values open;
* frame: z up, front facing -y, centred in x and y, bottom at z = 0. Axes come from the
  frame of the largest part (its link or body frame), so small rounding in the files'
  rpy (habitat writes 1.565 for pi/2) does not tilt the asset; up is the axis of that
  frame nearest the file's up; front is the horizontal axis the joints open towards;
* labels and materials: ``asset_labels.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from physgraph_core.errors import InputError
from physgraph_core.types import JointType
from .asset_labels import KNOWN_MATERIALS, PART_WORDS, default_material
from .assets import RGB, AssetSpec, JointSpec, PartSpec


# --- shared intermediate form ----------------------------------------------------------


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


# --- closing, orienting, centring ------------------------------------------------------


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


__all__ = ["LoadedAsset", "RawJoint", "RawPart", "build_asset"]
