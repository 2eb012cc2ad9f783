"""Cabinets and shelves: the reference cabinet (``make_cabinet``: one drawer over one
door, ``CabinetDims``), cabinets with a grid of drawer and door fronts
(``make_front_cabinet``, ``FrontRow``, ``make_drawer_cabinet``), the sliding-door
sideboard and the open bookshelf.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..assets import RGB, AssetSpec, JointSpec, PartSpec, box, shade
from .parts import (_DOWN_Y, CABINET_COLORS, FILING_COLORS, GLASS_TINT, HANDLE_FINISHES,
                    STEEL_GREY, WOOD, Cavity, FurnitureAsset, _chance, _door_handle,
                    _handle_meshes, _pick, _top_cavity, _u, _vertical_hinge)


# --- reference cabinet --------------------------------------------------------------------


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


# --- shelf --------------------------------------------------------------------------------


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
