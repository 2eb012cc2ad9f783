"""Camera trajectories for synthetic scans: the demo's arc, a room orbit and a walk-through.

All poses are camera-to-world with OpenCV axes (x right, y down, z forward). The room
trajectories imitate a handheld scan: a smooth path (periodic cubic splines through
seeded waypoints) plus a small smooth shake (a few low-frequency sinusoids with seeded
phases), so consecutive frames overlap like a real capture at 30 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.interpolate import CubicSpline

from physgraph_core.geometry import look_at


class Trajectory(Protocol):
    """A camera path: ``n`` camera-to-world poses (OpenCV axes) for ``n`` frames."""

    def poses(self, n_frames: int) -> list[np.ndarray]: ...


@dataclass(frozen=True)
class CameraPath:
    """The demo's smooth arc around ``target``; angle 0 looks from -y towards +y."""

    target: tuple[float, float, float]
    radius: float = 2.7
    radius_amp: float = 0.25
    height: float = 1.45
    height_amp: float = 0.10
    angle_start_deg: float = -55.0
    angle_end_deg: float = 55.0

    def pose(self, s: float) -> np.ndarray:
        """Pose at path parameter s in [0, 1]."""
        phi = math.radians(self.angle_start_deg + (self.angle_end_deg - self.angle_start_deg) * s)
        r = self.radius + self.radius_amp * math.sin(math.pi * s)
        tgt = np.asarray(self.target, dtype=np.float64)
        eye = np.array([tgt[0] + r * math.sin(phi), tgt[1] - r * math.cos(phi),
                        self.height + self.height_amp * math.sin(2 * math.pi * s)])
        return look_at(eye, tgt)

    def poses(self, n_frames: int) -> list[np.ndarray]:
        """``n_frames`` evenly spaced poses along the arc (one frame: the arc's middle)."""
        if n_frames <= 1:
            return [self.pose(0.5)] * max(n_frames, 0)
        return [self.pose(i / (n_frames - 1)) for i in range(n_frames)]


@dataclass(frozen=True)
class Shake:
    """Smooth handheld shake: per axis, three sinusoids of seeded frequency and phase.

    ``position_m`` and ``angle_deg`` are the amplitudes of the eye offset and of the
    look-target offset (as an angle seen from the eye)."""

    seed: int
    position_m: float = 0.015
    angle_deg: float = 1.0

    def offsets(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(eye offsets (N, 3), unit-distance target offsets (N, 3)) at path params s."""
        rng = np.random.default_rng(self.seed)
        freq = rng.uniform(2.0, 9.0, (2, 3, 3))
        phase = rng.uniform(0.0, 2 * np.pi, (2, 3, 3))
        waves = np.sin(2 * np.pi * freq[None] * s[:, None, None, None] + phase[None])
        w = waves.mean(axis=-1)  # (N, 2, 3) in about [-1, 1]
        return self.position_m * w[:, 0], math.radians(self.angle_deg) * w[:, 1]


@dataclass(frozen=True)
class SplinePath:
    """Eye and look-target waypoints joined by closed (periodic) cubic splines.

    Waypoints are spaced by their chord length so the speed along the path is roughly
    even; the shake is added after interpolation."""

    eyes: tuple[tuple[float, float, float], ...]
    targets: tuple[tuple[float, float, float], ...]
    shake: Shake | None = None
    closed: bool = True

    def poses(self, n_frames: int) -> list[np.ndarray]:
        if n_frames <= 0:
            return []
        eyes, tgts = np.asarray(self.eyes, float), np.asarray(self.targets, float)
        if self.closed:
            eyes, tgts = np.vstack([eyes, eyes[:1]]), np.vstack([tgts, tgts[:1]])
        seg = np.linalg.norm(np.diff(eyes, axis=0), axis=1) + 0.5 * np.linalg.norm(
            np.diff(tgts, axis=0), axis=1) + 1e-6
        knots = np.concatenate([[0.0], np.cumsum(seg)])
        knots /= knots[-1]
        bc = "periodic" if self.closed else "not-a-knot"
        eye_f = CubicSpline(knots, eyes, bc_type=bc)
        tgt_f = CubicSpline(knots, tgts, bc_type=bc)
        end = 1.0 - 1.0 / n_frames if self.closed else 1.0
        s = np.linspace(0.0, end, n_frames) if n_frames > 1 else np.array([0.0])
        e, t = eye_f(s), tgt_f(s)
        if self.shake is not None:
            de, dt = self.shake.offsets(s)
            dist = np.linalg.norm(t - e, axis=1, keepdims=True)
            e, t = e + de, t + dt * dist
        return [look_at(a, b) for a, b in zip(e, t)]


def orbit_path(center: np.ndarray, half_extent: np.ndarray, seed: int, height: float = 1.45,
               look_height: float = 0.6, n_waypoints: int = 12) -> SplinePath:
    """A loop around the room centre looking outwards at the walls (a perimeter scan).

    The eye runs on an ellipse at 30-40 % of the room's half extents; the target on one at
    ~95 %, a little ahead of the eye, so every wall (and what stands against it) passes
    through the view once per loop."""
    rng = np.random.default_rng(seed)
    c, h = np.asarray(center, float), np.asarray(half_extent, float)
    start = rng.uniform(0.0, 2 * np.pi)
    direction = 1.0 if rng.uniform() < 0.5 else -1.0
    eyes, tgts = [], []
    for k in range(n_waypoints):
        a = start + direction * 2 * np.pi * k / n_waypoints
        r_eye = rng.uniform(0.30, 0.40)
        eyes.append((c[0] + r_eye * h[0] * math.cos(a), c[1] + r_eye * h[1] * math.sin(a),
                     height + rng.uniform(-0.08, 0.08)))
        b = a + direction * math.radians(25.0)
        tgts.append((c[0] + 0.95 * h[0] * math.cos(b), c[1] + 0.95 * h[1] * math.sin(b),
                     look_height + rng.uniform(-0.1, 0.1)))
    return SplinePath(tuple(eyes), tuple(tgts), Shake(seed + 1))


def walk_path(viewpoints: list[tuple[np.ndarray, np.ndarray]], seed: int) -> SplinePath:
    """A walk-through visiting (eye, target) viewpoints in order and back to the start."""
    rng = np.random.default_rng(seed)
    eyes = tuple(tuple(float(x) for x in e + rng.uniform(-0.05, 0.05, 3)) for e, _ in viewpoints)
    tgts = tuple(tuple(float(x) for x in t) for _, t in viewpoints)
    return SplinePath(eyes, tgts, Shake(seed + 1))


__all__ = ["CameraPath", "Shake", "SplinePath", "Trajectory", "look_at", "orbit_path",
           "walk_path"]
