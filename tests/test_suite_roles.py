"""Suites with roles: train and dev never touch the held-out assets or textures, the
held-out suite is what issue 15 asks for, the fixed suites' recipes did not change, and
randomised scenes are reproducible."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from physgraph_bench.synth import suites
from physgraph_bench.synth.compose import ComposeOptions, RandomizeOptions, compose_scene
from physgraph_bench.synth.materials import data_dir
from physgraph_bench.synth.suites import (
    HELDOUT_ASSETS,
    TEXTURE_SETS,
    TRAIN_ASSETS,
    SceneRecipe,
    recipe_entries,
    suite_recipes,
    write_recipe,
)

needs_data = pytest.mark.skipif(not data_dir().is_dir(),
                                reason="shared data folder ($PHYSGRAPH_DATA) absent")


def test_heldout_assets_are_used_by_no_train_or_dev_scene() -> None:
    held = set(HELDOUT_ASSETS)
    assert held and not held & set(TRAIN_ASSETS)
    for name in ("train", "dev"):
        for r in suite_recipes(name):
            assert not held & set(r.assets), (name, r.name)
            assert r.textures in (None, "train"), (name, r.name)


def test_heldout_suite_is_report_sized_rendered_elsewhere_and_noisy_on_half() -> None:
    rs = suite_recipes("heldout")
    assert len(rs) >= 12 and all(r.frames >= 150 for r in rs)
    assert all(r.renderer == "mujoco" and r.randomize and not r.procedural for r in rs)
    assert all(r.textures == "heldout" for r in rs)
    assert sum(r.sensor for r in rs) == len(rs) // 2
    used = {a for r in rs for a in r.assets}
    assert used == set(HELDOUT_ASSETS)  # every held-out asset appears
    assert all(set(r.assets) <= set(HELDOUT_ASSETS) for r in rs)
    assert any("metaworld_objects" in a for a in used)


def test_dev_keeps_full_scenes_as_they_were() -> None:
    full = {r.name: r for r in suite_recipes("full")}
    dev = suite_recipes("dev")
    kept = [r for r in dev if r.name in full]
    assert kept and all(r == full[r.name] for r in kept)
    assert any(r.renderer == "mujoco" and r.randomize for r in dev)


@needs_data
def test_texture_sets_share_no_image() -> None:
    from physgraph_bench.synth.textures import TextureLibrary

    libs = {k: TextureLibrary(data_dir(), images=v) for k, v in TEXTURE_SETS.items()}
    train, held = (set(libs[k].sources) for k in ("train", "heldout"))
    assert train and held and not train & held
    # no pixel-identical image on both sides either (habitat's door GLBs share one)
    train_px = {libs["train"].image(s).tobytes()[:4096] for s in train}
    assert not any(libs["heldout"].image(s).tobytes()[:4096] in train_px for s in held)


def test_fixed_suites_record_no_new_fields() -> None:
    """ci/full/scaling recipes write exactly the keys they did before the randomiser,
    so their gt/recipe.json files (and resumed suites) stay byte-identical."""
    old_keys = {"name", "seed", "frames", "width", "height", "trajectory", "required", "assets",
                "procedural", "generator_version"}
    for name in ("ci", "full", "scaling"):
        for r in suite_recipes(name):
            extra = set(r.to_json()) - old_keys - {"counts", "room", "min_visible_frames",
                                                   "visibility_samples"}
            assert not extra, (name, r.name, extra)
    held = suite_recipes("heldout")[1].to_json()
    assert held["renderer"] == "mujoco" and held["sensor"] is True


def test_train_scene_i_does_not_depend_on_the_count() -> None:
    few, many = suite_recipes("train", 3), suite_recipes("train", 7)
    assert len(few) == 3 and len(many) == 7 and many[:3] == few
    with pytest.raises(ValueError, match="only the train suite"):
        suite_recipes("dev", 3)


def test_randomised_scene_opens_joints_and_differs_from_plain() -> None:
    entries, recipe = recipe_entries(SceneRecipe("r", seed=7))
    plain = compose_scene(7, entries, ComposeOptions(frames=4, width=80, height=60))
    rand = compose_scene(7, entries, ComposeOptions(frames=4, width=80, height=60,
                                                    randomize=RandomizeOptions()))
    assert plain.geometry.appearance is None
    look = rand.geometry.appearance
    assert look is not None and 1 <= len(look.lights) <= 3
    keys = {(0, i) for i in range(len(rand.geometry.structure))}
    keys |= {(o.id, k) for o in rand.objects for k in range(len(o.world_meshes()))}
    assert set(look.surfaces) == keys  # every mesh has a drawn look
    assert any(s.texture is not None for s in look.surfaces.values())
    # joint states anywhere from closed to open: not only the plain suites' 0 and 1/2
    fractions = []
    for o in rand.objects:
        for k, v in o.states.items():
            lo, hi = o.asset.parts[k].joint.limits
            if hi - lo > 1e-6:
                fractions.append(abs(v) / max(abs(lo), abs(hi)))
    assert fractions and any(0.05 < f < 0.45 or 0.55 < f < 0.95 for f in fractions)


@needs_data
def test_heldout_scene_is_byte_identical_twice(tmp_path: Path) -> None:
    """One held-out recipe, shortened, written twice: same bytes (MuJoCo, textures,
    sensor model and all)."""
    recipe = replace(suite_recipes("heldout")[1], frames=3, width=160, height=120)
    entries, full = recipe_entries(suites._available(recipe))
    write_recipe(full, entries, tmp_path / "a", progress=False)
    write_recipe(full, entries, tmp_path / "b", progress=False)
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*")
                   if p.is_file())
    assert any(str(f).startswith("depth/") for f in files)
    for rel in files:
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel
    recorded = json.loads((tmp_path / "a" / "gt" / "recipe.json").read_text())
    assert recorded["renderer"] == "mujoco" and recorded["textures"] == "heldout"
    look = json.loads((tmp_path / "a" / "gt" / "appearance.json").read_text())
    assert look["lights"] and look["surfaces"]
    # the sensor model made holes the exact depth does not have
    import cv2

    depth = cv2.imread(str(tmp_path / "a" / "depth" / "000000.png"), cv2.IMREAD_UNCHANGED)
    inst = cv2.imread(str(tmp_path / "a" / "gt" / "instances" / "000000.png"),
                      cv2.IMREAD_UNCHANGED)
    assert depth.dtype == np.uint16 and inst is not None
    assert ((depth == 0) & (inst > 0)).mean() > 0.001  # holes on objects, not background
    graph = json.loads((tmp_path / "a" / "gt" / "scene_graph.json").read_text())
    sources = graph["provenance"]["asset_sources"].values()
    assert not any(str(s).startswith("clutter:") for s in sources)  # held-out assets only
    assert recorded["sensor_model"] and recorded["texture_images"]


def test_role_suites_refuse_missing_assets(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                           ) -> None:
    from physgraph_core.errors import InputError

    monkeypatch.setenv("PHYSGRAPH_DATA", str(tmp_path / "nowhere"))
    with pytest.raises(InputError, match="PHYSGRAPH_DATA"):
        suites.write_suite("heldout", tmp_path / "out", progress=False)


def test_recipe_values_are_checked() -> None:
    from physgraph_core.errors import ConfigError

    with pytest.raises(ConfigError, match="renderer"):
        SceneRecipe("x", seed=1, renderer="povray").options()
    with pytest.raises(ConfigError, match="texture set"):
        SceneRecipe("x", seed=1, randomize=True, textures="nope").options()


def test_image_textures_without_the_data_folder_name_it(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    from physgraph_core.errors import InputError

    monkeypatch.setenv("PHYSGRAPH_DATA", str(tmp_path / "nowhere"))
    entries, recipe = recipe_entries(SceneRecipe("r", seed=3))
    opts = ComposeOptions(frames=2, width=64, height=48,
                          randomize=RandomizeOptions(texture_images=TEXTURE_SETS["train"]))
    with pytest.raises(InputError, match="PHYSGRAPH_DATA"):
        compose_scene(3, entries, opts)
