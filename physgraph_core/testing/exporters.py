"""The conformance check of an ``Exporter`` (``physgraph_core.testing``)."""

from __future__ import annotations

import os
from pathlib import Path
import tempfile

from ..interfaces import Exporter
from ..types import SceneGraph
from .common import backend_name, call_checked, require
from .synthetic import synthetic_graph


def _snapshot(root: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in root.rglob("*") if p.is_file()}


def check_exporter(exporter: Exporter, graph: SceneGraph | None = None,
                   tmp_dir: str | Path | None = None) -> list[Path]:
    """Check an ``Exporter`` writes ``graph`` (default: ``synthetic_graph()``) into a folder.

    The export goes to ``<tmp_dir>/sandbox/run`` (``tmp_dir`` defaults to a fresh temporary
    folder), which exists and already holds a file, as a run directory does. Asserts: a
    list of paths, at least one; each exists and lies under the run folder; nothing was
    written, changed or removed elsewhere in the sandbox (the export runs with the sandbox
    as working directory, so relative paths land there too), nor the run folder's own
    file; the graph unmodified (its JSON form). Returns the paths. (Changing the working
    directory is process-wide: do not run this check in threads.)
    """
    if tmp_dir is None:
        with tempfile.TemporaryDirectory(prefix="physgraph-check-") as tmp:
            return check_exporter(exporter, graph, tmp)
    from ..scene_io import graph_to_dict

    where = f"{backend_name(exporter)}.export"
    require(isinstance(exporter, Exporter), backend_name(exporter), "is not a physgraph Exporter")
    graph = synthetic_graph() if graph is None else graph
    sandbox = Path(tmp_dir).resolve() / "sandbox"
    out_dir = sandbox / "run"
    out_dir.mkdir(parents=True, exist_ok=False)
    (sandbox / "neighbour.txt").write_text("not the exporter's\n")
    (out_dir / "provenance.json").write_text("{}\n")
    before_outside = _snapshot(sandbox)
    before_graph = graph_to_dict(graph)
    cwd = os.getcwd()
    os.chdir(sandbox)  # a write relative to the working directory shows up as a stray file
    try:
        paths = call_checked(exporter.export, where, graph, out_dir)
    finally:
        os.chdir(cwd)
    require(isinstance(paths, list), where,
            f"must return a list of paths, got {type(paths).__name__}")
    require(len(paths) > 0, where, "returned no paths (return every file or folder written)")
    root = out_dir.resolve()
    for i, p in enumerate(paths):
        require(isinstance(p, Path), where, f"item {i} is a {type(p).__name__}, not a Path")
        require(p.exists(), where, f"returned {p}, which does not exist")
        rp = p.resolve()
        require(rp == root or root in rp.parents, where, f"returned {p}, outside {out_dir}")
    after = _snapshot(sandbox)
    for rel, stat in before_outside.items():
        require(rel in after, where, f"removed {sandbox / rel}, which it did not write")
        require(after[rel] == stat, where, f"changed {sandbox / rel}, which it did not write")
    stray = sorted(rel for rel in after if rel not in before_outside
                   and not (sandbox / rel).resolve().is_relative_to(root))
    require(not stray, where, f"wrote outside the run folder {out_dir}: {stray}")
    require(graph_to_dict(graph) == before_graph, where, "modified the graph it exported")
    return paths
