"""``physgraph demo``: render the procedural demo scene, then run the default offline
pipeline on it (the Quickstart's first command)."""

from __future__ import annotations

import argparse
from pathlib import Path


def main(name: str, argv: list[str]) -> int:
    """Render the procedural demo scene, then run the default offline pipeline on it."""
    from physgraph_core.cli.app import hydra_entry

    from ..synth import build_demo_scene, write_scene

    ap = argparse.ArgumentParser(prog="physgraph demo", description=main.__doc__)
    ap.add_argument("--out", type=Path, default=Path("outputs/demo"), help="output folder")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("overrides", nargs="*", help="extra Hydra overrides for the run")
    args = ap.parse_args(argv)
    out = args.out.resolve()
    scene_dir = out / "scene"
    print(f"rendering the demo scene (seed {args.seed}, {args.frames} frames) into {scene_dir}")
    write_scene(build_demo_scene(seed=args.seed, n_frames=args.frames), scene_dir)
    return hydra_entry([f"dataset.path={scene_dir}", f"hydra.run.dir={out / 'run'}",
                        *args.overrides])
