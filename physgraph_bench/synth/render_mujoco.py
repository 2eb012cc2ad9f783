"""A second renderer for synthetic scenes: MuJoCo's OpenGL offscreen renderer.

Why a second one: a benchmark rendered only by our own ray caster measures how well the
pipeline fits that ray caster. MuJoCo rasterises with image textures, shadow maps,
specular highlights and several coloured lights, and its segmentation pass gives the geom
id of every pixel, so the same scene yields RGB, metric z-depth and exact object and part
ids as the open3d renderer does.

Every mesh of the scene becomes a static world geom (no collisions, no inertia) with a
material; a texture is mapped by box projection in world metres (``textures.planar_uv``,
faces unwelded so each face keeps its own projection), the same mapping the ray caster
uses. The camera is one model camera whose world pose is set per frame; MuJoCo's mono
render is the midpoint of its two stereo eyes (``scene.camera[0]`` and ``[1]``), which is
exactly the pose set, so the pose written beside each frame is the eye that rendered it.

Needs an OpenGL context: ``MUJOCO_GL=egl`` (set here when unset) works on CPUs through
Mesa; ``osmesa`` too. One model and GL context are built per scene geometry and size and
cached while the geometry lives.
"""

from __future__ import annotations

import math
import os
import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.types import Intrinsics
from .scene import SceneGeometry, SceneSpec

ZNEAR_M = 0.02
ZFAR_M = 60.0
SHADOW_SIZE = 4096


@dataclass
class _MjView:
    """A compiled model of one scene geometry, its renderer and per-geom id lookups."""

    model: Any
    data: Any
    renderer: Any
    instance: np.ndarray  # (ngeom + 1,) uint16, last row: background
    part: np.ndarray  # (ngeom + 1,) uint16


_CACHE: "weakref.WeakKeyDictionary[SceneGeometry, dict[tuple[int, int], _MjView]]" = \
    weakref.WeakKeyDictionary()


def _import_mujoco() -> Any:
    import sys

    if "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    return mujoco


def _renderer(mujoco: Any, model: Any, width: int, height: int) -> Any:
    """mujoco.Renderer, or an error that says how to get an OpenGL context."""
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except (mujoco.FatalError, RuntimeError, AttributeError) as e:  # from the GL layer
        raise ConfigError(
            f"the MuJoCo renderer could not open an OpenGL context ({e}); set "
            "MUJOCO_GL=egl (or osmesa) before mujoco is first imported, and install "
            "libegl1 (scripts/setup.sh does)") from e


