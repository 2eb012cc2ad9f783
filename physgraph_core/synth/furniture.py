"""Procedural furniture: cabinets, shelves, tables, appliances and small objects built
from watertight primitives, plus the catalogue the scene composer draws from.

The generator works with no external assets thanks to these. Each builder takes a seeded
``rng`` for colour (and, where stated, size, layout and material) variation and returns an
``AssetSpec`` in its local frame (z up, front facing -y, bottom at z = 0, centred in x/y)
at its zero (closed) configuration. Meshes are watertight and parts do not overlap there,
so part volume x density is the exact ground-truth mass. Positive joint values open:
doors swing out to -y, drawers slide to -y, sliding doors uncover their half, lids lift.
Handles and knobs are their own parts riding on (``attached_to``) what they move with.
Builders of containers return a ``FurnitureAsset`` that also lists its ``Cavity`` boxes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
import trimesh

from .assets import RGB, AssetSpec, JointSpec, PartSpec, box, shade

_T = TypeVar("_T")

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
                   vertical: bool, bar_t: float = 0.014, post: float = 0.012,
                   stand: float = 0.03) -> list[trimesh.Trimesh]:
    """A bar handle on two posts standing ``stand`` off a front face at ``y_face``."""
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
               height: float = 0.75, top_thickness: float = 0.03, leg: float = 0.05,
               inset: float = 0.04, color: RGB | None = None) -> AssetSpec:
    """Table: one "top" part and four "leg" parts, all fixed, centred on the origin."""
    top_t = top_thickness
    color = shade(TABLE_WOOD if color is None else color, rng)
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


# --- procedural library: shared pieces ------------------------------------------------------

OPEN_HEADROOM = 0.5  # m: nominal height of an "on" cavity (free space above a top)

CABINET_COLORS: tuple[RGB, ...] = (WOOD, (0.76, 0.60, 0.42), (0.38, 0.24, 0.14),
                                   (0.90, 0.89, 0.86), (0.30, 0.31, 0.33), (0.55, 0.62, 0.55))
FILING_COLORS: tuple[RGB, ...] = ((0.55, 0.57, 0.60), (0.85, 0.85, 0.83), (0.20, 0.22, 0.25))
APPLIANCE_COLORS: tuple[RGB, ...] = ((0.74, 0.75, 0.77), (0.93, 0.93, 0.92), (0.13, 0.13, 0.14))
MUG_COLORS: tuple[RGB, ...] = (MUG_RED, (0.93, 0.93, 0.90), (0.20, 0.35, 0.70),
                               (0.95, 0.80, 0.20), (0.25, 0.55, 0.30), (0.10, 0.10, 0.10))
BOX_COLORS: tuple[RGB, ...] = (BOX_BLUE, (0.85, 0.20, 0.20), (0.20, 0.60, 0.30),
                               (0.90, 0.90, 0.88), (0.15, 0.15, 0.15), (0.95, 0.70, 0.10))
GLASS_TINT: RGB = (0.62, 0.72, 0.74)
DARK_GLASS: RGB = (0.08, 0.08, 0.09)
KNOB_BLACK: RGB = (0.10, 0.10, 0.11)
# Handle finishes: (colour, material); the colour says what the material is.
HANDLE_FINISHES: tuple[tuple[RGB, str], ...] = ((STEEL_GREY, "steel"),
                                                ((0.08, 0.08, 0.09), "steel"),
                                                ((0.80, 0.81, 0.83), "aluminum"))

_DOWN_Y = np.array([0.0, -1.0, 0.0])


@dataclass(frozen=True)
class Cavity:
    """Free space of an asset where a small object can be put (local frame, zero
    configuration): an axis-aligned box whose floor is the top face of part ``support``
    (an object put there rides on that part, e.g. a drawer). ``relation`` is "in" (a bay,
    drawer or interior) or "on" (an open top, ``OPEN_HEADROOM`` high); ``closed_by`` lists
    the parts (doors, drawers, lids) that close it at the zero configuration."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    support: int
    relation: str = "in"
    closed_by: tuple[int, ...] = ()


@dataclass
class FurnitureAsset(AssetSpec):
    """An AssetSpec that also knows its cavities, so the composer can fill it."""

    cavities: list[Cavity] = field(default_factory=list)


def cavities(asset: AssetSpec) -> list[Cavity]:
    """The asset's cavities ("in" and "on"); none for assets not built here."""
    return list(asset.cavities) if isinstance(asset, FurnitureAsset) else []


def _moves(asset: AssetSpec, k: int) -> bool:
    """Whether part ``k`` or a part it rides on has a joint."""
    seen = 0
    cur: int | None = k
    while cur is not None and seen <= len(asset.parts):
        if asset.parts[cur].joint is not None:
            return True
        cur, seen = asset.parts[cur].attached_to, seen + 1
    return False


def interiors(asset: AssetSpec) -> list[tuple[np.ndarray, np.ndarray]]:
    """Local-frame (lo, hi) boxes of the "in" cavities with a fixed floor (bays, cabinet
    compartments, appliance interiors), for the scene composer; drawer insides are left
    out since their floor moves with the drawer's joint state."""
    return [(np.array(c.lo, dtype=np.float64), np.array(c.hi, dtype=np.float64))
            for c in cavities(asset) if c.relation == "in" and not _moves(asset, c.support)]


def _u(rng: np.random.Generator | None, lo: float, hi: float, default: float) -> float:
    """A seeded uniform draw, or ``default`` without an rng."""
    return default if rng is None else float(rng.uniform(lo, hi))


