"""The short table a run prints: objects, parts with joints, masses, outputs."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rich.console import Console
from rich.table import Table

if TYPE_CHECKING:
    from .app import RunResult


def print_summary(result: "RunResult", console: Console | None = None) -> None:
    console = console or Console()
    table = Table(title="PhysGraph scene graph")
    for col in ("object", "label", "mass (kg)", "parts (joint)"):
        table.add_column(col)
    for obj in result.graph.objects:
        parts = ", ".join(
            f"{p.label}({p.joint.type})" if p.joint else p.label for p in obj.parts
        )
        table.add_row(obj.id, obj.label, f"{obj.mass_kg:.2f}", parts)
    console.print(table)
    for e in result.graph.edges:
        console.print(f"  {e.source} {e.relation} {e.target}")
    if result.metrics:
        m = result.metrics
        console.print("metrics: " + ", ".join(
            f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
            for k, v in m.items() if not isinstance(v, (dict, list))))
    console.print(f"outputs in {result.out_dir}")
    for p in result.outputs:
        console.print(f"  {p}")
