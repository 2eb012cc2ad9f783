"""Procedural furniture: cabinets, tables, mugs, boxes built from watertight primitives.

The generator works with no external assets thanks to these. Each builder takes a seeded
``rng`` for colour (and, where stated, size) variation and returns an ``AssetSpec`` in
its local frame (z up, front facing -y, bottom at z = 0), so part volumes, hence
ground-truth masses, are exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from .assets import RGB, AssetSpec, JointSpec, PartSpec, box, shade

# Colours (linear-ish RGB in [0, 1]).
WOOD: RGB = (0.62, 0.44, 0.27)
STEEL_GREY: RGB = (0.72, 0.73, 0.76)
TABLE_WOOD: RGB = (0.45, 0.30, 0.18)
MUG_RED: RGB = (0.85, 0.12, 0.10)
BOX_BLUE: RGB = (0.15, 0.35, 0.80)


# --- cabinet ------------------------------------------------------------------------------


@dataclass(frozen=True)
class CabinetDims:
    """Cabinet dimensions (m): the fronts sit in the openings with ``gap`` all round and
    stand ``proud`` in front of the body's front face so depth edges separate them."""

    width: float = 0.80
    depth: float = 0.45
    height: float = 0.90
    panel: float = 0.018
    drawer_opening: float = 0.24
    gap: float = 0.009
    proud: float = 0.015
    front_thickness: float = 0.020


def _cabinet_body(d: CabinetDims, color: RGB) -> PartSpec:
    """Sides, top, bottom, back and a middle divider, non-overlapping."""
    w2, d2, t, h = d.width / 2, d.depth / 2, d.panel, d.height
    zdiv = h - t - d.drawer_opening - t
    meshes = [
        box((-w2, -d2, 0.0), (-w2 + t, d2, h)),  # left side
        box((w2 - t, -d2, 0.0), (w2, d2, h)),  # right side
        box((-w2 + t, -d2, 0.0), (w2 - t, d2, t)),  # bottom
        box((-w2 + t, -d2, h - t), (w2 - t, d2, h)),  # top
        box((-w2 + t, d2 - t, t), (w2 - t, d2, h - t)),  # back
        box((-w2 + t, -d2, zdiv), (w2 - t, d2 - t, zdiv + t)),  # divider shelf
    ]
    return PartSpec("body", meshes, [color] * len(meshes), "wood")


def _front_y(d: CabinetDims) -> tuple[float, float]:
    """y of the fronts' outer face and inner face (front faces -y)."""
    outer = -d.depth / 2 - d.proud
    return outer, outer + d.front_thickness


def _handle_meshes(center_x: float, center_z: float, y_face: float, length: float,
                   vertical: bool) -> list[trimesh.Trimesh]:
    """A bar handle on two posts standing 3 cm off a front face at ``y_face``."""
    bar_t, post, stand = 0.014, 0.012, 0.03
    half = length / 2
    if vertical:
        bar = box((center_x - bar_t / 2, y_face - stand, center_z - half),
                  (center_x + bar_t / 2, y_face - stand + bar_t, center_z + half))
        posts = [box((center_x - post / 2, y_face - stand + bar_t, z - post / 2),
                     (center_x + post / 2, y_face, z + post / 2))
                 for z in (center_z - half + post, center_z + half - post)]
    else:
        bar = box((center_x - half, y_face - stand, center_z - bar_t / 2),
                  (center_x + half, y_face - stand + bar_t, center_z + bar_t / 2))
        posts = [box((x - post / 2, y_face - stand + bar_t, center_z - post / 2),
                     (x + post / 2, y_face, center_z + post / 2))
                 for x in (center_x - half + post, center_x + half - post)]
    return [bar, *posts]


def _cabinet_drawer(d: CabinetDims, color: RGB, travel: float) -> tuple[PartSpec, PartSpec]:
    """Drawer (front panel + open box) sliding along -y, and its centred handle."""
    w2, d2, t, h, g = d.width / 2, d.depth / 2, d.panel, d.height, d.gap
    z0, z1 = h - t - d.drawer_opening, h - t  # opening
    y_out, y_in = _front_y(d)
    front = box((-w2 + t + g, y_out, z0 + g), (w2 - t - g, y_in, z1 - g))
    s, bx0, bx1 = 0.012, -w2 + t + 0.02, w2 - t - 0.02  # drawer box walls
    by1, bz0, bz1 = d2 - t - 0.02, z0 + 0.012, z1 - 0.03
    walls = [
        box((bx0, y_in, bz0), (bx1, by1, bz0 + s)),  # bottom
        box((bx0, y_in, bz0 + s), (bx0 + s, by1, bz1)),  # left
        box((bx1 - s, y_in, bz0 + s), (bx1, by1, bz1)),  # right
        box((bx0 + s, by1 - s, bz0 + s), (bx1 - s, by1, bz1)),  # back
    ]
    zc = (z0 + z1) / 2
    joint = JointSpec("prismatic", np.array([0.0, -1.0, 0.0]),
                      np.array([0.0, y_out, zc]), (0.0, travel))
    drawer = PartSpec("drawer", [front, *walls], [color] * 5, "wood", joint)
    handle = PartSpec("handle", _handle_meshes(0.0, zc, y_out, 0.14, vertical=False),
                      [STEEL_GREY] * 3, "steel")
    return drawer, handle


