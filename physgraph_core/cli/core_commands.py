"""The core's own subcommands: run, plugins, eval, query, report."""

from __future__ import annotations

import argparse

from ..commands import Command
from ..hookspecs import hookimpl


@hookimpl
def physgraph_commands() -> list[Command]:
    return [
        Command("run", "physgraph_core.cli.core_commands:run",
                "[OVERRIDES...] [-m]   compose conf/config.yaml with Hydra overrides and "
                "build a scene graph", hydra=True, completion=True),
        Command("plugins", "physgraph_core.cli.core_commands:plugins",
                "                  list every installed plugin: kind, name, package, "
                "readiness, description"),
        Command("eval", "physgraph_core.cli.eval_cmd:main",
                "RUN_DIR --gt SCENE_DIR     score a run against ground truth (metrics.json + "
                "tables)"),
        Command("query", "physgraph_core.cli.query_cmd:main",
                'RUN_DIR "TASK" [--reasoner NAME] [--top-k K] [--json]\n'
                "                            the parts, interaction point and joint for a task"),
        Command("report", "physgraph_core.cli.report_cmd:main",
                "SWEEP_DIR [--out DIR]   one table (Markdown + CSV) and plots over a sweep's "
                "runs"),
    ]


def run(name: str, argv: list[str]) -> int:
    from .app import hydra_entry

    return hydra_entry(argv)


def plugins(name: str, argv: list[str]) -> int:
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
