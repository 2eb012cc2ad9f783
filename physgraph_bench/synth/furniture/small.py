"""Small objects for tops and cavities: mugs, bottles with a screw cap and boxes
(closed, or with a hinged lid as storage boxes).
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

from ..assets import RGB, AssetSpec, JointSpec, PartSpec, box, shade
from .parts import (BOX_BLUE, BOX_COLORS, CABINET_COLORS, MUG_COLORS, MUG_RED, OPEN_HEADROOM,
                    Cavity, FurnitureAsset, _cylinder_z, _pick, _u)


# --- mugs ---------------------------------------------------------------------------------


def make_mug(rng: np.random.Generator | None = None, radius: float = 0.04,
             height: float = 0.10, wall: float = 0.004, sections: int = 32,
             color: RGB | None = None, handle: bool = False) -> AssetSpec:
    """Mug: a hollow ceramic cylinder (wall + base), bottom at z = 0; with ``handle`` a
    fixed "handle" part (a half ring on +x) touching the wall from outside."""
    base_t = 0.005
    base = trimesh.creation.cylinder(radius=radius, height=base_t, sections=sections)
    base.apply_translation((0.0, 0.0, base_t / 2))
    wall_mesh = trimesh.creation.annulus(r_min=radius - wall, r_max=radius,
                                         height=height - base_t, sections=sections)
    wall_mesh.apply_translation((0.0, 0.0, base_t + (height - base_t) / 2))
    color = shade(MUG_RED if color is None else color, rng)
    parts = [PartSpec("body", [base, wall_mesh], [color, color], "ceramic")]
    if handle:
        # The wall polygon has a vertex at +x (x = radius), so a handle whose end faces lie
        # in the plane x = radius touches it without overlapping.
        rho = 0.3 * height
        tube, width = 0.2 * rho + 0.004, 0.012
        zc = min(0.55 * height, height - rho - tube / 2 - 0.008)
        parts.append(PartSpec("handle", [_half_ring(radius, zc, rho, tube, width)], [color],
                              "ceramic", attached_to=0))
    return AssetSpec("mug", parts)


def make_random_mug(rng: np.random.Generator | None = None) -> AssetSpec:
    """A seeded ceramic mug with a handle."""
    return make_mug(rng, radius=_u(rng, 0.036, 0.046, 0.04), height=_u(rng, 0.085, 0.115, 0.1),
                    wall=_u(rng, 0.003, 0.005, 0.004), color=_pick(rng, MUG_COLORS),
                    handle=True)


def _half_ring(x_face: float, zc: float, rho: float, tube: float,
               width: float) -> trimesh.Trimesh:
    """A half ring of mid radius ``rho`` in the xz-plane, bulging to +x, whose flat ends
    lie in the plane x = ``x_face`` around height ``zc`` (a mug handle)."""
    prof = np.array([[rho - tube / 2, -width / 2], [rho + tube / 2, -width / 2],
                     [rho + tube / 2, width / 2], [rho - tube / 2, width / 2],
                     [rho - tube / 2, -width / 2]])
    ring = trimesh.creation.revolve(prof, angle=math.pi, cap=True, sections=24)
    # Revolved over y >= 0 with its ends in the plane y = 0; (x, y, z) -> (y, z, x).
    tf = np.array([[0.0, 1.0, 0.0, x_face], [0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, zc],
                   [0.0, 0.0, 0.0, 1.0]])
    ring.apply_transform(tf)
    return ring


# --- bottles ------------------------------------------------------------------------------


def _annulus_z(r_in: float, r_out: float, z0: float, z1: float,
               sections: int) -> trimesh.Trimesh:
    m = trimesh.creation.annulus(r_min=r_in, r_max=r_out, height=z1 - z0, sections=sections)
    m.apply_translation((0.0, 0.0, (z0 + z1) / 2))
    return m


def _revolve(profile: np.ndarray, sections: int) -> trimesh.Trimesh:
    """Closed (r, z) polygon (not touching the axis) revolved about z: a watertight solid
    with outward normals whatever the polygon's orientation."""
    ring = np.vstack([profile, profile[:1]])
    m = trimesh.creation.revolve(ring, sections=sections)
    if m.volume < 0:
        m.invert()
    return m


