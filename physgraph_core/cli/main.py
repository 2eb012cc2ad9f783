"""``physgraph``: run (a Hydra job), demo (offline end to end), plugins (what is installed)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import PhysGraphError, as_user_error

USAGE = """usage: physgraph [--version] {run,demo,plugins,make-scene,bench-data,eval,bench,query,report,train} ...

  run [OVERRIDES...] [-m]   compose conf/config.yaml with Hydra overrides and build a scene graph
  demo [--out DIR]          render the procedural demo scene and run the offline pipeline on it
  plugins                   list every installed plugin: kind, name, package, readiness, description
  make-scene --seed N --out DIR   compose and render a benchmark scene with full ground truth
  bench-data --suite {ci,full,train,dev,heldout,scaling} --out DIR   write a benchmark suite
  eval RUN_DIR --gt SCENE_DIR     score a run against ground truth (metrics.json + tables)
  bench --suites SUITE... --out DIR   time, memory and accuracy per stage and suite (bench.json)
  query RUN_DIR "TASK" [--reasoner offline|litellm] [--top-k K] [--json]
                            the parts, interaction point and joint for a task
  report SWEEP_DIR [--out DIR]   one table (Markdown + CSV) and plots over a sweep's runs
  train [OVERRIDES...] [-m] compose conf/train.yaml, fine-tune the learned perception model on
                            the train suite (resumable), write model.onnx + model.json

  bash completion:  eval "$(physgraph run -sc install=bash)"
"""

# Subcommands that live in their own module: name -> module under physgraph_core.cli whose
# ``main(argv) -> int`` runs it (imported only when used, so ``physgraph plugins`` is fast).
MODULE_COMMANDS = {
    "make-scene": "scene_cmd",
    "bench-data": "scene_cmd",
    "eval": "eval_cmd",
    "bench": "bench_cmd",
    "query": "query_cmd",
    "report": "report_cmd",
    "train": "train_cmd",
}


HYDRA_COMMANDS = ("run", "demo", "train")
COMMANDS = ["run", "demo", "plugins", *MODULE_COMMANDS]


def cmd_plugins(argv: list[str]) -> int:
    from rich.console import Console
    from rich.table import Table

    from ..registry import load_registry, readiness

    argparse.ArgumentParser(
        prog="physgraph plugins",
        description="Every installed plugin and whether it can run here: 'ready', or the "
                    "packages (found without importing them) and model files it needs."
    ).parse_args(argv)
    table = Table(title="PhysGraph plugins")
    for col in ("kind", "name", "package", "readiness", "description"):
        table.add_column(col, overflow="fold")
    for spec in load_registry().specs():
        state = readiness(spec)
        table.add_row(spec.kind, spec.name, spec.package,
                      state if state == "ready" else f"[yellow]{state}[/]", spec.description)
    Console(width=max(Console().width, 160)).print(table)
    return 0


def cmd_demo(argv: list[str]) -> int:
    """Render the procedural demo scene, then run the default offline pipeline on it."""
    from ..synth import build_demo_scene, write_scene
    from .app import hydra_entry

    ap = argparse.ArgumentParser(prog="physgraph demo", description=cmd_demo.__doc__)
    ap.add_argument("--out", type=Path, default=Path("outputs/demo"), help="output folder")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("overrides", nargs="*", help="extra Hydra overrides for the run")
    args = ap.parse_args(argv)
    out = args.out.resolve()
    scene_dir = out / "scene"
    print(f"rendering the demo scene (seed {args.seed}, {args.frames} frames) into {scene_dir}")
    write_scene(build_demo_scene(seed=args.seed, n_frames=args.frames), scene_dir)
    return hydra_entry([f"dataset.path={scene_dir}", f"hydra.run.dir={out / 'run'}", *args.overrides])


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE)
        return 0 if argv else 1
    if argv[0] in ("-V", "--version"):
        from .. import __version__

        print(f"physgraph {__version__}")
        return 0
    cmd, rest = argv[0], argv[1:]
    from ..logs import quiet_foreign_output, setup_cli_logging, wants_verbose
    from .completion import bash_script, completion_request, strip_subcommand

    if cmd in HYDRA_COMMANDS:  # Hydra configures logging (conf/hydra/job_logging)
        quiet_foreign_output(wants_verbose(rest))
    else:
        setup_cli_logging()
    request = completion_request(rest) if cmd in ("run", "train") else None
    if request is not None and request.startswith(("install=", "uninstall=")):
        if request != "install=bash":
            print("physgraph: shell completion is for bash (zsh: autoload bashcompinit; "
                  "bashcompinit first): physgraph run -sc install=bash", file=sys.stderr)
            return 2
        print(bash_script(COMMANDS, ["run", "train"]))
        return 0
    if request is not None:  # query=...: Hydra answers for the overrides after the command
        strip_subcommand(cmd)
    try:
        if cmd == "run":
            from .app import hydra_entry

            return hydra_entry(rest)
        if cmd == "demo":
            return cmd_demo(rest)
        if cmd == "plugins":
            return cmd_plugins(rest)
        if cmd in MODULE_COMMANDS:
            import importlib

            module = importlib.import_module(f"{__package__}.{MODULE_COMMANDS[cmd]}")
            return int(module.main(cmd, rest))
    except (PhysGraphError, OSError, MemoryError, RecursionError) as exc:
        user = as_user_error(exc)
        if user is None:  # an OSError without an errno: a bug, with its traceback
            raise
        print(f"physgraph: error: {user}", file=sys.stderr)
        return 2
    print(f"physgraph: unknown command {cmd!r}\n{USAGE}", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
