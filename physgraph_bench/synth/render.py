"""CPU ray-casting renderer for synthetic scenes (Open3D RaycastingScene, no GL).

One RaycastingScene is built per scene geometry and cached, with lookup tables from
Open3D geometry id to object id, part id and base colour; a frame is then one ray cast
plus flat Lambert shading, so 640x480 frames take tens of milliseconds.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import open3d as o3d

from physgraph_core.geometry import pixel_rays
from physgraph_core.types import Intrinsics
from .scene import Lighting, SceneGeometry, SceneSpec

if TYPE_CHECKING:
    from .appearance import Appearance
    from .textures import Texture

BACKGROUND = np.array([0.0, 0.0, 0.0])


@dataclass
class _Raycaster:
    """A built ray-casting scene and per-geometry-id lookups (last row: no hit)."""

    scene: o3d.t.geometry.RaycastingScene
    instance: np.ndarray  # (G+1,) uint16
    part: np.ndarray  # (G+1,) uint16
    color: np.ndarray  # (G+1, 3) float32
    is_floor: np.ndarray  # (G+1,) bool
    lighting: Lighting
    appearance: "Appearance | None" = None
    # with an appearance: texture index per geometry id (-1: none), specular, shininess
    texture: np.ndarray | None = None
    specular: np.ndarray | None = None
    shininess: np.ndarray | None = None
    textures: list["Texture"] = field(default_factory=list)


_CACHE: "weakref.WeakKeyDictionary[SceneGeometry, _Raycaster]" = weakref.WeakKeyDictionary()


def _build(geometry: SceneGeometry) -> _Raycaster:
    """Add every mesh once, remembering which object/part/colour each geometry id is."""
    scene = o3d.t.geometry.RaycastingScene()
    rows: list[tuple[int, int, tuple[float, float, float], bool]] = []
    keys: list[tuple[int, int]] = []

    def add(mesh, row: tuple[int, int, tuple[float, float, float], bool],
            key: tuple[int, int]) -> None:
        tmesh = o3d.t.geometry.TriangleMesh()
        tmesh.vertex.positions = o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32))
        tmesh.triangle.indices = o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.int32))
        gid = scene.add_triangles(tmesh)
        assert gid == len(rows), "Open3D geometry ids are expected to be sequential"
        rows.append(row)
        keys.append(key)

    for i, s in enumerate(geometry.structure):
        add(s.mesh, (0, 0, s.color, s.label == "floor"), (0, i))
    for obj in geometry.objects:
        for k, (mesh, color, pid) in enumerate(obj.world_meshes()):
            add(mesh, (obj.id, pid, color, False), (obj.id, k))
    rows.append((0, 0, tuple(BACKGROUND), False))
    rc = _Raycaster(
        scene=scene,
        instance=np.array([r[0] for r in rows], dtype=np.uint16),
        part=np.array([r[1] for r in rows], dtype=np.uint16),
        color=np.array([r[2] for r in rows], dtype=np.float32),
        is_floor=np.array([r[3] for r in rows], dtype=bool),
        lighting=geometry.lighting,
    )
    app = geometry.appearance
    if app is not None:
        textures: list[Texture] = []
        tex_idx = np.full(len(rows), -1, dtype=np.int64)
        spec = np.zeros(len(rows), dtype=np.float32)
        shin = np.ones(len(rows), dtype=np.float32)
        index: dict[int, int] = {}  # id(texture) -> its index: one mask per texture
        for gid, key in enumerate(keys):
            surf = app.surfaces.get(key)
            if surf is None:
                continue
            rc.color[gid] = surf.color
            spec[gid], shin[gid] = surf.specular, surf.shininess
            if surf.texture is not None:
                if id(surf.texture) not in index:
                    index[id(surf.texture)] = len(textures)
                    textures.append(surf.texture)
                tex_idx[gid] = index[id(surf.texture)]
        rc.appearance, rc.texture, rc.specular, rc.shininess = app, tex_idx, spec, shin
        rc.textures = textures
    return rc


def raycaster(geometry: SceneGeometry) -> _Raycaster:
    """The cached ray-casting scene of ``geometry`` (built on first use)."""
    rc = _CACHE.get(geometry)
    if rc is None:
        rc = _build(geometry)
        _CACHE[geometry] = rc
    return rc


def camera_rays(pose: np.ndarray, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """World rays (H, W, 6) with unit directions, and each ray's cos to the optical axis
    (H, W): z-depth = hit distance x cos."""
    rays_z1 = pixel_rays(intr)
    norm = np.linalg.norm(rays_z1, axis=-1)
    d_cam = rays_z1 / norm[..., None]
    d_world = d_cam @ pose[:3, :3].T
    origin = np.broadcast_to(pose[:3, 3], d_world.shape)
    rays = np.concatenate([origin, d_world], axis=-1).astype(np.float32)
    return rays, (1.0 / norm).astype(np.float32)


def _shade(rc: _Raycaster, gid: np.ndarray, normals: np.ndarray, rays: np.ndarray,
           t: np.ndarray) -> np.ndarray:
    """Base colour x (ambient + key Lambert + headlight), floor with faint 0.5 m tiles."""
    dirs = rays[..., 3:]
    # Face normals towards the camera (two-sided shading).
    flip = np.sign(np.sum(normals * dirs, axis=-1, keepdims=True))
    n = -normals * np.where(flip == 0, 1.0, flip)
    lit = rc.lighting
    light = np.asarray(lit.direction, dtype=np.float64)
    light = light / np.linalg.norm(light)
    key = np.clip(n @ light, 0.0, None)
    head = np.clip(np.sum(-dirs * n, axis=-1), 0.0, None)
    base = rc.color[gid]
    floor = rc.is_floor[gid]
    if floor.any():
        pts = rays[..., :3][floor] + rays[..., 3:][floor] * t[floor][:, None]
        tiles = (np.floor(pts[:, 0] / 0.5) + np.floor(pts[:, 1] / 0.5)) % 2
        base[floor] *= (0.94 + 0.06 * tiles)[:, None]
    rgb = base * (lit.ambient + lit.key * key + lit.headlight * head)[..., None]
    return np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)


def _shade_appearance(rc: _Raycaster, gid: np.ndarray, normals: np.ndarray, rays: np.ndarray,
                      t: np.ndarray) -> np.ndarray:
    """Randomised look: texture x colour, coloured directional lights with Blinn-Phong
    highlights, ambient and headlight (no shadows: the MuJoCo renderer has those)."""
    from .textures import planar_uv, sample

    app = rc.appearance
    assert app is not None and rc.texture is not None
    dirs = rays[..., 3:]
    flip = np.sign(np.sum(normals * dirs, axis=-1, keepdims=True))
    n = -normals * np.where(flip == 0, 1.0, flip)
    base = rc.color[gid].copy()
    tex = rc.texture[gid]
    pts = rays[..., :3] + dirs * t[..., None]
    for i, texture in enumerate(rc.textures):  # the faces' own normals, as MuJoCo maps them
        sel = tex == i
        if sel.any():
            base[sel] *= sample(texture, planar_uv(pts[sel], normals[sel]))
    view = -dirs
    light = np.full(base.shape, app.ambient, dtype=np.float32)
    light += app.headlight * np.clip(np.sum(view * n, axis=-1), 0.0, None)[..., None]
    spec_w, shin = rc.specular[gid], rc.shininess[gid]
    highlight = np.zeros(base.shape, dtype=np.float32)
    for li in app.lights:
        ld = np.asarray(li.direction, dtype=np.float32)
        ld = ld / np.linalg.norm(ld)
        col = np.asarray(li.color, dtype=np.float32) * li.intensity
        light += np.clip(n @ ld, 0.0, None)[..., None] * col
        h = view + ld
        h /= np.linalg.norm(h, axis=-1, keepdims=True) + 1e-9
        highlight += (spec_w * np.clip(np.sum(h * n, axis=-1), 0.0, None) ** shin)[..., None] * col
    rgb = base * light + highlight
    rgb[gid == len(rc.instance) - 1] = 0.0
    return np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)


def render_frame(scene_spec: SceneSpec, pose: np.ndarray, intrinsics: Intrinsics | None = None,
                 depth_noise: float = 0.0, rng: np.random.Generator | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Render one view with the scene's renderer: (rgb uint8 HxWx3, z-depth float32 m
    (0 = no hit), instance ids uint16, part ids uint16). ``depth_noise`` adds Gaussian
    noise of that std (m) x depth^2 (a Kinect-like model); off by default so ground truth
    is exact (the full sensor model is ``SceneSpec.sensor``, applied by the writer)."""
    if scene_spec.renderer == "mujoco":
        from .render_mujoco import render_frame_mujoco

        rgb, depth, inst, part = render_frame_mujoco(scene_spec, pose, intrinsics)
        if depth_noise > 0.0:
            gen = rng or np.random.default_rng(0)
            noisy = depth + gen.normal(0.0, 1.0, depth.shape).astype(np.float32) * (
                depth_noise * depth**2)
            depth = np.where(depth > 0, np.maximum(noisy, 0.0), 0.0).astype(np.float32)
        return rgb, depth, inst, part
    if scene_spec.renderer != "open3d":
        raise ValueError(f"unknown renderer {scene_spec.renderer!r}: expected open3d or mujoco")
    return render_frame_open3d(scene_spec, pose, intrinsics, depth_noise, rng)


