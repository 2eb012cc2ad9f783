"""The scene-folder reader: PhysGraph's own documented input (``docs/scene-format.md``).

::

    DIR/scene.json              metadata: intrinsics, depth scale, up, frame count
    DIR/rgb/000000.png          8-bit RGB (or .jpg, see scene.json "rgb_ext")
    DIR/depth/000000.png        uint16, value / depth_scale = metres, 0 = invalid
    DIR/poses.txt               16 numbers per line: camera-to-world 4x4, row-major
    DIR/gt/instances/000000.png optional uint16 object ids (0 = none)
    DIR/gt/parts/000000.png     optional uint16 part ids
    DIR/gt/scene_graph.json     optional ground-truth graph
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from omegaconf import MISSING

from physgraph_core.errors import InputError, PhysGraphError
from physgraph_core.interfaces import PluginConfig
from physgraph_core.types import SceneGraph

from .common import (
    DEFAULT_UP,
    FramePaths,
    PosedRGBDSource,
    check_selection,
    get_field,
    parse_intrinsics,
    parse_up,
    read_json,
    read_poses,
    resolve_root,
)

FORMAT_NAME = "physgraph-scene"
FORMAT_VERSION = 1
RGB_EXTS = (".png", ".jpg", ".jpeg")


@dataclass
class SceneFolderConfig(PluginConfig):
    """A PhysGraph scene folder (``docs/scene-format.md``)."""

    name: str = "scene"
    path: str = MISSING  # the scene folder (holding scene.json)
    stride: int = 1  # take every n-th frame
    max_frames: int = 0  # 0 = all (after stride)
    depth_trunc: float = 10.0  # metres; depth beyond is invalid (0 = no limit)


class SceneFolderSource(PosedRGBDSource):
    """Posed RGB-D frames of a scene folder, validated on construction, loaded lazily."""

    def __init__(self, cfg: SceneFolderConfig) -> None:
        check_selection(cfg.stride, cfg.max_frames, cfg.depth_trunc, "dataset")
        root = resolve_root(cfg.path, "dataset.path", "scene")
        meta_path = root / "scene.json"
        meta = read_json(meta_path)

        fmt = get_field(meta, "format", meta_path, "format", "str")
        if fmt != FORMAT_NAME:
            raise InputError(f"expected {FORMAT_NAME!r}, got {fmt!r}", path=meta_path,
                             field="format")
        version = get_field(meta, "version", meta_path, "version", "int")
        if version != FORMAT_VERSION:
            raise InputError(f"unsupported version {version}; this reader reads version "
                             f"{FORMAT_VERSION}", path=meta_path, field="version")
        if "intrinsics" not in meta:
            raise InputError("required field is missing", path=meta_path, field="intrinsics")
        if not isinstance(meta["intrinsics"], dict):
            raise InputError("expected an object {width, height, fx, fy, cx, cy}",
                             path=meta_path, field="intrinsics")
        intrinsics = parse_intrinsics(meta["intrinsics"], meta_path, "intrinsics")
        depth_scale = float(get_field(meta, "depth_scale", meta_path, "depth_scale", "number",
                                      positive=True))
        n_frames = get_field(meta, "frames", meta_path, "frames", "int", positive=True)
        up = parse_up(meta.get("up", list(DEFAULT_UP)), "up", meta_path)
        rgb_ext = get_field(meta, "rgb_ext", meta_path, "rgb_ext", "str", default=".png")
        if rgb_ext.lower() not in RGB_EXTS:
            raise InputError(f"expected one of {list(RGB_EXTS)}, got {rgb_ext!r}",
                             path=meta_path, field="rgb_ext")
        self.rgb_ext = rgb_ext
        self.meta_path = meta_path

        poses = read_poses(root / "poses.txt", n_frames)
        super().__init__(root, intrinsics, poses, depth_scale, cfg.depth_trunc, cfg.stride,
                         cfg.max_frames, up)

    def paths(self, frame_id: int) -> FramePaths:
        stem = f"{frame_id:06d}"
        gt = self.root / "gt"
        return FramePaths(rgb=self.root / "rgb" / f"{stem}{self.rgb_ext}",
                          depth=self.root / "depth" / f"{stem}.png",
                          instances=gt / "instances" / f"{stem}.png",
                          parts=gt / "parts" / f"{stem}.png")

    def ground_truth(self) -> SceneGraph | None:
        """The graph in ``gt/scene_graph.json``, or None when the folder has none."""
        path: Path = self.root / "gt" / "scene_graph.json"
        if not path.is_file():
            return None
        from physgraph_core.scene_io import load_graph  # lazy: optional at import time

        try:
            return load_graph(path)
        except PhysGraphError:
            raise
        except (ValueError, KeyError, TypeError) as exc:
            raise InputError(f"invalid ground-truth scene graph: {exc}", path=path) from exc


def register(registry) -> None:  # noqa: ANN001 - the registry of physgraph_core.registry
    registry.register(kind="dataset", name="scene", factory=SceneFolderSource,
                      config=SceneFolderConfig,
                      description="PhysGraph scene folder: scene.json, rgb/, depth/, poses.txt "
                                  "(docs/scene-format.md)")


__all__ = ["SceneFolderConfig", "SceneFolderSource", "register"]
