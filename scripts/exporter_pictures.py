"""One picture of each exporter's output, for ``docs/exporters.md``.

    MUJOCO_GL=egl python scripts/exporter_pictures.py RUN --out docs/img

RUN is a run folder exported with ``exporter=[json,mujoco,urdf,ply,glb]``. Each picture is
drawn from the exported files themselves, read back by the library a user would read
them with: the MJCF by MuJoCo's renderer (``exporter_mujoco.png``), the URDF by yourdfpy
with its collision meshes (``exporter_urdf.png``), the PLY points and the GLB meshes by
trimesh (``exporter_ply.png``, ``exporter_glb.png``; drawn with matplotlib).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def _axes(title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6.4, 4.8), dpi=100)
    ax = fig.add_subplot(projection="3d")
    ax.set_title(title, fontsize=10)
    ax.view_init(elev=28, azim=-60)
    return fig, ax


def _finish(fig, ax, pts: np.ndarray, out: Path) -> None:
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    mid, r = (lo + hi) / 2, float((hi - lo).max()) / 2
    for set_lim, m in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid):
        set_lim(m - r, m + r)
    ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(out)
    print(f"wrote {out}")


def _draw_meshes(ax, meshes: list[tuple[object, np.ndarray]]) -> np.ndarray:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    pts = []
    for mesh, rgba in meshes:
        tris = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
        ax.add_collection3d(Poly3DCollection(tris, facecolor=rgba, edgecolor=(0, 0, 0, 0.08),
                                             linewidth=0.2))
        pts.append(np.asarray(mesh.vertices))
    return np.concatenate(pts)


def mujoco_picture(run: Path, out: Path) -> None:
    import cv2
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(run / "mujoco" / "scene.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, cam)
    cam.azimuth, cam.elevation, cam.distance = 135.0, -30.0, cam.distance * 0.8
    with mujoco.Renderer(model, 480, 640) as renderer:
        renderer.update_scene(data, cam)
        cv2.imwrite(str(out), renderer.render()[:, :, ::-1])
    print(f"wrote {out}")


def urdf_picture(run: Path, out: Path) -> None:
    import yourdfpy

    robot = yourdfpy.URDF.load(str(run / "urdf" / "scene.urdf"),
                               build_collision_scene_graph=True, load_collision_meshes=True)
    scene = robot.collision_scene
    fig, ax = _axes("urdf/scene.urdf: collision geometry at q = 0 (yourdfpy)")
    colours = [(0.85, 0.45, 0.2, 0.6), (0.25, 0.55, 0.85, 0.6), (0.35, 0.7, 0.35, 0.6)]
    meshes = []
    for k, node in enumerate(scene.graph.nodes_geometry):
        transform, name = scene.graph[node]
        meshes.append((scene.geometry[name].copy().apply_transform(transform),
                       colours[k % len(colours)]))
    _finish(fig, ax, _draw_meshes(ax, meshes), out)


def glb_picture(run: Path, out: Path) -> None:
    import trimesh

    scene = trimesh.load(run / "glb" / "scene.glb", force="scene")
    fig, ax = _axes("glb/scene.glb: part meshes in part colours (trimesh)")
    meshes = []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        mesh = scene.geometry[name].copy().apply_transform(transform)
        visual = mesh.visual.to_color() if hasattr(mesh.visual, "to_color") else mesh.visual
        rgba = np.asarray(visual.face_colors[0], float) / 255.0
        meshes.append((mesh, rgba))
    _finish(fig, ax, _draw_meshes(ax, meshes), out)


def ply_picture(run: Path, out: Path) -> None:
    import trimesh

    cloud = trimesh.load(run / "ply" / "points.ply")
    pts = np.asarray(cloud.vertices)
    colours = np.asarray(cloud.colors, float)[:, :3] / 255.0
    keep = np.random.default_rng(0).permutation(len(pts))[:20000]
    fig, ax = _axes("ply/points.ply: observed points by part (trimesh)")
    ax.scatter(*pts[keep].T, c=colours[keep], s=1.0, depthshade=False)
    _finish(fig, ax, pts, out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--out", type=Path, default=Path("docs/img"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    mujoco_picture(args.run, args.out / "exporter_mujoco.png")
    urdf_picture(args.run, args.out / "exporter_urdf.png")
    glb_picture(args.run, args.out / "exporter_glb.png")
    ply_picture(args.run, args.out / "exporter_ply.png")


if __name__ == "__main__":
    main()
