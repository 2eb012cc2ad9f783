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

from physgraph_core.atomic import write_json
from physgraph_core.errors import ConfigError, InputError
from physgraph_core.progress import progress_task
from .compose import AssetEntry, ComposeOptions, RandomizeOptions, compose_scene
from .materials import data_dir
from .sensor import SensorModel
from .writer import check_replaceable, is_scene_folder, write_scene

GENERATOR_VERSION = 1
RANDOMIZE_VERSION = 1  # bump when the randomiser's ranges or draws change
RENDERERS = ("open3d", "mujoco")
ROLE_SUITES = ("train", "dev", "heldout")  # these need every asset: no silent drop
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
    renderer: str = "open3d"  # "open3d" (ray caster) or "mujoco" (OpenGL, shadows)
    randomize: bool = False  # textures, lights, camera, joint states, clutter
    sensor: bool = False  # the structured-light depth-sensor model on the written depth
    textures: str | None = None  # image-texture set of a randomised scene (TEXTURE_SETS)

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["required"], d["assets"] = list(self.required), list(self.assets)
        for key in ("counts", "room", "min_visible_frames", "visibility_samples"):  # overrides: only when set
            if d[key] is None:
                del d[key]
            elif isinstance(d[key], tuple):
                d[key] = list(d[key])
        # fields newer than the fixed suites: written only when set, so those suites'
        # recipes (and the files that compare them) stay byte-identical
        for key, default in (("renderer", "open3d"), ("randomize", False), ("sensor", False),
                             ("textures", None)):
            if d[key] == default:
                del d[key]
        # what the flags stand for, so a resumed suite notices when any of it changes
        if self.randomize:
            d["randomize_version"] = RANDOMIZE_VERSION
        if self.textures is not None:
            d["texture_images"] = list(texture_set(self.textures))
        if self.sensor:
            d["sensor_model"] = SensorModel().to_json()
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
        if self.renderer not in RENDERERS:
            raise ConfigError(f"renderer {self.renderer!r} of recipe {self.name!r} is not one "
                              f"of {list(RENDERERS)}")
        if self.randomize:
            images = None if self.textures is None else texture_set(self.textures)
            # clutter only beside procedural furniture: a scene of named assets only (the
            # held-out suite) holds nothing else
            clutter = RandomizeOptions.clutter if self.procedural else (0, 0)
            extra["randomize"] = RandomizeOptions(texture_images=images, clutter=clutter)
        elif self.textures is not None:
            raise ConfigError(f"recipe {self.name!r}: textures need randomize")
        if self.sensor:
            extra["sensor"] = SensorModel()
        return ComposeOptions(frames=self.frames, width=self.width, height=self.height,
                              trajectory=self.trajectory, renderer=self.renderer, **extra)


def resolve_asset(path: str) -> Path:
    return data_dir() / path[len(DATA_PREFIX):] if path.startswith(DATA_PREFIX) else Path(path)


def write_recipe(recipe: SceneRecipe, entries: list[AssetEntry], out: Path,
                 progress: bool = True, force: bool = False) -> Path:
    """Compose and render ``recipe`` into the scene folder ``out`` (atomically); a file or
    a folder that is not a scene stops it unless ``force`` (``check_replaceable``)."""
    check_replaceable(Path(out), force)  # before minutes of composing
    spec = compose_scene(recipe.seed, entries, recipe.options(), recipe.required)
    return write_scene(spec, out, progress=progress,
                       extra_json={"gt/recipe.json": recipe.to_json()}, force=force)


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


# --- Suites with roles (issue 15): train to learn, dev to tune, heldout only to report. ---
# The held-out domain shares nothing with train and dev but the room builder: its assets
# (Meta-World MJCF models and two habitat URDFs) and its image textures are used by no
# train or dev scene, it is rendered by MuJoCo only, and half of it has sensor noise.
# Caveat kept in docs/benchmark.md: the two habitat files were in the `full` suite that
# earlier stops tuned on, so only the Meta-World assets were never seen by any rule.
HABITAT_HELDOUT: tuple[str, ...] = (FILE_ASSETS[0], FILE_ASSETS[6])  # fridge, doubledoor
HABITAT_TRAIN: tuple[str, ...] = tuple(a for a in FILE_ASSETS if a not in HABITAT_HELDOUT)
_MW = DATA_PREFIX + "metaworld_objects/objects/"
# Meta-World models (physgraph_bench/synth/metaworld.py scales them). Held out: a chest of
# drawers and a one-door cabinet (the hosts small objects stand on), a sash window, and
# four tabletop things with revolute, prismatic and turning parts.
METAWORLD_HELDOUT_NAMES: tuple[str, ...] = (
    "drawer.xml", "doorlockB.xml", "window.xml", "laptop.xml", "faucet.xml",
    "coffeemachine.xml", "dial.xml")
METAWORLD_TRAIN_NAMES: tuple[str, ...] = (
    "window_horiz.xml", "box.xml", "buttonbox.xml", "lever.xml", "handle_press.xml",
    "doorlockA.xml", "shelf.xml")
