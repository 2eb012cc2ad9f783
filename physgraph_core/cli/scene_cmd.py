"""``physgraph make-scene`` and ``physgraph bench-data``: benchmark scenes with ground truth."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..errors import ConfigError


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT like 640x480, got {text!r}")
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"size must be positive, got {text!r}")
    return w, h


def make_scene(argv: list[str]) -> int:
    """Compose and render one benchmark scene (room, furniture, small objects) with GT."""
    from ..synth.catalog import asset_entries
    from ..synth.compose import ComposeOptions
    from ..synth.suites import SceneRecipe, write_recipe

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
    args = ap.parse_args(argv)
    if args.frames <= 0:
        raise ConfigError(f"--frames must be positive, got {args.frames}")
    entries, names = asset_entries(args.assets, procedural=not args.no_procedural)
    recipe = SceneRecipe(name=args.out.name, seed=args.seed, frames=args.frames,
                         width=args.size[0], height=args.size[1], trajectory=args.trajectory,
                         required=tuple(names), assets=tuple(str(p) for p in args.assets),
                         procedural=not args.no_procedural)
    t0 = time.perf_counter()
    write_recipe(recipe, entries, args.out, progress=True)
    print(f"wrote {args.out} ({args.frames} frames, {time.perf_counter() - t0:.1f} s)")
    return 0


def bench_data(argv: list[str]) -> int:
    """Write a fixed-seed benchmark suite: ``ci`` (3 small scenes) or ``full`` (20 x 300)."""
    from ..synth.suites import SUITES, write_suite

    ap = argparse.ArgumentParser(prog="physgraph bench-data", description=bench_data.__doc__)
    ap.add_argument("--suite", choices=sorted(SUITES), required=True)
    ap.add_argument("--out", type=Path, required=True, help="folder for the suite's scenes")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    manifest = write_suite(args.suite, args.out, progress=True)
    print(f"suite {args.suite!r}: {len(manifest['scenes'])} scenes in {args.out} "
          f"({time.perf_counter() - t0:.1f} s)")
    return 0


def main(cmd: str, argv: list[str]) -> int:
    return make_scene(argv) if cmd == "make-scene" else bench_data(argv)
