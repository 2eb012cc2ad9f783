"""The box a drawer's joint says is behind its front.

A scan of a closed cabinet sees a drawer's front panel only. The joint says more: a part
that slides out along its own face normal by ``travel`` metres has a body at least that
deep behind the front: four walls (bottom, two sides, back) inset from the front's edges.
The pipeline counts their area in the drawer's share of the object's mass (a drawer is a
box, not a panel); the MuJoCo and URDF exporters add them as thin collision boxes inside
the drawer's body, the front staying the visual (parts of one object never collide with
each other, so the walls may pass through the carcass).

A sliding door is prismatic too, but slides along its face: it is told apart by the front
being thin along the joint axis (under ``THIN`` of its smaller in-plane side).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physgraph_core.types import PartNode

THIN = 0.3  # the front's depth along the axis, as a share of its smaller in-plane side
WALL_M = 0.01  # wall thickness
INSET_M = 0.01  # walls sit this far inside the front's edges
SIDE_HEIGHT = 0.7  # the sides and the back rise to this share of the front's height


@dataclass(frozen=True)
class Wall:
    """A box in world coordinates: centre, half sizes along (x axis, y axis, x cross y)."""

    name: str
    center: np.ndarray
    half: np.ndarray
    x_axis: np.ndarray
    y_axis: np.ndarray


def _frame(axis: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit (out, vertical, across): ``out`` = the joint axis, ``vertical`` = up made
    perpendicular to it (any perpendicular when up is along the axis)."""
    out = axis / np.linalg.norm(axis)
    vertical = up - (up @ out) * out
    if np.linalg.norm(vertical) < 1e-6:
        vertical = np.cross(out, [1.0, 0.0, 0.0] if abs(out[0]) < 0.9 else [0.0, 1.0, 0.0])
    vertical = vertical / np.linalg.norm(vertical)
    return out, vertical, np.cross(out, vertical)


def drawer_walls(part: PartNode, up: np.ndarray) -> list[Wall]:
    """The walls of ``part`` if it is a drawer (prismatic, sliding out along its face
    normal, with points), in world coordinates; else none."""
    j = part.joint
    if j is None or j.type != "prismatic" or part.points is None or len(part.points) < 8:
        return []
    lo, hi = (float(v) for v in j.limits)
    depth = hi - lo
    if not depth > 2 * WALL_M:
        return []
    opens = 1.0 if abs(hi) >= abs(lo) else -1.0  # the drawer comes out along +axis or -axis
    out, vertical, across = _frame(opens * np.asarray(j.axis, float), np.asarray(up, float))
    pts = np.asarray(part.points, float)
    s1, s2, s3 = pts @ out, pts @ vertical, pts @ across
    a1 = float(s1.min())
    a2, b2 = float(s2.min()) + INSET_M, float(s2.max()) - INSET_M
    a3, b3 = float(s3.min()) + INSET_M, float(s3.max()) - INSET_M
    if float(s1.max()) - a1 > THIN * min(b2 - a2, b3 - a3) or b2 - a2 < 4 * WALL_M or \
            b3 - a3 < 4 * WALL_M:
        return []  # a sliding door or a sliver: not a drawer
    top = a2 + SIDE_HEIGHT * (b2 - a2)

    def wall(name: str, r1: tuple[float, float], r2: tuple[float, float],
             r3: tuple[float, float]) -> Wall:
        c = np.array([sum(r1), sum(r2), sum(r3)]) / 2
        half = np.array([r1[1] - r1[0], r2[1] - r2[0], r3[1] - r3[0]]) / 2
        return Wall(name, c[0] * out + c[1] * vertical + c[2] * across, half, out, vertical)

    back = a1 - depth
    return [
        wall("bottom", (back, a1), (a2, a2 + WALL_M), (a3, b3)),
        wall("side_a", (back, a1), (a2, top), (a3, a3 + WALL_M)),
        wall("side_b", (back, a1), (a2, top), (b3 - WALL_M, b3)),
        wall("back", (back, back + WALL_M), (a2, top), (a3, b3)),
    ]


def drawer_wall_area(part: PartNode, up: np.ndarray) -> float:
    """The area (m^2) of the walls behind a drawer's front, one face each (a wall's two
    largest sides); 0 for a part that is not a drawer."""
    return float(sum(np.prod(np.sort(2.0 * w.half)[1:]) for w in drawer_walls(part, up)))
