"""Assets for synthetic scenes: parts with meshes, materials, joints and a kinematic tree.

An asset lives in its own local frame (metres, z up, front facing -y) at its zero joint
configuration. Each part carries its label, meshes with base colours, a material name,
optionally an annotated mass (asset files such as the habitat URDFs have link masses),
and, for a moving part, a 1-DoF joint expressed in the asset frame. ``attached_to`` makes
the parts a tree (a handle rides on its door), so posing joint values moves whole
subtrees. Procedural builders are in the ``furniture`` package; URDF and MJCF loaders in
``urdf_asset.py`` and ``mjcf_asset.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from physgraph_core.types import JointType, Material

RGB = tuple[float, float, float]
SHELL_M = 0.003  # wall thickness assumed for open (non-watertight) meshes, metres


@dataclass(frozen=True)
class JointSpec:
    """A 1-DoF joint: unit ``axis`` through ``origin``; limits in radians or metres.

    Positive values open (a door swings out, a drawer slides out) by construction of the
    asset, so a joint state in [lo, hi] is physically meaningful.
    """

    type: JointType
    axis: np.ndarray
    origin: np.ndarray
    limits: tuple[float, float]

    def __post_init__(self) -> None:
        axis = np.asarray(self.axis, dtype=np.float64)
        n = float(np.linalg.norm(axis))
        if not np.isfinite(n) or n < 1e-9:
            raise ValueError(f"joint axis must be a non-zero vector, got {axis.tolist()}")
        object.__setattr__(self, "axis", axis / n)
        object.__setattr__(self, "origin", np.asarray(self.origin, dtype=np.float64))

    def transformed(self, transform: np.ndarray) -> "JointSpec":
        """The same joint after a rigid transform (e.g. asset -> world)."""
        rot, trans = transform[:3, :3], transform[:3, 3]
        return JointSpec(self.type, rot @ self.axis, rot @ self.origin + trans, self.limits)

    def motion(self, value: float) -> np.ndarray:
        """The 4x4 rigid motion of the child at joint value ``value`` (zero: identity)."""
        if self.type == "revolute":
            return trimesh.transformations.rotation_matrix(float(value), self.axis,
                                                           self.origin)
        out = np.eye(4)
        out[:3, 3] = self.axis * float(value)
        return out


@dataclass
class PartSpec:
    """One functional part: meshes with a base colour each, a material, optional joint.

    ``attached_to`` is the index of the part this one rides on (None: the asset frame);
    ``mass_kg`` is an annotated mass that overrides volume x density.
    """

    label: str
    meshes: list[trimesh.Trimesh]
    colors: list[RGB]
    material: str
    joint: JointSpec | None = None
    attached_to: int | None = None
    mass_kg: float | None = None

    @property
    def volume(self) -> float:
        """Material volume: exact for watertight (closed) meshes; an open mesh (a scanned
        or artist shell such as PartNet's bottles) is taken as a shell ``SHELL_M`` thick,
        i.e. surface area x thickness, instead of filling the air it encloses."""
        return float(sum(m.volume if m.is_watertight else m.area * SHELL_M
                         for m in self.meshes))

    def mass(self, materials: dict[str, Material]) -> float:
        """The annotated mass where there is one, else volume x material density."""
        if self.mass_kg is not None:
            return float(self.mass_kg)
        return self.volume * materials[self.material].density_kg_m3


@dataclass
class AssetSpec:
    """An object made of parts, in its local frame; ``source`` says where it came from."""

    label: str
    parts: list[PartSpec] = field(default_factory=list)
    source: str = "procedural"
    # Loaded assets: the 4x4 map from file coordinates to this local frame (None: built here).
    frame_from_file: np.ndarray | None = None

    def mass(self, materials: dict[str, Material]) -> float:
        return float(sum(p.mass(materials) for p in self.parts))

    def bounds(self) -> np.ndarray:
        """(2, 3) local-frame bounds of all part meshes at the zero configuration."""
        allb = np.array([m.bounds for p in self.parts for m in p.meshes])
        return np.stack([allb[:, 0].min(axis=0), allb[:, 1].max(axis=0)])

    def articulated(self) -> list[int]:
        """Indices of the parts that have a joint."""
        return [k for k, p in enumerate(self.parts) if p.joint is not None]

    def part_motions(self, states: dict[int, float] | None = None) -> list[np.ndarray]:
        """Each part's 4x4 motion in the asset frame for joint values ``states``
        (part index -> value; missing: 0): the parent's motion, then its own joint."""
        states = states or {}
        out: list[np.ndarray | None] = [None] * len(self.parts)

        def motion(k: int, depth: int = 0) -> np.ndarray:
            if depth > len(self.parts):
                raise ValueError(f"asset {self.label!r}: attached_to has a cycle")
            cached = out[k]
            if cached is not None:
                return cached
            part = self.parts[k]
            base = np.eye(4) if part.attached_to is None else motion(part.attached_to,
                                                                     depth + 1)
            own = np.eye(4) if part.joint is None else part.joint.motion(states.get(k, 0.0))
            out[k] = base @ own
            return out[k]

        return [motion(k) for k in range(len(self.parts))]

    def joint_in_pose(self, k: int, states: dict[int, float] | None = None) -> JointSpec:
        """Part ``k``'s joint where its parent is at ``states`` (asset frame)."""
        part = self.parts[k]
        if part.joint is None:
            raise ValueError(f"part {k} ({part.label}) has no joint")
        if part.attached_to is None:
            return part.joint
        return part.joint.transformed(self.part_motions(states)[part.attached_to])


def box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> trimesh.Trimesh:
    """Watertight axis-aligned box spanning lo..hi."""
    lo_a, hi_a = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(extents=hi_a - lo_a,
                                transform=trimesh.transformations.translation_matrix(
                                    (lo_a + hi_a) / 2))


def shade(color: RGB, rng: np.random.Generator | None, amount: float = 0.03) -> RGB:
    """A slight seeded colour variation so panels are not all the exact same value."""
    if rng is None:
        return color
    c = np.clip(np.asarray(color) + rng.uniform(-amount, amount, 3), 0.0, 1.0)
    return (float(c[0]), float(c[1]), float(c[2]))


__all__ = ["RGB", "AssetSpec", "JointSpec", "PartSpec", "box", "shade"]
