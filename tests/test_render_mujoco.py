"""The MuJoCo renderer: same scene, same ids and depth as the ray caster; poses that are
the eye that rendered; textures where they are drawn; identical bytes for one seed."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from physgraph_core.geometry import backproject
from physgraph_bench.synth import build_demo_scene, write_scene
from physgraph_bench.synth.appearance import Appearance, Light, Surface
from physgraph_bench.synth.render import render_frame
from physgraph_bench.synth.textures import Texture, procedural_texture

pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def scenes():
    """The demo scene at 320x240 for both renderers (geometry shared)."""
    spec = build_demo_scene(0, n_frames=8, width=320, height=240)
    return spec, replace(spec, renderer="mujoco")


def test_mujoco_matches_ray_caster_ids_and_depth(scenes) -> None:
    o3d_spec, mj_spec = scenes
    pose = o3d_spec.poses[2]
    _, d_a, inst_a, part_a = render_frame(o3d_spec, pose)
    rgb, d_b, inst_b, part_b = render_frame(mj_spec, pose)
    assert rgb.shape == (240, 320, 3) and rgb.dtype == np.uint8
    assert (inst_a == inst_b).mean() > 0.995
    assert (part_a == part_b).mean() > 0.995
    both = (d_a > 0) & (d_b > 0)
    assert both.mean() > 0.9
    assert np.median(np.abs(d_a - d_b)[both]) < 1e-3  # z-depth, not distance along the ray


def test_depth_of_two_frames_lands_on_one_surface(scenes) -> None:
    """The pose written is the mono eye: two views' depth back-projects onto the same
    surface (a pose off by the stereo half-baseline would show as a 3.4 cm offset)."""
    _, mj_spec = scenes
    poses = mj_spec.poses
    turn = np.degrees(np.arccos(np.clip((np.trace(poses[0][:3, :3].T @ poses[4][:3, :3]) - 1) / 2,
                                        -1, 1)))
    assert turn > 5.0  # the views differ enough for an eye offset not to cancel out
    clouds = []
    for i in (0, 4):
        _, depth, inst, _ = render_frame(mj_spec, poses[i])
        clouds.append(backproject(depth, mj_spec.intrinsics, poses[i], mask=inst > 0))
    dist, _ = cKDTree(clouds[0]).query(clouds[1], distance_upper_bound=0.2)
    near = dist[np.isfinite(dist)]
    assert len(near) > 0.5 * len(clouds[1])  # the views overlap
    assert np.median(near) < 0.01


def test_pose_is_midpoint_of_the_stereo_eyes(scenes) -> None:
    from physgraph_bench.synth.render_mujoco import eye_positions

    _, mj_spec = scenes
    pose = mj_spec.poses[5]
    eyes = eye_positions(mj_spec, pose)
    assert np.linalg.norm(eyes[0] - eyes[1]) > 0.01  # MuJoCo does place two eyes
    np.testing.assert_allclose(eyes.mean(axis=0), pose[:3, 3], atol=1e-5)


def _floor_textured(spec, texture: Texture | None):
    """The scene with a plain appearance whose floor alone may carry ``texture``."""
    g = spec.geometry
    surfaces = {}
    for i, s in enumerate(g.structure):
        surfaces[(0, i)] = Surface(s.color, texture if s.label == "floor" else None)
    for obj in g.objects:
        for k, (_, color, _) in enumerate(obj.world_meshes()):
            surfaces[(obj.id, k)] = Surface(color)
    look = Appearance(surfaces, (Light((0.3, -0.5, 0.8), (1.0, 1.0, 1.0), 0.5),))
    return replace(spec, geometry=replace(g, appearance=look))


@pytest.mark.parametrize("renderer", ["open3d", "mujoco"])
def test_texture_changes_only_the_textured_surface(scenes, renderer: str) -> None:
    base = replace(scenes[0], renderer=renderer)
    tex = Texture(procedural_texture("tiles", np.random.default_rng(3)), 0.5, "tiles#3")
    plain, textured = _floor_textured(base, None), _floor_textured(base, tex)
    pose = base.poses[1]
    rgb_p, _, inst, _ = render_frame(plain, pose)
    rgb_t, _, _, _ = render_frame(textured, pose)
    diff = np.abs(rgb_p.astype(int) - rgb_t.astype(int)).sum(axis=-1) > 6
    objects = inst > 0
    assert diff[~objects].mean() > 0.1, "the texture must show on the floor"
    # objects cast no light on each other here, so they look the same with or without it
    # (a few pixels at object borders may differ through anti-aliasing or shadows)
    assert diff[objects].mean() < 0.02


def test_both_renderers_lay_a_texture_the_same_way(scenes) -> None:
    """The same texture lands on the same floor points in both renderers: the textured
    render over the plain one (shading divided out) correlates across renderers, and
    does not with the texture mirrored."""
    tex = Texture(procedural_texture("wood", np.random.default_rng(5)), 0.7, "wood#5")
    mirrored = Texture(tex.image[::-1].copy(), tex.tile_m, "wood#5 mirrored")
    pose = scenes[0].poses[1]

    def signal(renderer: str, texture: Texture) -> tuple[np.ndarray, np.ndarray]:
        base = replace(scenes[0], renderer=renderer)
        plain = render_frame(_floor_textured(base, None), pose)
        textured = render_frame(_floor_textured(base, texture), pose)
        grey_p = plain[0].astype(float).mean(-1)
        grey_t = textured[0].astype(float).mean(-1)
        z = np.full(grey_p.shape, np.inf)  # world height of each pixel: the floor is z = 0
        hit = plain[1] > 0
        z[hit] = backproject(plain[1], base.intrinsics, pose)[:, 2]
        return grey_t / np.maximum(grey_p, 1.0), (plain[2] == 0) & (grey_p > 20) & (
            np.abs(z) < 0.01)

    sa, fa = signal("open3d", tex)
    sb, fb = signal("mujoco", tex)
    sm, _ = signal("mujoco", mirrored)
    floor = fa & fb
    assert floor.mean() > 0.2
    same = np.corrcoef(sa[floor], sb[floor])[0, 1]
    assert same > 0.6
    assert np.corrcoef(sa[floor], sm[floor])[0, 1] < same - 0.2


def test_mujoco_scene_bytes_are_identical_for_a_seed(tmp_path: Path) -> None:
    spec = replace(build_demo_scene(2), renderer="mujoco")
    small = {"n_frames": 2, "width": 160, "height": 120}
    write_scene(spec, tmp_path / "a", progress=False, **small)
    write_scene(replace(build_demo_scene(2), renderer="mujoco"), tmp_path / "b",
                progress=False, **small)
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*")
                   if p.is_file())
    assert files
    for rel in files:
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel
