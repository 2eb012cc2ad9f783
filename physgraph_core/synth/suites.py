"""Fixed-seed benchmark suites (``physgraph bench-data``) and single-scene recipes.

A recipe names everything a scene depends on (seed, frames, size, trajectory, required
assets); it is written to ``gt/recipe.json`` inside the scene, and a suite folder gets a
``suite.json`` manifest. Writing a suite resumes: a scene folder whose recipe equals the
wanted one is kept (scene folders appear atomically, so an existing one is complete).
Asset paths are stored relative to the shared data folder (``$PHYSGRAPH_DATA``) so a
suite means the same thing on every machine; where that folder is absent the file assets
are left out and the manifest says so.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from ..atomic import write_json
from .compose import AssetEntry, ComposeOptions, compose_scene
from .materials import data_dir
from .writer import write_scene

GENERATOR_VERSION = 1
DATA_PREFIX = "$PHYSGRAPH_DATA/"


@dataclass(frozen=True)
class SceneRecipe:
    """Everything that determines one benchmark scene."""

    name: str
    seed: int
    frames: int = 300
    width: int = 640
    height: int = 480
    trajectory: str = "auto"
    required: tuple[str, ...] = ()  # entry names that must appear
    assets: tuple[str, ...] = ()  # asset files (DATA_PREFIX-relative or absolute)
    procedural: bool = True
    counts: tuple[int, int, int] | None = None  # wall, floor, small objects (None: seeded)
    room: tuple[float, float] | None = None  # room half extents x, y in m (None: seeded)
    min_visible_frames: int | None = None  # of the sampled frames (None: the default 3)
    visibility_samples: int | None = None  # frames sampled for visibility (None: 24)
    generator_version: int = GENERATOR_VERSION

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["required"], d["assets"] = list(self.required), list(self.assets)
        for key in ("counts", "room", "min_visible_frames", "visibility_samples"):  # overrides: only when set
            if d[key] is None:
                del d[key]
            elif isinstance(d[key], tuple):
                d[key] = list(d[key])
        return d

    def options(self) -> ComposeOptions:
        extra: dict[str, Any] = {}
        if self.counts is not None:
            w, f, n = self.counts
            extra.update(n_wall=(w, w), n_floor=(f, f), n_small=(n, n))
        if self.room is not None:
            extra.update(room_half_x=(self.room[0], self.room[0]),
                         room_half_y=(self.room[1], self.room[1]))
        if self.min_visible_frames is not None:
            extra["min_visible_frames"] = self.min_visible_frames
        if self.visibility_samples is not None:
            extra["visibility_samples"] = self.visibility_samples
        return ComposeOptions(frames=self.frames, width=self.width, height=self.height,
                              trajectory=self.trajectory, **extra)


def resolve_asset(path: str) -> Path:
    return data_dir() / path[len(DATA_PREFIX):] if path.startswith(DATA_PREFIX) else Path(path)


def write_recipe(recipe: SceneRecipe, entries: list[AssetEntry], out: Path,
                 progress: bool = True) -> Path:
    """Compose and render ``recipe`` into the scene folder ``out`` (atomically)."""
    spec = compose_scene(recipe.seed, entries, recipe.options(), recipe.required)
    return write_scene(spec, out, progress=progress,
                       extra_json={"gt/recipe.json": recipe.to_json()})


# Every file asset of the shared data folder, for the full suite.
FILE_ASSETS: tuple[str, ...] = tuple(DATA_PREFIX + p for p in (
    "habitat_articulated/fridge/fridge.urdf",
    "habitat_articulated/kitchen_counter/kitchen_counter.urdf",
    "habitat_articulated/cabinet/cabinet.urdf",
    "habitat_articulated/doors/door1.urdf",
    "habitat_articulated/doors/door2.urdf",
    "habitat_articulated/doors/door3.urdf",
    "habitat_articulated/doors/doubledoor.urdf",
    "partnet_mobility_3763/mobility.urdf",
))


def _ci() -> list[SceneRecipe]:
    small = dict(frames=10, width=320, height=240)
    return [
        SceneRecipe("ci_000", seed=1000, trajectory="orbit", **small),
        SceneRecipe("ci_001", seed=1001, trajectory="walk",
                    assets=(FILE_ASSETS[1],), **small),
        SceneRecipe("ci_002", seed=1002, trajectory="walk",
                    assets=(FILE_ASSETS[0], FILE_ASSETS[7]), **small),
    ]


def _full() -> list[SceneRecipe]:
    from .furniture import PROCEDURAL_ASSETS

    cats = sorted(PROCEDURAL_ASSETS)
    out = []
    for i in range(20):
        out.append(SceneRecipe(f"full_{i:03d}", seed=2000 + i,
                               trajectory="orbit" if i % 2 == 0 else "walk",
                               assets=(FILE_ASSETS[i % len(FILE_ASSETS)],),
                               required=(cats[i % len(cats)],)))
    return out


def _scaling() -> list[SceneRecipe]:
    """Walk-throughs of a room with ~10 objects and of a corridor with ~100, for the
    cost-per-frame-against-map-size figure of ``physgraph bench``.

    The corridor is as wide as the room and as densely furnished, so a frame shows about
    as much in both and the figure measures the map's size, not the view's content: a
    square hall of the same object count (long sight lines) shows three times as many
    objects per frame. Its walk is twice as long, so the camera moves at a similar speed,
    and visibility is sampled on 100 frames so the far end's objects are not dropped.
    """
    return [
        SceneRecipe("scale_010", seed=3000, frames=200, trajectory="walk",
                    counts=(5, 2, 6), room=(2.8, 2.4)),
        SceneRecipe("scale_100", seed=3001, frames=400, trajectory="walk",
                    counts=(50, 14, 56), room=(28.0, 2.4), min_visible_frames=1,
                    visibility_samples=100),
    ]


SUITES = {"ci": _ci, "full": _full, "scaling": _scaling}


def suite_recipes(name: str) -> list[SceneRecipe]:
    if name not in SUITES:
        raise KeyError(f"unknown suite {name!r}; known: {sorted(SUITES)}")
    return SUITES[name]()


def _available(recipe: SceneRecipe) -> SceneRecipe:
    """The recipe without the file assets this machine lacks."""
    return replace(recipe, assets=tuple(a for a in recipe.assets if resolve_asset(a).is_file()))


def recipe_entries(recipe: SceneRecipe) -> tuple[list[AssetEntry], SceneRecipe]:
    """The composer entries of a recipe, and the recipe with its file entries required."""
    from .catalog import asset_entries

    entries, names = asset_entries([resolve_asset(a) for a in recipe.assets],
                                   procedural=recipe.procedural)
    return entries, replace(recipe, required=tuple(dict.fromkeys((*recipe.required, *names))))


def write_suite(name: str, out: Path, progress: bool = True) -> dict[str, Any]:
    """Write (or resume) suite ``name`` under ``out``; returns the manifest."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scenes = []
    for recipe in suite_recipes(name):
        recipe = _available(recipe)
        entries, full = recipe_entries(recipe)
        folder = out / recipe.name
        done = folder / "gt" / "recipe.json"
        if not (done.is_file() and json.loads(done.read_text()) == full.to_json()):
            if progress:
                print(f"[{name}] {recipe.name}: seed {recipe.seed}, {recipe.frames} frames")
            write_recipe(full, entries, folder, progress=progress)
        scenes.append(full.to_json())
    manifest = {"suite": name, "generator_version": GENERATOR_VERSION,
                "data_dir_present": data_dir().is_dir(), "scenes": scenes}
    write_json(out / "suite.json", manifest)
    return manifest


__all__ = ["FILE_ASSETS", "SUITES", "SceneRecipe", "suite_recipes", "write_recipe",
           "write_suite"]
