"""Appliances: a free-standing oven, a countertop microwave and a fridge-freezer,
steel shells with hinged doors, handles and knobs.
"""

from __future__ import annotations

import math

import numpy as np

from ..assets import JointSpec, PartSpec, box, shade
from .parts import (APPLIANCE_COLORS, DARK_GLASS, GLASS_TINT, HANDLE_FINISHES, KNOB_BLACK,
                    Cavity, FurnitureAsset, _chance, _door_handle, _handle_meshes, _knob_part,
                    _open_shell, _pick, _top_cavity, _u, _vertical_hinge)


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
