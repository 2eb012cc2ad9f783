"""What a randomised scene looks like: textures, colours and specularity per mesh, and lights.

Domain randomisation (issue 15) needs the same scene description to drive both renderers,
so the look is data here, drawn once per scene from a seeded generator, and each renderer
turns it into pixels its own way (the open3d ray caster samples textures at hit points;
the MuJoCo renderer bakes them into materials with box-projected texture coordinates).
A scene without an ``Appearance`` keeps the flat-shaded look of the fixed suites.

Meshes are keyed by ``(object id, mesh index)`` in ``PlacedObject.world_meshes()`` order;
room structure (floor, walls) by ``(0, index in SceneGeometry.structure)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .assets import RGB

if TYPE_CHECKING:
    from .scene import SceneGeometry
    from .textures import Texture, TextureLibrary

MeshKey = tuple[int, int]


@dataclass(frozen=True)
class Light:
    """A directional light: unit ``direction`` towards the light, colour, intensity."""

    direction: tuple[float, float, float]
    color: RGB
    intensity: float


@dataclass(frozen=True)
class Surface:
    """The look of one mesh: base colour (multiplies the texture where there is one) and
    Blinn-Phong specularity (``specular`` 0 = matte)."""

    color: RGB
    texture: "Texture | None" = None
    specular: float = 0.0
    shininess: float = 32.0


@dataclass(eq=False)
class Appearance:
    """The drawn look of a scene: a surface per mesh key, lights, ambient and headlight."""

    surfaces: dict[MeshKey, Surface]
    lights: tuple[Light, ...]
    ambient: float = 0.3
    headlight: float = 0.15

    def to_json(self) -> dict[str, Any]:
        """A readable record of the draw (texture names, not pixels) for the scene folder."""
        return {
            "version": 1, "ambient": self.ambient, "headlight": self.headlight,
            "lights": [{"direction": list(li.direction), "color": list(li.color),
                        "intensity": li.intensity} for li in self.lights],
            "surfaces": {f"{k[0]}:{k[1]}": {
                "color": [round(c, 4) for c in s.color],
                "texture": None if s.texture is None else s.texture.name,
                "tile_m": None if s.texture is None else s.texture.tile_m,
                "specular": s.specular} for k, s in sorted(self.surfaces.items())},
        }


@dataclass(frozen=True)
class AppearanceOptions:
    """How wide the randomisation of the look is."""

    p_texture_furniture: float = 0.6  # share of furniture parts that get a texture
    p_recolor: float = 0.35  # share of untextured meshes whose colour is redrawn at random
    color_jitter: float = 0.10
    lights: tuple[int, int] = (1, 3)  # inclusive range of directional lights
    p_shiny: float = 0.3  # share of parts with a specular highlight


def _unit(v: np.ndarray) -> tuple[float, float, float]:
    v = v / np.linalg.norm(v)
    return (float(v[0]), float(v[1]), float(v[2]))


def _color(c: np.ndarray) -> RGB:
    c = np.clip(c, 0.0, 1.0)
    return (float(c[0]), float(c[1]), float(c[2]))


def draw_lights(rng: np.random.Generator, count: tuple[int, int]) -> tuple[Light, ...]:
    """1-3 lights from above at seeded azimuth and elevation, warm to cool white or
    faintly tinted, the first the strongest."""
    n = int(rng.integers(count[0], count[1] + 1))
    out = []
    for i in range(n):
        az = rng.uniform(-math.pi, math.pi)
        el = rng.uniform(math.radians(25), math.radians(80))
        d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        temp = rng.uniform(-1.0, 1.0)  # warm (-) to cool (+)
        col = np.array([1.0 - 0.12 * max(temp, 0), 0.97, 1.0 - 0.15 * max(-temp, 0)])
        col = col + rng.uniform(-0.05, 0.05, 3)
        out.append(Light(_unit(d), _color(col), float(rng.uniform(0.35, 0.65) / (1 + 0.5 * i))))
    return tuple(out)


def _part_look(rng: np.random.Generator, library: "TextureLibrary",
               options: AppearanceOptions) -> tuple[str, Any, float, float]:
    """One part's draw: ("texture", Texture) with ``p_texture_furniture``, else
    ("recolor", rgb) with ``p_recolor``, else ("jitter", offset); plus specularity."""
    if rng.uniform() < options.p_texture_furniture:
        look: tuple[str, Any] = ("texture", library.draw(rng, "furniture"))
    elif rng.uniform() < options.p_recolor:
        look = ("recolor", rng.uniform(0.05, 0.95, 3))
    else:
        look = ("jitter", rng.uniform(-options.color_jitter, options.color_jitter, 3))
    shiny = rng.uniform() < options.p_shiny
    return (*look, float(rng.uniform(0.3, 0.8)) if shiny else 0.0,
            float(rng.uniform(16, 96)))


def draw_appearance(geometry: "SceneGeometry", rng: np.random.Generator,
                    library: "TextureLibrary",
                    options: AppearanceOptions = AppearanceOptions()) -> Appearance:
    """A seeded look for every mesh of ``geometry``: floor and walls always textured;
    each furniture part (all its meshes alike) textured, recoloured or jittered, some
    parts shiny; plus lights."""
    surfaces: dict[MeshKey, Surface] = {}
    wall_tex = library.draw(rng, "wall")  # one texture for all walls, as in a real room
    for i, s in enumerate(geometry.structure):
        floor = s.label == "floor"
        tex = library.draw(rng, "floor") if floor else wall_tex
        tint = np.ones(3) - rng.uniform(0.0, 0.25, 3)
        surfaces[(0, i)] = Surface(_color(tint), tex, specular=float(rng.uniform(0, 0.3)))
    for obj in geometry.objects:
        looks: dict[int, tuple[str, Any, float, float]] = {}  # part id -> its one draw
        for k, (_mesh, color, pid) in enumerate(obj.world_meshes()):
            if pid not in looks:  # decided on the part's first mesh, for all of them
                looks[pid] = _part_look(rng, library, options)
            kind, value, specular, shininess = looks[pid]
            base = np.asarray(color, dtype=np.float64)
            tex = value if kind == "texture" else None
            if kind == "texture":  # the texture keeps the meshes' own shading apart
                col = 0.55 + 0.45 * base
            elif kind == "recolor":
                col = value
            else:
                col = base + value
            surfaces[(obj.id, k)] = Surface(_color(col), tex, specular=specular,
                                            shininess=shininess)
    return Appearance(surfaces, draw_lights(rng, options.lights),
                      ambient=float(rng.uniform(0.2, 0.4)),
                      headlight=float(rng.uniform(0.05, 0.2)))


__all__ = ["Appearance", "AppearanceOptions", "Light", "MeshKey", "Surface", "draw_appearance",
           "draw_lights"]
