"""Shared pieces of the procedural furniture: colours and palettes, cavities
(``Cavity``, ``FurnitureAsset``, ``cavities``, ``interiors``), seeded draws and the
part primitives the builders share (bar handles, knobs, door hinges, box shells).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
import trimesh

from ..assets import RGB, AssetSpec, JointSpec, PartSpec, box

_T = TypeVar("_T")

# Colours (linear-ish RGB in [0, 1]).
WOOD: RGB = (0.62, 0.44, 0.27)
STEEL_GREY: RGB = (0.72, 0.73, 0.76)
TABLE_WOOD: RGB = (0.45, 0.30, 0.18)
MUG_RED: RGB = (0.85, 0.12, 0.10)
BOX_BLUE: RGB = (0.15, 0.35, 0.80)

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


# --- cavities -----------------------------------------------------------------------------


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


# --- seeded draws -------------------------------------------------------------------------


def _u(rng: np.random.Generator | None, lo: float, hi: float, default: float) -> float:
    """A seeded uniform draw, or ``default`` without an rng."""
    return default if rng is None else float(rng.uniform(lo, hi))


def _pick(rng: np.random.Generator | None, options: Sequence[_T], default: int = 0) -> _T:
    return options[default] if rng is None else options[int(rng.integers(len(options)))]


def _chance(rng: np.random.Generator | None, p: float, default: bool = False) -> bool:
    return default if rng is None else bool(rng.random() < p)


# --- part primitives ----------------------------------------------------------------------


def _cylinder_z(radius: float, z0: float, z1: float, sections: int, x: float = 0.0,
                y: float = 0.0) -> trimesh.Trimesh:
    m = trimesh.creation.cylinder(radius=radius, height=z1 - z0, sections=sections)
    m.apply_translation((x, y, (z0 + z1) / 2))
    return m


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
