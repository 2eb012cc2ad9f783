"""What a robot gets from exported scenes: per run folder, drive each joint with the
exported actuators, let the free objects settle, lift each free object with a mocap weld.

    physgraph run dataset.path=SCENE hydra.run.dir=RUN exporter=[json,mujoco] \\
        exporter.mujoco.actuators=position
    python scripts/robot_check.py RUN [RUN ...]
    python scripts/robot_check.py --reexport RUN [RUN ...]   # the current exporter, from
                                                             # scene_graph.json + geometry.npz

Prints, per run: joints that reach their upper limit (within 5 % of the range) over all
joints, free objects that move under 1 cm in 2 s, free objects a weld lifts 10 cm (within
1 cm), drawers that carry a 4 cm box put on their bottom out with them (pulled their whole
travel in 3 s; only with drawer walls, and only meaningful with ``--collision vhacd``: a
hull fills the carcass the drawer slides in); then the totals. The same checks as ``tests/test_exporters_robot.py``, measured
instead of asserted (a benchmark scene's false joints are in the count).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np

from physgraph_plugins.exporters.robot_checks import (drawer_bottoms, drive_to_upper_limit,
                                                      free_bodies, lift_with_weld,
                                                      pull_a_box_in_the_drawer, reaches_limit,
                                                      rides_along, settle_moves)


def joints_reaching(model) -> tuple[int, int]:
    ok = sum(reaches_limit(*drive_to_upper_limit(model, a)[:3]) for a in range(model.nu))
    return ok, model.nu


def settled(model) -> tuple[int, int, float]:
    """(free bodies moving under 1 cm in 2 s, free bodies, the largest move in metres)."""
    moved = settle_moves(model, 2.0)
    return int(np.sum(moved < 0.01)), len(moved), float(moved.max(initial=0.0))


def lifted(xml: Path, model, height: float = 0.1) -> tuple[int, int]:
    names = [model.body(b).name for b in free_bodies(model)]
    ok = sum(abs(lift_with_weld(xml, name, height) - height) <= 0.01 for name in names)
    return ok, len(names)


def drawers_carrying(xml: Path, model) -> tuple[int, int]:
    """(drawers whose box rides out with them, drawers with walls)."""
    bottoms = drawer_bottoms(model)
    return sum(rides_along(*pull_a_box_in_the_drawer(xml, a)) for a in bottoms), len(bottoms)


def reexport(run: Path, collision: str) -> Path:
    """RUN's graph and points through today's ``mujoco`` exporter (position actuators,
    ``collision``), into RUN/robot_check/mujoco; returns the scene file."""
    from physgraph_core.point_sets import attach_points
    from physgraph_core.queries import load_run
    from physgraph_core.registry import load_registry

    graph, points = load_run(run)
    if points is not None:
        attach_points(graph, points)
    exporter = load_registry().create("exporter", {"name": "mujoco", "actuators": "position",
                                                   "collision": collision}, "exporter.mujoco")
    exporter.export(graph, run / "robot_check")
    return run / "robot_check" / "mujoco" / "scene.xml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders with mujoco/scene.xml")
    ap.add_argument("--reexport", action="store_true",
                    help="export each run's graph again with the current exporter first")
    ap.add_argument("--collision", choices=("hull", "vhacd"), default="hull",
                    help="with --reexport: the collision geometry (vhacd: drawers hold boxes)")
    args = ap.parse_args()
    totals = np.zeros(8, int)
    for run in args.runs:
        xml = reexport(run, args.collision) if args.reexport else run / "mujoco" / "scene.xml"
        model = mujoco.MjModel.from_xml_path(str(xml))
        calm, n_free, worst = settled(model)
        row = (*joints_reaching(model), calm, n_free, *lifted(xml, model),
               *drawers_carrying(xml, model))
        totals += row
        print(f"{run.name}: joints {row[0]}/{row[1]}, settled {row[2]}/{row[3]} (largest "
              f"move {100 * worst:.1f} cm), lifted {row[4]}/{row[5]}, drawers carrying a "
              f"box {row[6]}/{row[7]}")
    print(f"all {len(args.runs)}: joints {totals[0]}/{totals[1]}, settled {totals[2]}/"
          f"{totals[3]}, lifted {totals[4]}/{totals[5]}, drawers carrying a box "
          f"{totals[6]}/{totals[7]}")


if __name__ == "__main__":
    main()