TEXTURES_TRAIN: tuple[str, ...] = (
    "metaworld:wood1.png", "metaworld:wood2.png", "metaworld:metal.png", "metaworld:metal1.png",
    "metaworld:plaster1.png", "habitat:kitchen_counter", "habitat:cabinet")
TEXTURES_HELDOUT: tuple[str, ...] = (
    "metaworld:wood4.png", "metaworld:brick1.png", "metaworld:floor2.png",
    "metaworld:metal2.png", "habitat:fridge", "habitat:doors")
METAWORLD_HELDOUT: tuple[str, ...] = tuple(_MW + n for n in METAWORLD_HELDOUT_NAMES)
METAWORLD_TRAIN: tuple[str, ...] = tuple(_MW + n for n in METAWORLD_TRAIN_NAMES)
TRAIN_ASSETS = HABITAT_TRAIN + METAWORLD_TRAIN
HELDOUT_ASSETS = HABITAT_HELDOUT + METAWORLD_HELDOUT
# Image textures (names as textures.TextureLibrary takes them): disjoint sets; the GLB
# images of the held-out habitat assets go with them (door1-3 carry the double door's
# image, pixel for pixel for door2 and door3, so every door GLB is held out).
TEXTURE_SETS: dict[str, tuple[str, ...]] = {
    "train": TEXTURES_TRAIN,
    "heldout": TEXTURES_HELDOUT,
}
TRAIN_DEFAULT_COUNT = 40
HELDOUT_SCENES = 12
DEV_RANDOMIZED_SCENES = 8


def texture_set(name: str) -> tuple[str, ...]:
    if name not in TEXTURE_SETS:
        raise ConfigError(f"unknown texture set {name!r}; known: {sorted(TEXTURE_SETS)}")
    return TEXTURE_SETS[name]


