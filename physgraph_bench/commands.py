"""The benchmark's subcommands, added to ``physgraph`` through the ``physgraph_commands``
hook: demo, make-scene, bench-data, bench."""

from __future__ import annotations

from physgraph_core.commands import Command
from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_commands() -> list[Command]:
    return [
        Command("demo", "physgraph_bench.cli.demo_cmd:main",
                "[--out DIR]          render the procedural demo scene and run the offline "
                "pipeline on it", hydra=True),
        Command("make-scene", "physgraph_bench.cli.scene_cmd:main",
                "--seed N --out DIR   compose and render a benchmark scene with full ground "
                "truth"),
        Command("bench-data", "physgraph_bench.cli.scene_cmd:main",
                "--suite {ci,full,train,dev,heldout,scaling} --out DIR   write a benchmark "
                "suite"),
        Command("bench", "physgraph_bench.cli.bench_cmd:main",
                "--suites SUITE... --out DIR   time, memory and accuracy per stage and suite "
                "(bench.json)"),
    ]