def _pick(rng: np.random.Generator | None, options: Sequence[_T], default: int = 0) -> _T:
    return options[default] if rng is None else options[int(rng.integers(len(options)))]


def _chance(rng: np.random.Generator | None, p: float, default: bool = False) -> bool:
    return default if rng is None else bool(rng.random() < p)


def _cylinder_z(radius: float, z0: float, z1: float, sections: int, x: float = 0.0,
                y: float = 0.0) -> trimesh.Trimesh:
    m = trimesh.creation.cylinder(radius=radius, height=z1 - z0, sections=sections)
    m.apply_translation((x, y, (z0 + z1) / 2))
    return m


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


def _knob(x: float, z: float, y_face: float, radius: float,
          length: float) -> list[trimesh.Trimesh]:
    """A rotary knob on a front face at ``y_face``: a cylinder along y plus a pointer rib
    on its front disc so its rotation shows."""
    tf = trimesh.transformations.rotation_matrix(-0.5 * math.pi, (1.0, 0.0, 0.0))
    tf[:3, 3] = (x, y_face - length / 2, z)
    body = trimesh.creation.cylinder(radius=radius, height=length, sections=24, transform=tf)
    y0 = y_face - length
    rib = box((x - 0.002, y0 - 0.003, z), (x + 0.002, y0, z + 0.8 * radius))
    return [body, rib]


def _knob_part(x: float, z: float, y_face: float, radius: float, length: float,
               color: RGB) -> PartSpec:
    """A "knob" on the body (part 0), revolute about the front-face normal."""
    joint = JointSpec("revolute", _DOWN_Y.copy(), np.array([x, y_face, z]),
                      (0.0, 1.5 * math.pi))
    return PartSpec("knob", _knob(x, z, y_face, radius, length), [color, color], "plastic",
                    joint, attached_to=0)


def _vertical_hinge(x0: float, x1: float, y_out: float, zc: float, hinge_right: bool,
                    limit: float = 1.57) -> JointSpec:
    """Revolute joint on the outer front edge of a door spanning x0..x1; the axis sign
    makes positive angles swing the free edge out (to -y)."""
    hinge_x, axis_z = (x1, 1.0) if hinge_right else (x0, -1.0)
    return JointSpec("revolute", np.array([0.0, 0.0, axis_z]), np.array([hinge_x, y_out, zc]),
                     (0.0, limit))


def _door_handle(x0: float, x1: float, z0: float, z1: float, y_out: float, hinge_right: bool,
                 length: float, at: str, finish: tuple[RGB, str], parent: int,
                 stand: float = 0.03) -> PartSpec:
    """Vertical bar handle near a door's free edge, at its top, bottom or the middle."""
    hx = x0 + 0.04 if hinge_right else x1 - 0.04
    length = min(length, 0.45 * (z1 - z0))
    lo_z, hi_z = z0 + 0.04 + length / 2, z1 - 0.04 - length / 2
    zc = {"top": min(hi_z, 1.05), "bottom": lo_z, "middle": 0.5 * (z0 + z1)}[at]
    zc = float(np.clip(zc, lo_z, hi_z))
    return PartSpec("handle", _handle_meshes(hx, zc, y_out, length, vertical=True,
                                             stand=stand),
                    [finish[0]] * 3, finish[1], attached_to=parent)