def _cabinet_door(d: CabinetDims, color: RGB, hinge_right: bool) -> tuple[PartSpec, PartSpec]:
    """Door hinged about a vertical axis at one side edge of its outer face, with a
    vertical handle near the opposite edge; axis sign makes positive angles open outward."""
    w2, t, g = d.width / 2, d.panel, d.gap
    z0, z1 = t, d.height - t - d.drawer_opening - t  # opening: bottom to divider
    y_out, y_in = _front_y(d)
    x0, x1 = -w2 + t + g, w2 - t - g
    panel = box((x0, y_out, z0 + g), (x1, y_in, z1 - g))
    zc = (z0 + z1) / 2
    # Right hinge: door extends to -x of the axis; rotating about +z swings it to -y (out).
    hinge_x, axis_z, handle_x = (x1, 1.0, x0 + 0.05) if hinge_right else (x0, -1.0, x1 - 0.05)
    joint = JointSpec("revolute", np.array([0.0, 0.0, axis_z]),
                      np.array([hinge_x, y_out, zc]), (0.0, 1.57))
    door = PartSpec("door", [panel], [color], "wood", joint)
    handle = PartSpec("handle", _handle_meshes(handle_x, z1 - 0.14, y_out, 0.16, vertical=True),
                      [STEEL_GREY] * 3, "steel")
    return door, handle


def make_cabinet(rng: np.random.Generator | None = None, dims: CabinetDims = CabinetDims(),
                 hinge_right: bool = True, drawer_travel: float = 0.35) -> AssetSpec:
    """Cabinet: body, one drawer on top (prismatic), one hinged door below (revolute).

    Part order: body, drawer, drawer handle, door, door handle.
    """
    drawer, drawer_handle = _cabinet_drawer(dims, shade(WOOD, rng), drawer_travel)
    door, door_handle = _cabinet_door(dims, shade(WOOD, rng), hinge_right)
    drawer_handle.attached_to, door_handle.attached_to = 1, 3
    return AssetSpec("cabinet", [_cabinet_body(dims, shade(WOOD, rng)), drawer, drawer_handle,
                                 door, door_handle])


# --- table, mug, box ----------------------------------------------------------------------


def make_table(rng: np.random.Generator | None = None, width: float = 1.0, depth: float = 0.6,
               height: float = 0.75) -> AssetSpec:
    """Table: one "top" part and four "leg" parts, all fixed, centred on the origin."""
    top_t, leg, inset = 0.03, 0.05, 0.04
    color = shade(TABLE_WOOD, rng)
    w2, d2 = width / 2, depth / 2
    parts = [PartSpec("top", [box((-w2, -d2, height - top_t), (w2, d2, height))], [color],
                      "wood")]
    for sx in (-1, 1):
        for sy in (-1, 1):
            cx, cy = sx * (w2 - inset - leg / 2), sy * (d2 - inset - leg / 2)
            mesh = box((cx - leg / 2, cy - leg / 2, 0.0), (cx + leg / 2, cy + leg / 2,
                                                          height - top_t))
            parts.append(PartSpec("leg", [mesh], [color], "wood"))
    return AssetSpec("table", parts)


def make_mug(rng: np.random.Generator | None = None, radius: float = 0.04,
             height: float = 0.10, wall: float = 0.004, sections: int = 32) -> AssetSpec:
    """Mug: a hollow ceramic cylinder (wall + base), bottom at z = 0."""
    base_t = 0.005
    base = trimesh.creation.cylinder(radius=radius, height=base_t, sections=sections)
    base.apply_translation((0.0, 0.0, base_t / 2))
    wall_mesh = trimesh.creation.annulus(r_min=radius - wall, r_max=radius,
                                         height=height - base_t, sections=sections)
    wall_mesh.apply_translation((0.0, 0.0, base_t + (height - base_t) / 2))
    color = shade(MUG_RED, rng)
    return AssetSpec("mug", [PartSpec("body", [base, wall_mesh], [color, color], "ceramic")])


def make_box(rng: np.random.Generator | None = None, size: tuple[float, float, float] = (
        0.22, 0.16, 0.10), wall: float = 0.003) -> AssetSpec:
    """A closed thin-walled plastic box, bottom at z = 0 (six non-overlapping panels)."""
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
    color = shade(BOX_BLUE, rng)
    return AssetSpec("box", [PartSpec("body", meshes, [color] * 6, "plastic")])