def _offset_inward(points: np.ndarray, dist: float) -> np.ndarray:
    """A polyline (r, z) offset by ``dist`` to its left (mitred joints)."""
    d = np.diff(points, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    nrm = np.stack([-d[:, 1], d[:, 0]], axis=1)
    out = [points[0] + dist * nrm[0]]
    for i in range(1, len(points) - 1):
        n1, n2 = nrm[i - 1], nrm[i]
        out.append(points[i] + dist * (n1 + n2) / (1.0 + float(n1 @ n2)))
    out.append(points[-1] + dist * nrm[-1])
    return np.array(out)


def make_bottle(rng: np.random.Generator | None = None, kind: str | None = None,
                radius: float | None = None, height: float | None = None,
                sections: int = 32) -> AssetSpec:
    """Bottle: "body" (base disc + a revolved thin wall with shoulder and neck; PET or
    glass) and a screw "cap" revolute about the vertical axis, limits (0, 2 pi).

    The cap's inner polygon clears the neck's outer polygon at every angle (its apothem
    exceeds the neck radius), so turning it never collides.
    """
    kind = _pick(rng, ("pet", "glass")) if kind is None else kind
    if kind == "pet":
        radius = _u(rng, 0.028, 0.045, 0.033) if radius is None else radius
        height = _u(rng, 0.18, 0.30, 0.22) if height is None else height
        wall, base_t, neck_r = _u(rng, 0.0003, 0.0005, 0.0004), 0.0015, 0.0135
        color = shade(_pick(rng, ((0.70, 0.85, 0.95), (0.85, 0.90, 0.92))), rng)
        cap_mat = "polypropylene"
        cap_color = shade(_pick(rng, ((0.1, 0.3, 0.8), (0.9, 0.9, 0.9), (0.8, 0.1, 0.1))), rng)
    elif kind == "glass":
        radius = _u(rng, 0.03, 0.04, 0.037) if radius is None else radius
        height = _u(rng, 0.22, 0.32, 0.30) if height is None else height
        wall, base_t, neck_r = _u(rng, 0.0025, 0.0035, 0.003), 0.005, 0.0145
        color = shade(_pick(rng, ((0.15, 0.40, 0.20), (0.40, 0.22, 0.08), (0.80, 0.85, 0.85))),
                      rng)
        cap_mat = "aluminum"
        cap_color = shade(_pick(rng, ((0.80, 0.81, 0.83), (0.75, 0.65, 0.30))), rng)
    else:
        raise ValueError(f"unknown bottle kind {kind!r}: expected 'pet' or 'glass'")
    cap_h, cap_wall, cap_top = 0.016, 0.0012, 0.0015
    z_top = height - cap_top
    z_neck = z_top - max(_u(rng, 0.025, 0.06, 0.035), cap_h + 0.005)
    z_sh = z_neck - _u(rng, 0.25, 0.45, 0.35) * (z_neck - base_t)
    outer = [(radius, base_t), (radius, z_sh)]
    for f in (0.3, 0.6, 0.85):  # rounded shoulder
        a = f * 0.5 * math.pi
        outer.append((neck_r + (radius - neck_r) * math.cos(a),
                       z_sh + (z_neck - z_sh) * math.sin(a)))
    outer += [(neck_r, z_neck), (neck_r, z_top)]
    out = np.array(outer)
    profile = np.vstack([out, _offset_inward(out, wall)[::-1]])
    meshes = [_cylinder_z(radius, 0.0, base_t, sections), _revolve(profile, sections)]
    body = PartSpec("body", meshes, [color, color], kind)
    r_in = neck_r / math.cos(math.pi / sections) + 0.0003
    cap_meshes = [_annulus_z(r_in, r_in + cap_wall, z_top + cap_top - cap_h, z_top, sections),
                  _cylinder_z(r_in + cap_wall, z_top, z_top + cap_top, sections)]
    cap = PartSpec("cap", cap_meshes, [cap_color, cap_color], cap_mat,
                   JointSpec("revolute", np.array([0.0, 0.0, 1.0]),
                             np.array([0.0, 0.0, z_top]), (0.0, 2.0 * math.pi)),
                   attached_to=0)
    return AssetSpec("bottle", [body, cap])


# --- boxes --------------------------------------------------------------------------------


def make_box(rng: np.random.Generator | None = None, size: tuple[float, float, float] = (
        0.22, 0.16, 0.10), wall: float = 0.003, lid: bool = False, color: RGB | None = None,
             material: str = "plastic") -> AssetSpec:
    """A closed thin-walled plastic box, bottom at z = 0 (six non-overlapping panels).

    With ``lid`` the top panel is a separate "lid" part hinged along the back top edge
    (positive angles lift its front) with a small front tab "handle", and the inside is
    exposed as a cavity closed by the lid."""
    sx, sy, sz = size[0] / 2, size[1] / 2, size[2]
    w = wall
    meshes = [
        box((-sx, -sy, 0.0), (sx, sy, w)),
        box((-sx, -sy, sz - w), (sx, sy, sz)),
        box((-sx, -sy, w), (-sx + w, sy, sz - w)),
        box((sx - w, -sy, w), (sx, sy, sz - w)),
        box((-sx + w, -sy, w), (sx - w, -sy + w, sz - w)),
        box((-sx + w, sy - w, w), (sx - w, sy, sz - w)),
    ]
    color = shade(BOX_BLUE if color is None else color, rng)
    if not lid:
        return AssetSpec("box", [PartSpec("body", meshes, [color] * 6, material)])
    top = meshes.pop(1)
    # Axis -x through the back top edge: the front edge (at -y) rises for positive angles.
    joint = JointSpec("revolute", np.array([-1.0, 0.0, 0.0]), np.array([0.0, sy, sz]),
                      (0.0, 0.5 * math.pi + 0.2))
    tab_w, tab_h = min(0.04, 0.3 * size[0]), min(0.012, 0.5 * sz)
    tab = box((-tab_w / 2, -sy - 0.008, sz - tab_h), (tab_w / 2, -sy, sz))
    parts = [PartSpec("body", meshes, [color] * 5, material),
             PartSpec("lid", [top], [color], material, joint),
             PartSpec("handle", [tab], [color], material, attached_to=1)]
    cavities = [Cavity((-sx + w, -sy + w, w), (sx - w, sy - w, sz - w), 0, "in", (1,)),
                Cavity((-sx, -sy, sz), (sx, sy, sz + OPEN_HEADROOM), 1, "on")]
    return FurnitureAsset("box", parts, cavities=cavities)


def make_storage_box(rng: np.random.Generator | None = None) -> AssetSpec:
    """A seeded box with a hinged lid (``make_box(lid=True)``): plastic, PP or wood."""
    material = _pick(rng, ("plastic", "polypropylene", "wood"))
    wall = _u(rng, 0.006, 0.01, 0.008) if material == "wood" else _u(rng, 0.002, 0.004,
                                                                     0.003)
    size = (_u(rng, 0.16, 0.45, 0.22), _u(rng, 0.12, 0.32, 0.16), _u(rng, 0.08, 0.28, 0.10))
    color = _pick(rng, CABINET_COLORS[:3] if material == "wood" else BOX_COLORS)
    return make_box(rng, size, wall, lid=True, color=color, material=material)