def _unwelded(mesh: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices (3F, 3), faces (F, 3), face normals (F, 3)): every face its own vertices,
    so box-projected texture coordinates never blend across a cube edge."""
    faces = np.asarray(mesh.faces, dtype=np.int64)
    verts = np.asarray(mesh.vertices, dtype=np.float64)[faces].reshape(-1, 3)
    normals = np.asarray(mesh.face_normals, dtype=np.float64)
    return verts, np.arange(len(verts), dtype=np.int32).reshape(-1, 3), normals


def _build_spec(geometry: SceneGeometry, width: int, height: int) -> tuple[Any, list[tuple[int, int]]]:
    """An MjSpec with one static geom per scene mesh; returns it with (instance, part)
    per geom in geom order."""
    mujoco = _import_mujoco()
    spec = mujoco.MjSpec()
    spec.modelname = "physgraph_scene"
    spec.compiler.inertiafromgeom = 0  # mjINERTIAFROMGEOM_FALSE: world geoms need none
    vis = spec.visual
    vis.global_.offwidth, vis.global_.offheight = int(width), int(height)
    vis.map.znear, vis.map.zfar = ZNEAR_M, ZFAR_M
    vis.quality.shadowsize = SHADOW_SIZE
    vis.quality.offsamples = 4
    spec.stat.extent, spec.stat.center = 1.0, [0.0, 0.0, 0.0]  # znear/zfar in metres
    app = geometry.appearance
    lighting = geometry.lighting
    vis.headlight.ambient = [app.ambient if app else lighting.ambient] * 3
    vis.headlight.diffuse = [app.headlight if app else lighting.headlight] * 3
    vis.headlight.specular = [0.05] * 3

    ids: list[tuple[int, int]] = []
    extent = 1.0
    tex_names: dict[int, str] = {}  # id(texture) -> texture name

    def add(mesh: Any, key: tuple[int, int], color: tuple[float, float, float],
            inst: int, pid: int) -> None:
        nonlocal extent
        n = len(ids)
        verts, faces, normals = _unwelded(mesh)
        extent = max(extent, float(np.abs(verts).max()))
        m = spec.add_mesh()
        m.name = f"m{n}"
        m.uservert = verts.reshape(-1).tolist()
        m.userface = faces.reshape(-1).tolist()
        m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        surf = app.surfaces.get(key) if app is not None else None
        rgba = [*(surf.color if surf else color), 1.0]
        mat = spec.add_material()
        mat.name = f"mat{n}"
        mat.rgba = rgba
        mat.specular = float(surf.specular) if surf else 0.1
        mat.shininess = float(min(surf.shininess / 128.0, 1.0)) if surf else 0.3
        mat.reflectance = 0.0
        if surf is not None and surf.texture is not None:
            from .textures import planar_uv

            tex = surf.texture
            uv = planar_uv(verts, np.repeat(normals, 3, axis=0)) / tex.tile_m
            m.usertexcoord = uv.astype(np.float64).reshape(-1).tolist()
            name = tex_names.get(id(tex))
            if name is None:
                name = f"tex{len(tex_names)}"
                t = spec.add_texture()
                t.name = name
                t.type = mujoco.mjtTexture.mjTEXTURE_2D
                img = np.ascontiguousarray(tex.image[::-1])  # GL rows run bottom-up
                t.width, t.height, t.nchannel = img.shape[1], img.shape[0], 3
                t.data = img.tobytes()
                tex_names[id(tex)] = name
            mat.textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = name
        g = spec.worldbody.add_geom()
        g.name = f"g{n}"
        g.type = mujoco.mjtGeom.mjGEOM_MESH
        g.meshname = m.name
        g.material = mat.name
        g.rgba = rgba
        g.contype, g.conaffinity = 0, 0
        g.mass = 0.0
        ids.append((inst, pid))

    for i, s in enumerate(geometry.structure):
        add(s.mesh, (0, i), s.color, 0, 0)
    for obj in geometry.objects:
        for k, (mesh, color, pid) in enumerate(obj.world_meshes()):
            add(mesh, (obj.id, k), color, obj.id, pid)

    lights = app.lights if app is not None else ()
    if not lights:  # the flat suites' single key light
        from .appearance import Light

        d = np.asarray(lighting.direction, dtype=np.float64)
        lights = (Light(tuple(float(x) for x in d / np.linalg.norm(d)), (1.0, 1.0, 1.0),  # type: ignore[arg-type]
                        float(lighting.key)),)
    vis.map.shadowclip = extent * 1.5
    for k, li in enumerate(lights):
        light = spec.worldbody.add_light()
        light.name = f"light{k}"
        light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        d = np.asarray(li.direction, dtype=np.float64)
        light.pos = (d * extent * 2.0).tolist()
        light.dir = (-d).tolist()
        light.diffuse = (np.asarray(li.color) * li.intensity).tolist()
        light.specular = (np.asarray(li.color) * li.intensity * 0.5).tolist()
        light.ambient = [0.0, 0.0, 0.0]
        light.castshadow = k == 0  # one shadow map: the strongest light's
    cam = spec.worldbody.add_camera()
    cam.name = "eye"
    return spec, ids


def _view(geometry: SceneGeometry, width: int, height: int) -> _MjView:
    per = _CACHE.setdefault(geometry, {})
    view = per.get((width, height))
    if view is None:
        mujoco = _import_mujoco()
        spec, ids = _build_spec(geometry, width, height)
        model = spec.compile()
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        renderer = _renderer(mujoco, model, width, height)
        rows = ids + [(0, 0)]
        view = _MjView(model, data, renderer,
                       np.array([r[0] for r in rows], dtype=np.uint16),
                       np.array([r[1] for r in rows], dtype=np.uint16))
        per[(width, height)] = view
    return view


def _set_camera(view: _MjView, pose: np.ndarray, intr: Intrinsics) -> None:
    """Camera-to-world ``pose`` (OpenCV axes) to MuJoCo's camera (x right, y up, looking
    down -z), and the vertical field of view of ``intr`` (square pixels, centred)."""
    rot = np.asarray(pose[:3, :3], dtype=np.float64) @ np.diag([1.0, -1.0, -1.0])
    view.data.cam_xpos[0] = pose[:3, 3]
    view.data.cam_xmat[0] = rot.reshape(-1)
    view.model.cam_fovy[0] = math.degrees(2.0 * math.atan(intr.height / (2.0 * intr.fy)))


def check_intrinsics(intr: Intrinsics) -> None:
    """MuJoCo renders a centred pinhole with square pixels; refuse anything else."""
    if abs(intr.fx - intr.fy) > 1e-6 * intr.fx or abs(intr.cx - (intr.width / 2 - 0.5)) > 1e-6 \
            or abs(intr.cy - (intr.height / 2 - 0.5)) > 1e-6:
        raise ValueError("the MuJoCo renderer needs fx == fy and a centred principal point "
                         f"(cx = W/2 - 0.5, cy = H/2 - 0.5); got {intr}")


def eye_positions(scene_spec: SceneSpec, pose: np.ndarray) -> np.ndarray:
    """World positions (2, 3) of the stereo eyes MuJoCo derives from ``pose``: their
    midpoint is the mono eye that renders (the tests check it is the pose written)."""
    intr = scene_spec.intrinsics
    view = _view(scene_spec.geometry, intr.width, intr.height)
    _set_camera(view, pose, intr)
    view.renderer.update_scene(view.data, camera=0)
    return np.array([view.renderer.scene.camera[i].pos for i in range(2)], dtype=np.float64)


def render_frame_mujoco(scene_spec: SceneSpec, pose: np.ndarray,
                        intrinsics: Intrinsics | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One view: (rgb uint8 HxWx3, z-depth float32 m (0 = nothing within ZFAR_M),
    instance ids uint16, part ids uint16), as ``render.render_frame`` returns them."""
    intr = intrinsics or scene_spec.intrinsics
    check_intrinsics(intr)
    view = _view(scene_spec.geometry, intr.width, intr.height)
    _set_camera(view, pose, intr)
    r = view.renderer
    r.update_scene(view.data, camera=0)
    rgb = r.render().copy()
    r.enable_depth_rendering()
    r.update_scene(view.data, camera=0)
    depth = r.render().astype(np.float32)
    r.disable_depth_rendering()
    r.enable_segmentation_rendering()
    r.update_scene(view.data, camera=0)
    seg = r.render()
    r.disable_segmentation_rendering()
    geom = seg[..., 0].astype(np.int64)
    mujoco = _import_mujoco()
    hit = (geom >= 0) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))
    gid = np.where(hit, geom, len(view.instance) - 1)
    depth = np.where(hit & (depth < ZFAR_M * 0.999), depth, 0.0).astype(np.float32)
    rgb[~hit] = 0
    return rgb, depth, view.instance[gid], view.part[gid]


__all__ = ["ZFAR_M", "ZNEAR_M", "check_intrinsics", "eye_positions", "render_frame_mujoco"]
