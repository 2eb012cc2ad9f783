"""Rendering speed of the two synthetic-scene renderers (frames per second, 640x480).

Renders the same composed scene (a seeded benchmark room) with the open3d ray caster and
with MuJoCo's OpenGL renderer, plain and randomised (textures, 1-3 lights, shadows), and
prints frames per second for the render call alone (RGB, depth and both id images) and
for the sensor model. The first frame of each (building the ray-casting scene or the
MuJoCo model and GL context) is timed apart.

    python scripts/bench_render.py [--frames 30] [--size 640x480] [--seed 30001]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from physgraph_bench.synth.compose import ComposeOptions, RandomizeOptions, compose_scene
from physgraph_bench.synth.render import render_frame
from physgraph_bench.synth.sensor import SensorModel
from physgraph_bench.synth.suites import SceneRecipe, recipe_entries


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--seed", type=int, default=30001)
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    entries, recipe = recipe_entries(SceneRecipe("speed", seed=args.seed))
    rows = []
    for label, randomize in (("plain", None), ("randomised", RandomizeOptions())):
        opts = ComposeOptions(frames=args.frames, width=w, height=h, randomize=randomize)
        spec = compose_scene(args.seed, entries, opts, recipe.required)
        for renderer in ("open3d", "mujoco"):
            s = replace(spec, renderer=renderer)
            poses = s.poses
            t0 = time.perf_counter()
            rgb, depth, _, _ = render_frame(s, poses[0])
            first = time.perf_counter() - t0
            t0 = time.perf_counter()
            for pose in poses[1:]:
                rgb, depth, _, _ = render_frame(s, pose)
            per = (time.perf_counter() - t0) / max(len(poses) - 1, 1)
            rows.append((renderer, label, first, 1.0 / per))
    sensor = SensorModel()
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(10):
        sensor.apply(depth, rgb, 525.0 * w / 640.0, rng)
    sensor_ms = (time.perf_counter() - t0) / 10 * 1000
    print(f"{'renderer':8s} {'scene':11s} {'first frame s':>13s} {'fps':>7s}   ({w}x{h}, "
          f"{args.frames} frames, seed {args.seed})")
    for renderer, label, first, fps in rows:
        print(f"{renderer:8s} {label:11s} {first:13.2f} {fps:7.2f}")
    print(f"sensor model: {sensor_ms:.1f} ms per frame")


if __name__ == "__main__":
    main()
