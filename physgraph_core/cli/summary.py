"""The short table a run prints: objects, parts with joints, masses, headline metrics."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rich.console import Console
from rich.table import Table

if TYPE_CHECKING:
    from .app import RunResult

log = logging.getLogger("physgraph")
FILE_ONLY = {"file_only": True}  # the terminal shows the table instead (physgraph_core.logs)


def _pct(value: Any) -> str:
    return "-" if value is None else f"{100.0 * float(value):.1f}%"


def headline(m: dict[str, Any]) -> str:
    """One line of the figures that matter most, from the nested ``metrics.json`` dict."""
    o, a, ms, sg = m["objects"], m["articulation"], m["mass"], m["scene_graph"]
    k = str(max(sg["top_k"])) if sg["top_k"] else None
    bits = [f"objects {o['n_matched']}/{o['n_gt']} matched",
            f"joint acc {_pct(a['joint_type_accuracy'])}",
            "ALDE " + ("-" if ms["alde"] is None else f"{ms['alde']:.3f}")]
    if "segmentation" in m:
        bits.append(f"mIoU {_pct(m['segmentation']['miou'])}")
    if k is not None:
        bits.append(f"R{k} obj {_pct(sg['objects']['recall'][k])}"
                    f" fun {_pct(sg['functional']['recall'][k])}")
    if "affordance" in m:
        bits.append(f"affordance {_pct(m['affordance']['success_rate'])}")
    return "metrics: " + ", ".join(bits)


def print_summary(result: "RunResult", console: Console | None = None) -> None:
    """The table on the terminal; its headline and output folder in the run log."""
    console = console or Console()
    if result.metrics:
        log.info(headline(result.metrics), extra=FILE_ONLY)
    log.info("outputs in %s", result.out_dir, extra=FILE_ONLY)
    if result.scenes is not None:  # a dataset-level run
        if result.metrics:
            console.print(f"{result.metrics['n_scenes']} scenes, pooled "
                          + headline(result.metrics))
        console.print(f"{len(result.scenes)} scenes; outputs in {result.out_dir}/scenes/<name>/")
        return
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
        console.print(headline(result.metrics))
    console.print(f"outputs in {result.out_dir}")
    for p in _top_level(result.out_dir, result.outputs):
        console.print(f"  {p}")


def _top_level(out_dir: Path, outputs: list[Path]) -> list[str]:
    """One line per file or folder directly under the run directory (an exporter's mesh
    files are summarised as their folder with a count)."""
    groups: dict[str, list[str]] = {}
    for p in outputs:
        try:
            rel = Path(p).resolve().relative_to(Path(out_dir).resolve())
            first = rel.parts[0]
        except (ValueError, IndexError):
            rel, first = Path(p), str(p)
        groups.setdefault(first, []).append(str(rel))
    return [f"{name}/ ({len(files)} files)" if len(files) > 1 else files[0]
            for name, files in groups.items()]
