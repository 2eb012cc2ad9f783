"""Tables: rectangular (``make_table``), round on legs or a pedestal
(``make_round_table``) and the seeded mix of both the catalogue draws from.
"""

from __future__ import annotations

import math

import numpy as np

from ..assets import RGB, AssetSpec, PartSpec, box, shade
from .parts import (CABINET_COLORS, TABLE_WOOD, FurnitureAsset, _chance, _cylinder_z, _pick,
                    _top_cavity, _u)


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
