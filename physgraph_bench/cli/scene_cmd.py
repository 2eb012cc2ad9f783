"""``physgraph make-scene`` and ``physgraph bench-data``: benchmark scenes with ground truth."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from physgraph_core.errors import ConfigError


MAX_SIDE_PX = 8192  # the largest image side a scene is rendered at


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT like 640x480, got {text!r}")
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"size must be positive, got {text!r}")
    if max(w, h) > MAX_SIDE_PX:  # 100000x100000 would ask for terabytes of frames
        raise argparse.ArgumentTypeError(f"size at most {MAX_SIDE_PX}x{MAX_SIDE_PX}, got {text!r}")
    return w, h


def make_scene(argv: list[str]) -> int:
    """Compose and render one benchmark scene (room, furniture, small objects) with GT."""
    from ..synth.catalog import asset_entries
    from ..synth.compose import ComposeOptions
    from ..synth.suites import TEXTURE_SETS, SceneRecipe, write_recipe

    ap = argparse.ArgumentParser(prog="physgraph make-scene", description=make_scene.__doc__)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--out", type=Path, required=True, help="scene folder to write")
    ap.add_argument("--assets", type=Path, nargs="*", default=[],
                    help="URDF / MJCF files or folders of them; each is placed in the scene")
    ap.add_argument("--frames", type=int, default=ComposeOptions.frames)
    ap.add_argument("--size", type=_size, default=(ComposeOptions.width, ComposeOptions.height),
                    help="WIDTHxHEIGHT (default 640x480)")
    ap.add_argument("--trajectory", choices=("auto", "orbit", "walk"), default="auto")
    ap.add_argument("--no-procedural", action="store_true",
                    help="use only the given assets (no procedural furniture)")
    ap.add_argument("--renderer", choices=("open3d", "mujoco"), default="open3d",
                    help="open3d: CPU ray caster, flat shading; mujoco: OpenGL offscreen "
                         "(MUJOCO_GL=egl) with textures, shadows and specular highlights")
    ap.add_argument("--randomize", action="store_true",
                    help="seeded domain randomisation: textures, colours, 1-3 lights, camera "
                         "height and distance, joint states closed to fully open, clutter")
    ap.add_argument("--textures", choices=sorted(TEXTURE_SETS), default=None,
                    help="image textures a randomised scene may use (default: procedural only)")
    ap.add_argument("--sensor", action="store_true",
                    help="structured-light depth-sensor model on the written depth "
                         "(quantisation, noise growing with distance, holes at edges and on "
                         "dark or shiny surfaces)")
    ap.add_argument("--force", action="store_true",
                    help="replace --out even if it is a file or a folder that is not a scene")
    args = ap.parse_args(argv)
    if args.textures is not None and not args.randomize:
        raise ConfigError("--textures needs --randomize")
    if args.frames <= 0:
        raise ConfigError(f"--frames must be positive, got {args.frames}")
    entries, names = asset_entries(args.assets, procedural=not args.no_procedural)
    recipe = SceneRecipe(name=args.out.name, seed=args.seed, frames=args.frames,
                         width=args.size[0], height=args.size[1], trajectory=args.trajectory,
                         required=tuple(names), assets=tuple(str(p) for p in args.assets),
                         procedural=not args.no_procedural, renderer=args.renderer,
                         randomize=args.randomize, sensor=args.sensor, textures=args.textures)
    t0 = time.perf_counter()
    write_recipe(recipe, entries, args.out, progress=True, force=args.force)
    print(f"wrote {args.out} ({args.frames} frames, {time.perf_counter() - t0:.1f} s)")
    return 0


def bench_data(argv: list[str]) -> int:
    """Write a fixed-seed benchmark suite (resumable): ``ci`` (3 small scenes), ``full``
    (20 x 300), ``train`` (randomised, for learning; --count scenes), ``dev`` (tune and
    choose defaults here), ``heldout`` (report only: never train or tune on it) or
    ``scaling``. docs/benchmark.md lists what each suite may be used for."""
    from ..synth.suites import SUITES, TRAIN_DEFAULT_COUNT, write_suite

    ap = argparse.ArgumentParser(prog="physgraph bench-data", description=bench_data.__doc__)
    ap.add_argument("--suite", choices=sorted(SUITES), required=True)
    ap.add_argument("--out", type=Path, required=True, help="folder for the suite's scenes")
    ap.add_argument("--count", type=int, default=None,
                    help=f"scenes of the train suite (default {TRAIN_DEFAULT_COUNT}); scene i "
                         "is the same for every count, so a larger count extends a smaller")
    ap.add_argument("--force", action="store_true",
                    help="write into --out even if it holds files no suite wrote (scene "
                         "folders among them that are not scenes are replaced)")
    args = ap.parse_args(argv)
    if args.count is not None and (args.suite != "train" or args.count <= 0):
        raise ConfigError("--count takes a positive number and only with --suite train")
    t0 = time.perf_counter()
    manifest = write_suite(args.suite, args.out, progress=True, count=args.count,
                           force=args.force)
    print(f"suite {args.suite!r}: {len(manifest['scenes'])} scenes in {args.out} "
          f"({time.perf_counter() - t0:.1f} s)")
    return 0


def main(cmd: str, argv: list[str]) -> int:
    return make_scene(argv) if cmd == "make-scene" else bench_data(argv)