def _open_shell(lo: Sequence[float], hi: Sequence[float], t: float,
                front: bool = False) -> list[trimesh.Trimesh]:
    """Non-overlapping panels of a box shell of thickness ``t``: bottom and top span the
    whole footprint, sides sit between them, back (and front if ``front``) between the
    sides. Without ``front`` the -y face is open."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    out = [box((x0, y0, z0), (x1, y1, z0 + t)), box((x0, y0, z1 - t), (x1, y1, z1)),
           box((x0, y0, z0 + t), (x0 + t, y1, z1 - t)),
           box((x1 - t, y0, z0 + t), (x1, y1, z1 - t)),
           box((x0 + t, y1 - t, z0 + t), (x1 - t, y1, z1 - t))]
    if front:
        out.append(box((x0 + t, y0, z0 + t), (x1 - t, y0 + t, z1 - t)))
    return out


def _top_cavity(w2: float, d2: float, h: float, support: int = 0) -> Cavity:
    return Cavity((-w2, -d2, h), (w2, d2, h + OPEN_HEADROOM), support, "on")


# --- cabinets with a grid of fronts ---------------------------------------------------------


@dataclass(frozen=True)
class FrontRow:
    """One row of fronts (rows run top to bottom): ``kind`` "drawer" or "door"; ``columns``
    1 or 2 (two drawers side by side with a divider, or double doors hinged on opposite
    sides); ``height`` of the opening (m), None for "the rest" (at most one row)."""

    kind: str
    height: float | None = None
    columns: int = 1


@dataclass(frozen=True)
class _Gauge:
    """Panel thicknesses (m) of a cabinet material: carcass, fronts, drawer box, back."""

    panel: float
    front: float
    drawer: float
    back: float


GAUGES = {"wood": _Gauge(0.018, 0.018, 0.012, 0.008),
          "steel": _Gauge(0.001, 0.001, 0.0008, 0.0008)}


def _random_rows(rng: np.random.Generator | None, layout: str, width: float,
                 interior: float, t: float) -> list[FrontRow]:
    """Seeded front layouts: "mixed" (1-2 drawer rows over one or two doors) or
    "drawers" (3-5 stacked drawers, equal or graduated, maybe a split top row)."""
    if layout == "mixed":
        n = 1 if rng is None or interior < 0.65 else int(rng.integers(1, 3))
        rows = [FrontRow("drawer", _u(rng, 0.11, 0.18, 0.16),
                         2 if k == 0 and width >= 0.7 and _chance(rng, 0.4) else 1)
                for k in range(n)]
        rows.append(FrontRow("door", None, 2 if width >= 0.6 and _chance(rng, 0.6) else 1))
        return rows
    if layout == "drawers":
        n = 4 if rng is None else int(rng.integers(3, 6))
        while n > 2 and (interior - (n - 1) * t) / n < 0.12:
            n -= 1
        weights = np.array([1.0 + 0.15 * k for k in range(n)]) if _chance(rng, 0.5) \
            else np.ones(n)
        heights = (interior - (n - 1) * t) * weights / weights.sum()
        split = width >= 0.7 and _chance(rng, 0.35)
        return [FrontRow("drawer", float(hk), 2 if k == 0 and split else 1)
                for k, hk in enumerate(heights)]
    raise ValueError(f"unknown cabinet layout {layout!r}: expected 'mixed' or 'drawers'")


def make_front_cabinet(rng: np.random.Generator | None = None, *,
                       rows: Sequence[FrontRow] | None = None, layout: str = "mixed",
                       width: float | None = None, depth: float | None = None,
                       height: float | None = None, plinth: float | None = None,
                       material: str | None = None, label: str = "cabinet") -> FurnitureAsset:
    """A cabinet whose front is a grid of rows (top to bottom) of drawers and doors.

    Fronts are overlays in front of the carcass (y < -depth/2), so drawers slide and doors
    swing out without touching it; drawer boxes run inside their openings; door rows taller
    than 0.5 m get a fixed "shelf". Part order: body, then per row and column the front
    (drawer or door) followed by its handle, then the row's shelf. Cavities: each door
    compartment (closed by its doors), each drawer's inside (riding on it) and the top.
    """
    width = _u(rng, 0.45, 1.0, 0.8) if width is None else width
    depth = _u(rng, 0.38, 0.58, 0.45) if depth is None else depth
    height = _u(rng, 0.7, 1.05, 0.9) if height is None else height
    if material is None:
        material = "steel" if layout == "drawers" and _chance(rng, 0.25) else "wood"
    gauge = GAUGES[material]
    t, ft, s, tb = gauge.panel, gauge.front, gauge.drawer, gauge.back
    if plinth is None:
        plinth = _u(rng, 0.05, 0.1, 0.0) if _chance(rng, 0.5) else 0.0
    palette = FILING_COLORS if material == "steel" else CABINET_COLORS
    color = _pick(rng, palette)
    front_color = shade(color, rng)
    finish = _pick(rng, HANDLE_FINISHES)
    pull = _u(rng, 0.08, 0.2, 0.14)
    w2, d2, h, p = width / 2, depth / 2, height, plinth
    interior = h - p - 2 * t
    rows = list(rows) if rows is not None else _random_rows(rng, layout, width, interior, t)
    fixed = sum(r.height for r in rows if r.height is not None)
    rest = interior - (len(rows) - 1) * t - fixed
    if sum(r.height is None for r in rows) > 1:
        raise ValueError("at most one front row may leave its height open")
    if rest < -1e-9 or (rest < 0.1 and any(r.height is None for r in rows)) or (
            all(r.height is not None for r in rows) and abs(rest) > 1e-6):
        raise ValueError(f"front rows do not fit a {height:.3f} m cabinet: {rows}")
    heights = [r.height if r.height is not None else rest for r in rows]
    g, c = 0.003, 0.012  # gap between fronts; drawer-box clearance to the carcass
    y_out = -d2 - ft

    # Openings (z0, z1) stacked from the bottom panel up, then listed top to bottom.
    n = len(rows)
    openings: list[tuple[float, float]] = []
    z = p + t
    for hk in reversed(heights):
        openings.append((z, z + hk))
        z += hk + t
    openings.reverse()
    body = [box((-w2, -d2, 0.0), (-w2 + t, d2, h)), box((w2 - t, -d2, 0.0), (w2, d2, h)),
            box((-w2 + t, -d2, p), (w2 - t, d2, p + t)),
            box((-w2 + t, -d2, h - t), (w2 - t, d2, h)),
            box((-w2 + t, d2 - tb, p + t), (w2 - t, d2, h - t))]
    for i in range(n - 1):  # under every row but the last: a panel next to doors, else rails
        z0 = openings[i][0]
        if "door" in (rows[i].kind, rows[i + 1].kind):
            body.append(box((-w2 + t, -d2, z0 - t), (w2 - t, d2 - tb, z0)))
        else:
            body += [box((-w2 + t, -d2, z0 - t), (w2 - t, -d2 + 0.06, z0)),
                     box((-w2 + t, d2 - tb - 0.06, z0 - t), (w2 - t, d2 - tb, z0))]
    for row, (z0, z1) in zip(rows, openings):
        if row.kind == "drawer" and row.columns == 2:
            body.append(box((-t / 2, -d2, z0), (t / 2, d2 - tb, z1)))
    if p > 0:
        body.append(box((-w2 + t, -d2 + 0.03, 0.0), (w2 - t, -d2 + 0.03 + t, p)))
    parts = [PartSpec("body", body, [shade(color, rng)] * len(body), material)]
    cavs: list[Cavity] = []
    for i, (row, (z0, z1)) in enumerate(zip(rows, openings)):
        fz0 = (p if i == n - 1 else z0 - t / 2) + g / 2
        fz1 = (h if i == 0 else z1 + t / 2) - g / 2
        if row.columns == 1:
            fronts = [(-w2 + g / 2, w2 - g / 2)]
            inner = [(-w2 + t, w2 - t)]
        elif row.columns == 2:
            fronts = [(-w2 + g / 2, -g / 2), (g / 2, w2 - g / 2)]
            inner = [(-w2 + t, -t / 2), (t / 2, w2 - t)] if row.kind == "drawer" else []
        else:
            raise ValueError(f"a front row has 1 or 2 columns, got {row.columns}")
        if row.kind == "drawer":
            for (fx0, fx1), (ox0, ox1) in zip(fronts, inner):
                k = len(parts)
                bx0, bx1, bz0, bz1 = ox0 + c, ox1 - c, z0 + 0.006, z1 - 0.02
                by0, by1 = -d2, d2 - tb - 0.01
                meshes = [box((fx0, y_out, fz0), (fx1, -d2, fz1)),
                          box((bx0, by0, bz0), (bx1, by1, bz0 + s)),
                          box((bx0, by0, bz0 + s), (bx0 + s, by1, bz1)),
                          box((bx1 - s, by0, bz0 + s), (bx1, by1, bz1)),
                          box((bx0 + s, by1 - s, bz0 + s), (bx1 - s, by1, bz1))]
                zc, xc = 0.5 * (fz0 + fz1), 0.5 * (fx0 + fx1)
                joint = JointSpec("prismatic", _DOWN_Y.copy(), np.array([xc, y_out, zc]),
                                  (0.0, 0.8 * (by1 - by0)))
                parts.append(PartSpec("drawer", meshes, [front_color] + [shade(color, rng)] * 4,
                                      material, joint))
                length = min(pull, 0.6 * (fx1 - fx0))
                parts.append(PartSpec("handle", _handle_meshes(xc, zc, y_out, length, False),
                                      [finish[0]] * 3, finish[1], attached_to=k))
                cavs.append(Cavity((bx0 + s, by0, bz0 + s), (bx1 - s, by1 - s, z1 - 0.003), k,
                                   "in", (k,)))
        elif row.kind == "door":
            doors = []
            for j, (fx0, fx1) in enumerate(fronts):
                right = (j == 1) if row.columns == 2 else _chance(rng, 0.5, True)
                k = len(parts)
                doors.append(k)
                joint = _vertical_hinge(fx0, fx1, y_out, 0.5 * (fz0 + fz1), right)
                parts.append(PartSpec("door", [box((fx0, y_out, fz0), (fx1, -d2, fz1))],
                                      [front_color], material, joint))
                parts.append(_door_handle(fx0, fx1, fz0, fz1, y_out, right, pull + 0.04,
                                          "top", finish, k))
            bays = [(z0, z1, 0)]
            if z1 - z0 > 0.5:
                zm = z0 + 0.5 * (z1 - z0 - t)
                bays = [(z0, zm, 0), (zm + t, z1, len(parts))]
                parts.append(PartSpec("shelf", [box((-w2 + t, -d2 + 0.02, zm),
                                                    (w2 - t, d2 - tb, zm + t))],
                                      [shade(color, rng)], material, attached_to=0))
            cavs.extend(Cavity((-w2 + t, -d2, b0), (w2 - t, d2 - tb, b1), sup, "in",
                               tuple(doors)) for b0, b1, sup in bays)
        else:
            raise ValueError(f"unknown front kind {row.kind!r}: expected 'drawer' or 'door'")
    cavs.append(_top_cavity(w2, d2, h))
    return FurnitureAsset(label, parts, cavities=cavs)


def make_drawer_cabinet(rng: np.random.Generator | None = None, width: float | None = None,
                        depth: float | None = None, height: float | None = None,
                        material: str | None = None) -> FurnitureAsset:
    """A chest of 3-5 stacked drawers (wood, or a steel filing cabinet), seeded sizes."""
    width = _u(rng, 0.4, 0.85, 0.6) if width is None else width
    depth = _u(rng, 0.4, 0.6, 0.5) if depth is None else depth
    height = _u(rng, 0.6, 1.25, 0.9) if height is None else height
    return make_front_cabinet(rng, layout="drawers", width=width, depth=depth, height=height,
                              material=material, label="drawer_cabinet")


def make_sliding_cabinet(rng: np.random.Generator | None = None, width: float | None = None,
                         depth: float | None = None, height: float | None = None,
                         glass: bool | None = None) -> FurnitureAsset:
    """Sideboard with two sliding doors on two tracks inside the front of the carcass.

    The left door runs in the rear track and opens to +x, the right one in the front track
    and opens to -x; each can slide fully over the other. Their pulls are flat strips,
    the rear one thinner than the gap between the tracks, so no configuration collides.
    Part order: body, rear door, its pull, front door, its pull, then shelves.
    """
    width = _u(rng, 0.8, 1.5, 1.2) if width is None else width
    depth = _u(rng, 0.35, 0.5, 0.42) if depth is None else depth
    height = _u(rng, 0.5, 1.0, 0.75) if height is None else height
    glass = _chance(rng, 0.3) if glass is None else glass
    plinth = _u(rng, 0.04, 0.08, 0.0) if _chance(rng, 0.5) else 0.0
    color = _pick(rng, CABINET_COLORS)
    finish = _pick(rng, HANDLE_FINISHES)
    t, tb, g = 0.018, 0.008, 0.003
    ft, dmat = (0.006, "glass") if glass else (0.016, "wood")
    door_color = shade(GLASS_TINT if glass else color, rng)
    e, gap_t, ov = 0.004, 0.008, 0.03  # setback, gap between tracks, door overlap
    w2, d2, h, p = width / 2, depth / 2, height, plinth
    body = [box((-w2, -d2, 0.0), (-w2 + t, d2, h)), box((w2 - t, -d2, 0.0), (w2, d2, h)),
            box((-w2 + t, -d2, p), (w2 - t, d2, p + t)),
            box((-w2 + t, -d2, h - t), (w2 - t, d2, h)),
            box((-w2 + t, d2 - tb, p + t), (w2 - t, d2, h - t))]
    if p > 0:
        body.append(box((-w2 + t, -d2 + 0.03, 0.0), (w2 - t, -d2 + 0.03 + t, p)))
    parts = [PartSpec("body", body, [shade(color, rng)] * len(body), "wood")]
    xa, xb = -w2 + t + g, w2 - t - g
    dz0, dz1 = p + t + g, h - t - g
    wd = 0.5 * (xb - xa) + 0.5 * ov
    travel = wd - ov
    yf0 = -d2 + e
    yr0 = yf0 + ft + gap_t
    strip_h = min(0.3, 0.5 * (dz1 - dz0))
    sz0, sz1 = 0.5 * (dz0 + dz1) - strip_h / 2, 0.5 * (dz0 + dz1) + strip_h / 2
    zc = 0.5 * (dz0 + dz1)
    # Rear (left) door, opening to +x; its pull strip stays inside the gap between tracks.
    parts.append(PartSpec("door", [box((xa, yr0, dz0), (xa + wd, yr0 + ft, dz1))],
                          [door_color], dmat,
                          JointSpec("prismatic", np.array([1.0, 0.0, 0.0]),
                                    np.array([xa + wd / 2, yr0, zc]), (0.0, travel))))
    parts.append(PartSpec("handle", [box((xa + 0.02, yr0 - 0.005, sz0),
                                         (xa + 0.035, yr0, sz1))],
                          [finish[0]], finish[1], attached_to=1))
    parts.append(PartSpec("door", [box((xb - wd, yf0, dz0), (xb, yf0 + ft, dz1))],
                          [door_color], dmat,
                          JointSpec("prismatic", np.array([-1.0, 0.0, 0.0]),
                                    np.array([xb - wd / 2, yf0, zc]), (0.0, travel))))
    parts.append(PartSpec("handle", [box((xb - 0.035, yf0 - 0.006, sz0),
                                         (xb - 0.02, yf0, sz1))],
                          [finish[0]], finish[1], attached_to=3))
    y_bay = yr0 + ft
    z_lo, z_hi = p + t, h - t
    floors = [(z_lo, 0)]
    if z_hi - z_lo > 0.5:
        zm = z_lo + 0.5 * (z_hi - z_lo - t)
        floors.append((zm + t, len(parts)))
        parts.append(PartSpec("shelf", [box((-w2 + t, y_bay + 0.01, zm), (w2 - t, d2 - tb,
                                                                          zm + t))],
                              [shade(color, rng)], "wood", attached_to=0))
    tops = [f for f, _ in floors[1:]]
    ceilings = [f - t for f in tops] + [z_hi]
    cavs = [Cavity((-w2 + t, y_bay, f), (w2 - t, d2 - tb, ceil), sup, "in", (1, 3))
            for (f, sup), ceil in zip(floors, ceilings)]
    cavs.append(_top_cavity(w2, d2, h))
    return FurnitureAsset("sliding_cabinet", parts, cavities=cavs)


# --- shelf, tables --------------------------------------------------------------------------


def make_shelf(rng: np.random.Generator | None = None, width: float | None = None,
               depth: float | None = None, height: float | None = None,
               n_bays: int | None = None) -> FurnitureAsset:
    """Open bookshelf: carcass ("body": sides, bottom, top, thin back) and fixed "shelf"
    boards, equally spaced; every bay is an open "in" cavity."""
    width = _u(rng, 0.4, 1.2, 0.8) if width is None else width
    depth = _u(rng, 0.24, 0.4, 0.3) if depth is None else depth
    height = _u(rng, 0.7, 1.9, 1.2) if height is None else height
    plinth = _u(rng, 0.04, 0.08, 0.0) if _chance(rng, 0.5) else 0.0
    color = _pick(rng, CABINET_COLORS)
    t, tb = 0.018, 0.006
    w2, d2, h, p = width / 2, depth / 2, height, plinth
    inner = h - p - 2 * t
    if n_bays is None:
        n_bays = max(2, int(round(inner / _u(rng, 0.28, 0.38, 0.33))))
    bay = (inner - (n_bays - 1) * t) / n_bays
    body = [box((-w2, -d2, 0.0), (-w2 + t, d2, h)), box((w2 - t, -d2, 0.0), (w2, d2, h)),
            box((-w2 + t, -d2, p), (w2 - t, d2, p + t)),
            box((-w2 + t, -d2, h - t), (w2 - t, d2, h)),
            box((-w2 + t, d2 - tb, p + t), (w2 - t, d2, h - t))]
    if p > 0:
        body.append(box((-w2 + t, -d2 + 0.02, 0.0), (w2 - t, -d2 + 0.02 + t, p)))
    parts = [PartSpec("body", body, [shade(color, rng)] * len(body), "wood")]
    cavs = []
    z, support = p + t, 0
    for k in range(n_bays):
        cavs.append(Cavity((-w2 + t, -d2, z), (w2 - t, d2 - tb, z + bay), support, "in"))
        z += bay
        if k < n_bays - 1:
            support = len(parts)
            parts.append(PartSpec("shelf", [box((-w2 + t, -d2 + 0.005, z),
                                                (w2 - t, d2 - tb, z + t))],
                                  [shade(color, rng)], "wood", attached_to=0))
            z += t
    cavs.append(_top_cavity(w2, d2, h))
    return FurnitureAsset("shelf", parts, cavities=cavs)


def make_round_table(rng: np.random.Generator | None = None, radius: float | None = None,
                     height: float | None = None, pedestal: bool | None = None,
                     color: RGB | None = None) -> FurnitureAsset:
    """Round table: a cylinder "top" on four square legs or on one pedestal "leg"
    (column + foot disc); its "on" cavity is the square inscribed in the top."""
    radius = _u(rng, 0.35, 0.6, 0.45) if radius is None else radius
    height = _u(rng, 0.7, 0.77, 0.75) if height is None else height
    pedestal = _chance(rng, 0.4) if pedestal is None else pedestal
    color = shade(_pick(rng, CABINET_COLORS[:3]) if color is None else color, rng)
    top_t, sections = _u(rng, 0.02, 0.04, 0.03), 48
    parts = [PartSpec("top", [_cylinder_z(radius, height - top_t, height, sections)], [color],
                      "wood")]
    if pedestal:
        foot_r, foot_t = 0.55 * radius, 0.025
        col = _cylinder_z(_u(rng, 0.035, 0.06, 0.045), foot_t, height - top_t, 24)
        parts.append(PartSpec("leg", [_cylinder_z(foot_r, 0.0, foot_t, 32), col],
                              [color, color], "wood"))
    else:
        leg, rl = _u(rng, 0.04, 0.06, 0.05), 0.6 * radius
        for ang in (0.25, 0.75, 1.25, 1.75):
            cx, cy = rl * math.cos(ang * math.pi), rl * math.sin(ang * math.pi)
            parts.append(PartSpec("leg", [box((cx - leg / 2, cy - leg / 2, 0.0),
                                              (cx + leg / 2, cy + leg / 2, height - top_t))],
                                  [color], "wood"))
    a = radius * math.cos(math.pi / sections) / math.sqrt(2.0)
    return FurnitureAsset("table", parts, cavities=[_top_cavity(a, a, height)])


def make_random_table(rng: np.random.Generator | None = None) -> FurnitureAsset:
    """A seeded table: rectangular (``make_table`` with drawn sizes) or round."""
    if _chance(rng, 0.35):
        return make_round_table(rng)
    width = _u(rng, 0.6, 1.6, 1.0)
    depth = _u(rng, 0.5, min(0.95, width), 0.6)
    t = make_table(rng, width, depth, _u(rng, 0.68, 0.78, 0.75),
                   top_thickness=_u(rng, 0.02, 0.04, 0.03), leg=_u(rng, 0.04, 0.07, 0.05),
                   inset=_u(rng, 0.02, 0.06, 0.04), color=_pick(rng, CABINET_COLORS[:3]))
    h = float(t.bounds()[1, 2])
    return FurnitureAsset(t.label, t.parts, t.source,
                          cavities=[_top_cavity(width / 2, depth / 2, h)])


# --- small objects ----------------------------------------------------------------------------


def make_random_mug(rng: np.random.Generator | None = None) -> AssetSpec:
    """A seeded ceramic mug with a handle."""
    return make_mug(rng, radius=_u(rng, 0.036, 0.046, 0.04), height=_u(rng, 0.085, 0.115, 0.1),
                    wall=_u(rng, 0.003, 0.005, 0.004), color=_pick(rng, MUG_COLORS),
                    handle=True)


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


def make_storage_box(rng: np.random.Generator | None = None) -> AssetSpec:
    """A seeded box with a hinged lid (``make_box(lid=True)``): plastic, PP or wood."""
    material = _pick(rng, ("plastic", "polypropylene", "wood"))
    wall = _u(rng, 0.006, 0.01, 0.008) if material == "wood" else _u(rng, 0.002, 0.004,
                                                                     0.003)
    size = (_u(rng, 0.16, 0.45, 0.22), _u(rng, 0.12, 0.32, 0.16), _u(rng, 0.08, 0.28, 0.10))
    color = _pick(rng, CABINET_COLORS[:3] if material == "wood" else BOX_COLORS)
    return make_box(rng, size, wall, lid=True, color=color, material=material)


# --- appliances -------------------------------------------------------------------------------


def make_oven(rng: np.random.Generator | None = None, width: float | None = None,
              depth: float | None = None, height: float | None = None,
              n_knobs: int | None = None) -> FurnitureAsset:
    """Free-standing oven: steel "body" (shell, cavity floor and ceiling, control panel
    and kick plate), a glass "door" hinged along its bottom edge (positive angles fold it
    down and out), a horizontal door "handle" and "knob"s on the control panel.
    Part order: body, door, handle, knobs."""
    width = _u(rng, 0.5, 0.76, 0.6) if width is None else width
    depth = _u(rng, 0.55, 0.65, 0.6) if depth is None else depth
    height = _u(rng, 0.82, 0.92, 0.86) if height is None else height
    n_knobs = (4 if rng is None else int(rng.integers(2, 6))) if n_knobs is None else n_knobs
    color = shade(_pick(rng, APPLIANCE_COLORS), rng)
    finish = _pick(rng, HANDLE_FINISHES)
    t, ft, g = 0.0012, _u(rng, 0.008, 0.012, 0.01), 0.004
    w2, d2, h = width / 2, depth / 2, height
    z_h = _u(rng, 0.07, 0.12, 0.09)  # hinge height (top of the kick plate)
    z_cp = h - _u(rng, 0.09, 0.14, 0.11)  # bottom of the control panel
    body = _open_shell((-w2, -d2, 0.0), (w2, d2, h), t)
    body += [box((-w2 + t, -d2, t), (w2 - t, -d2 + t, z_h)),  # kick plate
             box((-w2 + t, -d2, z_h), (w2 - t, d2 - t, z_h + t)),  # cavity floor
             box((-w2 + t, -d2, z_cp - t), (w2 - t, d2 - t, z_cp)),  # cavity ceiling
             box((-w2 + t, -d2, z_cp), (w2 - t, -d2 + t, h - t))]  # control panel
    y_out = -d2 - ft
    x0, x1, dz1 = -w2 + g, w2 - g, z_cp - g
    parts = [PartSpec("body", body, [color] * len(body), "steel"),
             PartSpec("door", [box((x0, y_out, z_h), (x1, -d2, dz1))], [shade(DARK_GLASS, rng)],
                      "glass", JointSpec("revolute", np.array([1.0, 0.0, 0.0]),
                                         np.array([0.0, y_out, z_h]), (0.0, 0.5 * math.pi))),
             PartSpec("handle", _handle_meshes(0.0, dz1 - 0.045, y_out, 0.7 * (x1 - x0), False,
                                               stand=0.04),
                      [finish[0]] * 3, finish[1], attached_to=1)]
    zk = 0.5 * (z_cp + h - t)
    rk = min(0.022, 0.3 * (h - t - z_cp))
    for xk in np.linspace(-0.35 * width, 0.35 * width, n_knobs):
        parts.append(_knob_part(float(xk), zk, -d2, rk, 0.022, KNOB_BLACK))
    cavs = [Cavity((-w2 + t, -d2, z_h + t), (w2 - t, d2 - t, z_cp - t), 0, "in", (1,)),
            _top_cavity(w2, d2, h)]
    return FurnitureAsset("oven", parts, cavities=cavs)


def make_microwave(rng: np.random.Generator | None = None, width: float | None = None,
                   depth: float | None = None, height: float | None = None) -> FurnitureAsset:
    """Countertop microwave: steel "body" (shell, a divider between the cooking cavity and
    the control column, a control plate), a "door" (plastic frame and window) hinged on
    its left edge, a vertical door "handle" and two "knob"s. Part order: body, door,
    handle, knobs."""
    width = _u(rng, 0.42, 0.52, 0.48) if width is None else width
    depth = _u(rng, 0.32, 0.40, 0.36) if depth is None else depth
    height = _u(rng, 0.25, 0.32, 0.28) if height is None else height
    color = shade(_pick(rng, APPLIANCE_COLORS), rng)
    frame_color = shade(_pick(rng, ((0.1, 0.1, 0.1), (0.9, 0.9, 0.9), (0.6, 0.6, 0.62))), rng)
    t, ft, g, bw = 0.001, 0.02, 0.003, 0.045
    w2, d2, h = width / 2, depth / 2, height
    x_cp = w2 - _u(rng, 0.09, 0.13, 0.11)
    body = _open_shell((-w2, -d2, 0.0), (w2, d2, h), t)
    body += [box((x_cp - t, -d2, t), (x_cp, d2 - t, h - t)),  # cavity / controls divider
             box((x_cp, -d2, t), (w2 - t, -d2 + t, h - t))]  # control plate
    y_out = -d2 - ft
    x0, x1, z0, z1 = -w2 + g, x_cp - g, g, h - g
    door = [box((x0, y_out, z0), (x0 + bw, -d2, z1)), box((x1 - bw, y_out, z0), (x1, -d2, z1)),
            box((x0 + bw, y_out, z0), (x1 - bw, -d2, z0 + bw)),
            box((x0 + bw, y_out, z1 - bw), (x1 - bw, -d2, z1)),
            box((x0 + bw, y_out + 0.008, z0 + bw), (x1 - bw, y_out + 0.012, z1 - bw))]
    parts = [PartSpec("body", body, [color] * len(body), "steel"),
             PartSpec("door", door, [frame_color] * 4 + [shade(DARK_GLASS, rng)], "plastic",
                      _vertical_hinge(x0, x1, y_out, 0.5 * h, hinge_right=False)),
             PartSpec("handle", _handle_meshes(x1 - 0.022, 0.5 * h, y_out, 0.6 * (z1 - z0), True,
                                               stand=0.025),
                      [frame_color] * 3, "plastic", attached_to=1)]
    xk = 0.5 * (x_cp + w2 - t)
    rk = min(0.02, 0.3 * (w2 - t - x_cp))
    for zk in (0.68 * h, 0.38 * h):
        parts.append(_knob_part(xk, zk, -d2, rk, 0.018, shade(KNOB_BLACK, rng)))
    cavs = [Cavity((-w2 + t, -d2, t), (x_cp - t, d2 - t, h - t), 0, "in", (1,)),
            _top_cavity(w2, d2, h)]
    return FurnitureAsset("microwave", parts, cavities=cavs)


def make_fridge(rng: np.random.Generator | None = None, width: float | None = None,
                depth: float | None = None, height: float | None = None,
                hinge_right: bool | None = None) -> FurnitureAsset:
    """Fridge-freezer: steel "body" (shell and freezer divider), glass "shelf"s in the
    fridge, and two stacked hollow steel "door"s (freezer on top) hinged on the same side,
    each with a vertical "handle". Part order: body, freezer door, handle, fridge door,
    handle, shelves."""
    width = _u(rng, 0.55, 0.7, 0.6) if width is None else width
    depth = _u(rng, 0.6, 0.72, 0.65) if depth is None else depth
    height = _u(rng, 1.45, 1.9, 1.75) if height is None else height
    hinge_right = _chance(rng, 0.5, True) if hinge_right is None else hinge_right
    color = shade(_pick(rng, APPLIANCE_COLORS), rng)
    finish = _pick(rng, HANDLE_FINISHES)
    t, dd, g = 0.001, 0.05, 0.004
    w2, d2, h = width / 2, depth / 2, height
    z_div = h - t - _u(rng, 0.28, 0.36, 0.32) * h  # bottom of the freezer divider
    body = _open_shell((-w2, -d2, 0.0), (w2, d2, h), t)
    body.append(box((-w2 + t, -d2, z_div), (w2 - t, d2 - t, z_div + t)))
    parts = [PartSpec("body", body, [color] * len(body), "steel")]
    y_out = -d2 - dd
    x0, x1 = -w2 + 0.002, w2 - 0.002
    bands = [(z_div + t / 2 + g / 2, h - 0.004, "bottom", 0.25),
             (0.012, z_div + t / 2 - g / 2, "top", 0.35)]
    door_ids = []
    for fz0, fz1, at, length in bands:
        k = len(parts)
        door_ids.append(k)
        shell = _open_shell((x0, y_out, fz0), (x1, -d2, fz1), t, front=True)
        parts.append(PartSpec("door", shell, [color] * 6, "steel",
                              _vertical_hinge(x0, x1, y_out, 0.5 * (fz0 + fz1), hinge_right)))
        parts.append(_door_handle(x0, x1, fz0, fz1, y_out, hinge_right, length, at, finish, k))
    n_sh = 2 if rng is None else int(rng.integers(2, 4))
    ts = 0.004
    floor, support, cavs = t, 0, []
    step = (z_div - t - n_sh * ts) / (n_sh + 1)
    for _ in range(n_sh):
        cavs.append(Cavity((-w2 + t, -d2, floor), (w2 - t, d2 - t, floor + step), support, "in",
                           (door_ids[1],)))
        support = len(parts)
        parts.append(PartSpec("shelf", [box((-w2 + t, -d2 + 0.03, floor + step),
                                            (w2 - t, d2 - t, floor + step + ts))],
                              [shade(GLASS_TINT, rng)], "glass", attached_to=0))
        floor += step + ts
    cavs.append(Cavity((-w2 + t, -d2, floor), (w2 - t, d2 - t, z_div), support, "in",
                       (door_ids[1],)))
    cavs.append(Cavity((-w2 + t, -d2, z_div + t), (w2 - t, d2 - t, h - t), 0, "in",
                       (door_ids[0],)))
    cavs.append(_top_cavity(w2, d2, h))
    return FurnitureAsset("fridge", parts, cavities=cavs)


# --- catalogue --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Category:
    """A catalogue entry: seeded builder, where the composer puts it ("wall": back to a
    wall, front out; "floor": free-standing; "surface": on a top or in a cavity), whether
    it has "in" cavities, and the plausible empty mass range (kg) its builds fall in."""

    build: Callable[[np.random.Generator], AssetSpec]
    placement: str
    holds: bool
    mass_kg: tuple[float, float]


CATEGORIES: dict[str, Category] = {
    "cabinet": Category(make_front_cabinet, "wall", True, (10.0, 80.0)),
    "drawer_cabinet": Category(make_drawer_cabinet, "wall", True, (10.0, 80.0)),
    "sliding_cabinet": Category(make_sliding_cabinet, "wall", True, (15.0, 80.0)),
    "shelf": Category(make_shelf, "wall", True, (8.0, 80.0)),
    "fridge": Category(make_fridge, "wall", True, (30.0, 120.0)),
    "oven": Category(make_oven, "wall", True, (20.0, 80.0)),
    "table": Category(make_random_table, "floor", False, (5.0, 60.0)),
    "microwave": Category(make_microwave, "surface", True, (4.0, 25.0)),
    "box": Category(make_storage_box, "surface", True, (0.05, 6.0)),
    "mug": Category(make_random_mug, "surface", False, (0.2, 0.6)),
    "bottle": Category(make_bottle, "surface", False, (0.01, 1.0)),
}

PROCEDURAL_ASSETS: dict[str, Callable[[np.random.Generator], AssetSpec]] = {
    name: cat.build for name, cat in CATEGORIES.items()}


def placement(category: str) -> str:
    """Where the composer puts ``category``: "wall", "floor" or "surface"."""
    return CATEGORIES[category].placement


def can_hold(category: str) -> bool:
    """Whether ``category`` has "in" cavities small objects can be put into."""
    return CATEGORIES[category].holds


__all__ = [
    "CATEGORIES", "GAUGES", "OPEN_HEADROOM", "PROCEDURAL_ASSETS", "CabinetDims", "Category",
    "Cavity", "FrontRow", "FurnitureAsset", "can_hold", "cavities", "interiors", "make_bottle",
    "make_box", "make_cabinet", "make_drawer_cabinet", "make_fridge", "make_front_cabinet",
    "make_microwave", "make_mug", "make_oven", "make_random_mug", "make_random_table",
    "make_round_table", "make_shelf", "make_sliding_cabinet", "make_storage_box", "make_table",
    "placement",
]