def render_frame_open3d(scene_spec: SceneSpec, pose: np.ndarray,
                        intrinsics: Intrinsics | None = None, depth_noise: float = 0.0,
                        rng: np.random.Generator | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``render_frame`` with the open3d ray caster whatever the scene's renderer (the
    composer's visibility test, which needs ids only)."""
    intr = intrinsics or scene_spec.intrinsics
    rc = raycaster(scene_spec.geometry)
    rays, cos = camera_rays(pose, intr)
    ans = rc.scene.cast_rays(o3d.core.Tensor(rays))
    t = ans["t_hit"].numpy()
    raw = ans["geometry_ids"].numpy()
    hit = np.isfinite(t) & (raw != o3d.t.geometry.RaycastingScene.INVALID_ID)
    gid = np.where(hit, raw, len(rc.instance) - 1).astype(np.int64)
    t = np.where(hit, t, 0.0).astype(np.float32)
    shade = _shade if rc.appearance is None else _shade_appearance
    rgb = shade(rc, gid, ans["primitive_normals"].numpy(), rays, t)
    depth = (t * cos).astype(np.float32)
    if depth_noise > 0.0:
        gen = rng or np.random.default_rng(0)
        sigma = depth_noise * depth**2
        noisy = depth + gen.normal(0.0, 1.0, depth.shape).astype(np.float32) * sigma
        depth = np.where(hit, np.maximum(noisy, 0.0), 0.0).astype(np.float32)
    return rgb, depth, rc.instance[gid], rc.part[gid]
