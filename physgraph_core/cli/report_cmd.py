"""``physgraph report SWEEP_DIR``: one table (Markdown + CSV + JSON) and plots over a sweep.

The logic is in ``physgraph_core.report``; this module only parses the arguments, writes
the files and prints the table and a one-line summary.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..report import build_report, markdown_table, missing_metrics, write_report


def main(cmd: str, argv: list[str]) -> int:
    """Gather every run of SWEEP_DIR (a Hydra multirun folder) into report.md/.csv/.json
    and plots/*.png; failed runs stay in the table with their error."""
    ap = argparse.ArgumentParser(prog=f"physgraph {cmd}", description=main.__doc__)
    ap.add_argument("sweep_dir", type=Path, metavar="SWEEP_DIR")
    ap.add_argument("--out", type=Path, default=None,
                    help="output folder (default SWEEP_DIR/report)")
    ap.add_argument("--metrics", nargs="+", default=None, metavar="KEY",
                    help="dotted metric keys to tabulate, in this order (default: the "
                         "configs' report.metrics, else every numeric metric)")
    args = ap.parse_args(argv)
    report = build_report(args.sweep_dir, metrics=args.metrics)
    for key in missing_metrics(report):
        if any(r.state == "done" for r in report.runs):
            print(f"physgraph: warning: no run has a value for metric {key!r}", file=sys.stderr)
    out = args.out if args.out is not None else args.sweep_dir / "report"
    files = write_report(report, out)
    print(markdown_table(report))
    print(f"{report.summary()} -> {files.markdown}")
    return 0
