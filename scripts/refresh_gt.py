"""Rewrite the ground-truth graph of suite scenes written before a GT field existed.

    python scripts/refresh_gt.py SUITE_DIR [SUITE_DIR ...]

A suite scene keeps its renders while its recipe is unchanged, so a scene written before
the ground truth gained part masses lacks them. This recomposes each scene from its
suite's recipe (no rendering: seconds per scene), checks that everything the old
``gt/scene_graph.json`` held is unchanged (so the scene is the one its renders show), and
writes the new graph atomically. A scene whose recipe or graph differs is reported and
left alone: regenerate it with ``physgraph bench-data``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from physgraph_bench.synth.compose import compose_scene
from physgraph_bench.synth.suites import _available, recipe_entries, suite_recipes
from physgraph_core.atomic import write_json
from physgraph_core.scene_io import graph_to_dict


def _without_new(old: Any, new: Any) -> Any:
    """``new`` with only the keys ``old`` has (recursively): what the old file could say."""
    if isinstance(old, dict) and isinstance(new, dict):
        return {k: _without_new(old[k], new[k]) for k in old if k in new}
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        return [_without_new(o, n) for o, n in zip(old, new)]
    return new


def refresh(suite_dir: Path) -> tuple[int, int]:
    manifest = json.loads((suite_dir / "suite.json").read_text())
    name = manifest["suite"]
    count = len(manifest.get("scenes", [])) if name == "train" else None
    recipes = {r.name: r for r in suite_recipes(name, count)}
    done = skipped = 0
    for folder in sorted(p for p in suite_dir.iterdir() if (p / "gt" / "recipe.json").is_file()):
        stored = json.loads((folder / "gt" / "recipe.json").read_text())
        recipe = recipes.get(stored.get("name", folder.name))
        if recipe is None:
            print(f"{folder}: not a scene of suite {name!r}; left alone")
            skipped += 1
            continue
        entries, full = recipe_entries(_available(recipe))
        if full.to_json() != stored:
            print(f"{folder}: its recipe is not the suite's current one; left alone")
            skipped += 1
            continue
        graph = graph_to_dict(compose_scene(full.seed, entries, full.options(),
                                            full.required).ground_truth())
        path = folder / "gt" / "scene_graph.json"
        old = json.loads(path.read_text())
        # the graph's content must match; its provenance names the generator's module,
        # which moved from physgraph_core.synth to physgraph_bench.synth
        content = {k: v for k, v in old.items() if k != "provenance"}
        if _without_new(content, graph) != content:
            print(f"{folder}: the recomposed scene differs from its renders; left alone")
            skipped += 1
            continue
        write_json(path, graph)
        done += 1
        print(f"{folder}: refreshed")
    return done, skipped


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("suites", nargs="+", type=Path, help="suite folders (with suite.json)")
    args = ap.parse_args()
    for suite in args.suites:
        done, skipped = refresh(suite)
        print(f"{suite}: {done} refreshed, {skipped} left alone")


if __name__ == "__main__":
    main()