def _train(count: int | None = None) -> list[SceneRecipe]:
    """Randomised scenes for learning, any number: scene i depends only on i (seed
    10000 + i), alternating renderers, sensor noise on every other pair, two or three
    train assets each besides the procedural catalogue."""
    out = []
    n_assets = len(TRAIN_ASSETS)
    for i in range(TRAIN_DEFAULT_COUNT if count is None else count):
        picks = tuple(TRAIN_ASSETS[(3 * i + k) % n_assets] for k in range(2 + i % 2))
        out.append(SceneRecipe(f"train_{i:05d}", seed=10000 + i, frames=60,
                               trajectory="orbit" if i % 3 == 0 else "walk", assets=picks,
                               renderer="mujoco" if i % 2 == 0 else "open3d",
                               randomize=True, sensor=(i // 2) % 2 == 1, textures="train"))
    return out


def _dev() -> list[SceneRecipe]:
    """What defaults are chosen on: the `full` scenes whose asset is not held out (same
    recipes, same files), plus MuJoCo-rendered randomised scenes of train assets."""
    full = [r for r in _full() if not set(r.assets) & set(HELDOUT_ASSETS)]
    rand = []
    n_assets = len(TRAIN_ASSETS)
    for i in range(DEV_RANDOMIZED_SCENES):
        picks = tuple(TRAIN_ASSETS[(5 * i + k) % n_assets] for k in range(2))
        rand.append(SceneRecipe(f"dev_mj_{i:03d}", seed=20000 + i, frames=150,
                                trajectory="orbit" if i % 2 == 0 else "walk", assets=picks,
                                renderer="mujoco", randomize=True, sensor=i % 2 == 1,
                                textures="train"))
    return full + rand


def _heldout() -> list[SceneRecipe]:
    """Report-only scenes: held-out assets only (no procedural furniture), MuJoCo,
    held-out textures, sensor noise on the odd scenes. Each scene has both hosts (the
    chest and the cabinet) for small things to stand on, one more piece of wall furniture
    and two tabletop things, cycling so every held-out asset appears several times."""
    hosts = (_MW + "drawer.xml", _MW + "doorlockB.xml")
    walls = (HABITAT_HELDOUT[0], HABITAT_HELDOUT[1], _MW + "window.xml")
    small = tuple(_MW + n for n in ("laptop.xml", "faucet.xml", "coffeemachine.xml",
                                    "dial.xml"))
    out = []
    for i in range(HELDOUT_SCENES):
        picks = (*hosts, walls[i % 3], small[i % 4], small[(i + 1 + i // 4) % 4])
        out.append(SceneRecipe(f"heldout_{i:03d}", seed=30000 + i, frames=150,
                               trajectory="orbit" if i % 3 == 0 else "walk", assets=picks,
                               procedural=False, renderer="mujoco", randomize=True,
                               sensor=i % 2 == 1, textures="heldout"))
    return out


SUITES = {"ci": _ci, "full": _full, "scaling": _scaling, "train": _train, "dev": _dev,
          "heldout": _heldout}
# What each suite may be used for (docs/benchmark.md holds the same list, with the rule).
SUITE_ROLES: dict[str, str] = {
    "ci": "tests and smoke runs",
    "full": "the figures of earlier stops (tuned on: a development figure, not a result)",
    "scaling": "cost per frame against map size",
    "train": "learning: fit models here, as many scenes as wanted",
    "dev": "tuning: choose rules, thresholds, models and defaults here",
    "heldout": "reporting only: never train on it, never change anything because of it",
}


def suite_recipes(name: str, count: int | None = None) -> list[SceneRecipe]:
    """The recipes of suite ``name``; ``count`` sizes the train suite."""
    if name not in SUITES:
        raise KeyError(f"unknown suite {name!r}; known: {sorted(SUITES)}")
    if count is not None and name != "train":
        raise ValueError(f"only the train suite takes a count, not {name!r}")
    return _train(count) if name == "train" else SUITES[name]()  # type: ignore[operator]


def _available(recipe: SceneRecipe) -> SceneRecipe:
    """The recipe without the file assets this machine lacks."""
    return replace(recipe, assets=tuple(a for a in recipe.assets if resolve_asset(a).is_file()))


def recipe_entries(recipe: SceneRecipe) -> tuple[list[AssetEntry], SceneRecipe]:
    """The composer entries of a recipe, and the recipe with its file entries required."""
    from .catalog import asset_entries

    entries, names = asset_entries([resolve_asset(a) for a in recipe.assets],
                                   procedural=recipe.procedural)
    return entries, replace(recipe, required=tuple(dict.fromkeys((*recipe.required, *names))))


def _suite_entry(p: Path, nested: bool) -> bool:
    """Whether ``p`` is something a suite writes: its manifest, a scene folder, a hidden
    leftover of an interrupted write, or (``nested``) a folder of those (``physgraph
    train``'s recipe overrides, ``DIR/<frames>f_<W>x<H>/``)."""
    if p.name == "suite.json" or p.name.startswith(".") or is_scene_folder(p):
        return True
    return nested and p.is_dir() and all(_suite_entry(q, False) for q in p.iterdir())


def check_suite_folder(out: Path, force: bool = False) -> None:
    """Refuse a suite folder holding anything but a suite's own files (``suite.json``,
    scene folders, the hidden leftovers of an interrupted write) unless ``force``."""
    out = Path(out)
    if force or not out.exists():
        return
    if not out.is_dir():
        raise InputError(f"--out {out} is not a folder; a suite is written into a folder "
                         "(choose another --out)", path=out)
    foreign = [p.name for p in sorted(out.iterdir()) if not _suite_entry(p, nested=True)]
    if foreign:
        raise InputError(f"--out {out} holds {', '.join(foreign[:3])}"
                         f"{' ...' if len(foreign) > 3 else ''}, which no suite wrote; "
                         "choose another --out, or pass --force", path=out)


def write_suite_scene(name: str, recipe: SceneRecipe, folder: Path, progress: bool = True,
                      force: bool = False) -> dict[str, Any]:
    """One scene of suite ``name`` into ``folder`` (kept when written by the same recipe),
    its file assets required for the role suites; returns the recipe as written."""
    if name in ROLE_SUITES:
        missing = [a for a in recipe.assets if not resolve_asset(a).is_file()]
        if missing:
            raise InputError(f"suite {name!r} needs every one of its assets; missing "
                             f"{missing} (point PHYSGRAPH_DATA at the shared data "
                             "folder)", path=data_dir())
    recipe = _available(recipe)
    entries, full = recipe_entries(recipe)
    done = folder / "gt" / "recipe.json"
    if not (done.is_file() and json.loads(done.read_text()) == full.to_json()):
        write_recipe(full, entries, folder, progress=progress, force=force)
    return full.to_json()


def write_suite(name: str, out: Path, progress: bool = True, count: int | None = None,
                force: bool = False) -> dict[str, Any]:
    """Write (or resume) suite ``name`` under ``out``; returns the manifest. A folder that
    holds anything a suite did not write stops it unless ``force``."""
    out = Path(out)
    check_suite_folder(out, force)
    out.mkdir(parents=True, exist_ok=True)
    scenes = []
    recipes = suite_recipes(name, count)
    with progress_task(f"suite {name}", len(recipes), progress) as task:
        for recipe in recipes:
            scenes.append(write_suite_scene(name, recipe, out / recipe.name, progress, force))
            task.advance()
    manifest = {"suite": name, "generator_version": GENERATOR_VERSION,
                "data_dir_present": data_dir().is_dir(), "scenes": scenes}
    if name in ("train", "dev", "heldout"):  # the role travels with the data
        manifest["role"] = SUITE_ROLES[name]
    write_json(out / "suite.json", manifest)
    return manifest


__all__ = ["FILE_ASSETS", "HELDOUT_ASSETS", "SUITES", "SUITE_ROLES", "TEXTURE_SETS",
           "TRAIN_ASSETS", "SceneRecipe", "suite_recipes", "texture_set", "write_recipe",
           "write_suite", "write_suite_scene"]
