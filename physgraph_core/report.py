"""Sweep reports: every run of a Hydra multirun in one table (Markdown, CSV, JSON) and plots.

A sweep folder holds one run folder per job (``0``, ``1``, ...; any folder with a
``.hydra/overrides.yaml`` counts). Each run contributes its overrides, its state
(``status.json``, the older ``error.json``, or the presence of ``metrics.json``) and its
flattened numeric metrics. Failed runs stay in the table with their error, so a sweep
never looks better than it was; they are left out of the plots, whose subtitles count them.

Everything here is a pure function of the sweep folder except ``write_report`` and
``write_plots``, which write through ``physgraph_core.atomic``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from .atomic import atomic_dir, write_bytes, write_json, write_text
from .errors import InputError

Direction = Literal["max", "min"]

# Subtrees of metrics.json that are not per-run figures: the matching rules, per-scene
# breakdowns.
SKIPPED_METRIC_KEYS = frozenset({"matching", "per_scene", "scenes"})
ERROR_CELL_CHARS = 80

# Tokens of a metric's name (split on "_") that decide its direction.
_MAX_TOKENS = frozenset({"accuracy", "acc", "precision", "recall", "miou", "fmiou", "macc",
                         "facc", "iou", "mnre", "fps", "f1"})
_MIN_TOKENS = frozenset({"error", "err", "distance", "dist", "ade", "alde", "ape", "rss", "mb",
                         "seconds"})
_MIN_LAST_TOKENS = frozenset({"m", "deg", "ms", "s"})


@dataclass
class RunRecord:
    """One run folder as the report sees it."""

    name: str                     # path relative to the sweep folder ("0", "1", ...)
    path: Path
    state: str                    # done | failed | skipped | incomplete | bad metrics | ...
    status: str                   # the table's status cell
    error: dict[str, Any] | None  # {"type", "message", "traceback"} where the run failed
    overrides: dict[str, str | None]
    metrics: dict[str, float | None]
    report_metrics: list[str] = field(default_factory=list)  # config's report.metrics
    seconds: float | None = None
    config_digest: str | None = None


@dataclass
class Report:
    """The gathered sweep: rows, the swept and metric columns, and the best runs."""

    sweep_dir: Path
    runs: list[RunRecord]
    swept_keys: list[str]
    metric_keys: list[str]
    best: dict[str, list[str]]             # metric -> names of the best run(s); ties all
    directions: dict[str, Direction | None]

    def counts(self) -> dict[str, int]:
        """Runs per state, in first-seen order (``done`` first)."""
        out: dict[str, int] = {"done": 0}
        for run in self.runs:
            out[run.state] = out.get(run.state, 0) + 1
        return {k: v for k, v in out.items() if v or k == "done"}

    def summary(self) -> str:
        """``3 runs: 2 done, 1 failed``."""
        n = len(self.runs)
        parts = ", ".join(f"{v} {k}" for k, v in self.counts().items())
        return f"{n} run{'s' if n != 1 else ''}: {parts}"


# --------------------------------------------------------------------------- discovery


def _natural_key(name: str) -> tuple[tuple[int, int, str], ...]:
    """Job numbers sort numerically ("2" before "10"), other names alphabetically."""
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in name.split("/"))


def find_runs(sweep_dir: Path) -> list[Path]:
    """Every run folder under ``sweep_dir`` (holding ``.hydra/overrides.yaml``), in job order.

    Hidden folders (atomic-write leftovers, ``.hydra`` itself) are not searched.
    """
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise InputError("sweep folder not found", path=sweep_dir)
    runs = []
    for ov in sweep_dir.rglob("overrides.yaml"):
        run = ov.parent.parent
        if ov.parent.name != ".hydra" or run == sweep_dir:
            continue
        rel = run.relative_to(sweep_dir)
        if any(part.startswith(".") for part in rel.parts):
            continue
        runs.append(run)
    if not runs:
        raise InputError("no run folders (with .hydra/overrides.yaml) in the sweep folder",
                         path=sweep_dir)
    return sorted(runs, key=lambda r: _natural_key(r.relative_to(sweep_dir).as_posix()))


# --------------------------------------------------------------------------- one run


def parse_override(text: str) -> tuple[str, str | None]:
    """``+a.b=1`` -> (``a.b``, ``"1"``); ``~a.b`` (a deletion) -> (``a.b``, None)."""
    key, sep, value = text.partition("=")
    key = key.strip().lstrip("+~")
    return key, (value.strip() if sep else None)


def _load_overrides(path: Path) -> dict[str, str | None]:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(f"overrides file is not valid YAML: {exc}", path=path) from None
    if data is None:
        return {}
    if not isinstance(data, list) or not all(isinstance(x, str) for x in data):
        raise InputError("overrides file must be a YAML list of strings like key=value",
                         path=path)
    return dict(parse_override(x) for x in data)


def _load_report_metrics(path: Path) -> list[str]:
    """The config's ``report.metrics`` list (empty when absent)."""
    if not path.is_file():
        return []
    try:
        cfg = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(f"config file is not valid YAML: {exc}", path=path) from None
    section = cfg.get("report") if isinstance(cfg, dict) else None
    keys = section.get("metrics") if isinstance(section, dict) else None
    if keys is None:
        return []
    if not isinstance(keys, list) or not all(isinstance(k, str) for k in keys):
        raise InputError("report.metrics must be a list of dotted metric keys", path=path,
                         field="report.metrics")
    return list(keys)


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, float | None]:
    """Numeric leaves as ``a.b.c`` keys; null (and NaN/inf) leaves kept as None.

    Bools, strings and lists are not metrics; nor is anything under ``matching``,
    ``per_scene`` or ``scenes``.
    """
    out: dict[str, float | None] = {}
    for key, value in metrics.items():
        if str(key) in SKIPPED_METRIC_KEYS:
            continue
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_metrics(value, prefix=f"{name}."))
        elif value is None:
            out[name] = None
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out[name] = float(value) if math.isfinite(value) else None
    return out


def _read_json(path: Path) -> tuple[Any, str | None]:
    """(data, None), or (None, reason) where the file is not valid JSON."""
    try:
        return json.loads(path.read_text(encoding="utf-8")), None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        return None, str(exc)


def _first_line(message: str, limit: int = ERROR_CELL_CHARS) -> str:
    lines = message.strip().splitlines()
    line = lines[0].strip() if lines else ""
    return line if len(line) <= limit else line[: limit - 1] + "\u2026"


def load_run(run_dir: Path, name: str | None = None) -> RunRecord:
    """Read one run folder: overrides, state, error and metrics.

    ``status.json`` (the current format) decides the state; without it an ``error.json``
    means failed, a ``metrics.json`` done, neither incomplete. Metrics are read for done
    and skipped runs only; an unreadable ``metrics.json`` becomes the status
    rather than a crash, so one broken run cannot hide the others.
    """
    run_dir = Path(run_dir)
    name = name if name is not None else run_dir.name
    overrides = _load_overrides(run_dir / ".hydra" / "overrides.yaml")
    report_metrics = _load_report_metrics(run_dir / ".hydra" / "config.yaml")
    error: dict[str, Any] | None = None
    seconds = digest = None
    status_path, error_path = run_dir / "status.json", run_dir / "error.json"
    metrics_path = run_dir / "metrics.json"
    if status_path.is_file():
        data, reason = _read_json(status_path)
        if reason is not None or not isinstance(data, dict):
            state = "bad status"
            status = f"bad status.json: {reason or 'not a JSON object'}"
        else:
            state = str(data.get("state", "incomplete"))
            seconds = data.get("seconds") if isinstance(data.get("seconds"), (int, float)) else None
            digest = data.get("config_digest")
            if state == "failed":
                err = data.get("error") if isinstance(data.get("error"), dict) else {}
                error = {"type": err.get("type"), "message": str(err.get("message", "")),
                         "traceback": err.get("traceback")}
            status = state
    elif error_path.is_file():
        data, reason = _read_json(error_path)
        message = str(data.get("error", "")) if isinstance(data, dict) else (reason or str(data))
        state, error = "failed", {"type": None, "message": message, "traceback": None}
        status = state
    elif metrics_path.is_file():
        state = status = "done"
    else:
        state = status = "incomplete"
    if state == "failed" and error is not None:
        first = _first_line(error["message"])
        status = f"failed: {first}" if first else "failed"

    metrics: dict[str, float | None] = {}
    # only finished runs: a failed run's metrics may be partial, an interrupted
    # ("running") run's metrics.json may be left from an older config
    if state in ("done", "skipped") and metrics_path.is_file():
        data, reason = _read_json(metrics_path)
        if reason is None and not isinstance(data, dict):
            reason = "not a JSON object"
        if reason is not None:
            state, status = "bad metrics", f"bad metrics.json: {_first_line(reason)}"
            error = {"type": "bad metrics.json", "message": reason, "traceback": None}
        else:
            metrics = flatten_metrics(data)
    return RunRecord(name=name, path=run_dir, state=state, status=status, error=error,
                     overrides=overrides, metrics=metrics, report_metrics=report_metrics,
                     seconds=seconds, config_digest=digest if isinstance(digest, str) else None)


# --------------------------------------------------------------------------- the table


def better(metric_key: str) -> Direction | None:
    """Whether a higher (``max``) or lower (``min``) value is better; None for counts.

    Decided by the last path component that is not a number (``recall.3`` -> ``recall``),
    split on ``_``: accuracy/precision/recall/IoU/success rate/MnRE/fps are maximised;
    errors, distances, times and memory (``_m``, ``_deg``, ``_ms``, ``_s``, ``rss``,
    ``mb``) minimised; counts such as ``n_gt`` have no better side.
    """
    parts = [p for p in metric_key.lower().split(".") if p and not p.isdigit()]
    if not parts:
        return None
    name = parts[-1]
    if name == "n_invalid_pred":
        return "min"
    if name.startswith("n_") or name in ("n", "count"):
        return None
    tokens = [t for t in name.split("_") if t]
    if name.endswith("success_rate") or any(t in _MAX_TOKENS for t in tokens):
        return "max"
    if any(t in _MIN_TOKENS for t in tokens):
        return "min"
    if len(tokens) > 1 and tokens[-1] in _MIN_LAST_TOKENS:  # a unit suffix: _m, _deg, _ms, _s
        return "min"
    if name in _MIN_LAST_TOKENS - {"m"}:  # a bare "ms"/"s"/"deg" component
        return "min"
    return None


def _unique(items: Iterable[str]) -> list[str]:
    return list(dict.fromkeys(items))


def _swept_keys(runs: list[RunRecord]) -> list[str]:
    """Override keys whose value differs between runs (all of them for a single run)."""
    keys = _unique(k for run in runs for k in run.overrides)
    if len(runs) == 1:
        return keys
    return [k for k in keys
            if len({(k in r.overrides, r.overrides.get(k)) for r in runs}) > 1]


def _is_close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)


def _best(runs: list[RunRecord], metric_keys: list[str],
          directions: Mapping[str, Direction | None]) -> dict[str, list[str]]:
    best: dict[str, list[str]] = {}
    for key in metric_keys:
        direction = directions[key]
        values = [(r.name, v) for r in runs if (v := r.metrics.get(key)) is not None]
        if direction is None or not values:
            continue
        pick = max if direction == "max" else min
        target = pick(v for _, v in values)
        best[key] = [n for n, v in values if _is_close(v, target)]
    return best


def build_report(sweep_dir: Path, metrics: list[str] | None = None) -> Report:
    """Gather the sweep: rows, swept columns, metric columns and the best run per metric.

    Metric columns: ``metrics`` when given; else the union of the runs' ``report.metrics``
    config lists (in order); else every metric any run has, sorted.
    """
    sweep_dir = Path(sweep_dir)
    runs = [load_run(p, p.relative_to(sweep_dir).as_posix()) for p in find_runs(sweep_dir)]
    if metrics:
        metric_keys = _unique(metrics)
    else:
        metric_keys = _unique(k for r in runs for k in r.report_metrics)
        if not metric_keys:
            metric_keys = sorted({k for r in runs for k in r.metrics})
    directions = {k: better(k) for k in metric_keys}
    return Report(sweep_dir=sweep_dir, runs=runs, swept_keys=_swept_keys(runs),
                  metric_keys=metric_keys, best=_best(runs, metric_keys, directions),
                  directions=directions)


def missing_metrics(report: Report) -> list[str]:
    """Metric columns no run has a value for (a typo in ``--metrics``, or all runs failed)."""
    return [k for k in report.metric_keys
            if all(r.metrics.get(k) is None for r in report.runs)]


def fmt_number(value: float | None) -> str:
    """4 significant digits; whole numbers (counts) in full; "" for no value."""
    if value is None:
        return ""
    if float(value).is_integer() and abs(value) < 1e15:
        return str(int(value))
    return f"{value:.4g}"


def _md_cell(text: str) -> str:
    return text.replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")


_ARROWS = {"max": " \u2191", "min": " \u2193", None: ""}


def markdown_table(report: Report) -> str:
    """The table as GitHub Markdown; the best value of each metric column in bold."""
    header = ["run", "status", *report.swept_keys,
              *(f"{k}{_ARROWS[report.directions[k]]}" for k in report.metric_keys)]
    lines = ["| " + " | ".join(_md_cell(h) for h in header) + " |",
             "|" + "|".join([":---"] * (2 + len(report.swept_keys))
                            + ["---:"] * len(report.metric_keys)) + "|"]
    for run in report.runs:
        cells = [run.name, run.status, *(run.overrides.get(k) or "" for k in report.swept_keys)]
        for key in report.metric_keys:
            text = fmt_number(run.metrics.get(key))
            if text and run.name in report.best.get(key, ()):
                text = f"**{text}**"
            cells.append(text)
        lines.append("| " + " | ".join(_md_cell(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


def csv_text(report: Report) -> str:
    """The table as CSV at full precision, ending with a ``run=best`` row of run names."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["run", "status", *report.swept_keys, *report.metric_keys])
    for run in report.runs:
        values = [run.metrics.get(k) for k in report.metric_keys]
        writer.writerow([run.name, run.status,
                         *(run.overrides.get(k) or "" for k in report.swept_keys),
                         *("" if v is None else repr(v) for v in values)])
    writer.writerow(["best", "", *([""] * len(report.swept_keys)),
                     *(";".join(report.best.get(k, [])) for k in report.metric_keys)])
    return buf.getvalue()


def report_json(report: Report, plots: list[str] | None = None) -> dict[str, Any]:
    """The report as plain data (``report.json``)."""
    return {
        "sweep_dir": str(report.sweep_dir),
        "runs": [{"run": r.name, "status": r.status, "state": r.state, "error": r.error,
                  "overrides": dict(r.overrides),
                  "swept": {k: r.overrides.get(k) for k in report.swept_keys},
                  "metrics": {k: r.metrics[k] for k in report.metric_keys if k in r.metrics},
                  "seconds": r.seconds, "config_digest": r.config_digest}
                 for r in report.runs],
        "swept_keys": list(report.swept_keys),
        "metric_keys": list(report.metric_keys),
        "directions": dict(report.directions),
        "best": {k: list(v) for k, v in report.best.items()},
        "counts": report.counts(),
        "plots": list(plots or []),
    }


# --------------------------------------------------------------------------- plots


def sanitize(name: str) -> str:
    """A file-name-safe form of a metric or override key."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def _number(text: str | None) -> float | None:
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def _excluded_note(report: Report, used: set[str]) -> str:
    """``2 of 3 runs; 1 failed``: why runs are missing from a plot."""
    left: dict[str, int] = {}
    for run in report.runs:
        if run.name not in used:
            why = {"done": "no value", "skipped": "no value"}.get(run.state, run.state)
            left[why] = left.get(why, 0) + 1
    note = f"{len(used)} of {len(report.runs)} runs"
    return note + "".join(f"; {n} {why}" for why, n in left.items())


def _plot_png(report: Report, metric: str, key: str) -> bytes | None:
    """One metric against one swept key (PNG bytes), or None where there is nothing to show."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    others = [k for k in report.swept_keys if k != key]
    points = [(r, v) for r in report.runs if (v := r.metrics.get(metric)) is not None]
    if len(points) < 2 or len({r.overrides.get(key) for r, _ in points}) < 2:
        return None
    numeric = all(_number(r.overrides.get(key)) is not None for r, _ in points)
    # (group label) -> (x value) -> metric values; duplicates are averaged
    groups: dict[str, dict[Any, list[float]]] = {}
    for run, value in points:
        label = ", ".join(f"{k}={run.overrides.get(k) or '(unset)'}" for k in others)
        raw = run.overrides.get(key)
        x: Any = _number(raw) if numeric else (raw if raw is not None else "(unset)")
        groups.setdefault(label, {}).setdefault(x, []).append(value)
    fig = Figure(figsize=(6.4, 4.2), dpi=100, layout="constrained")
    ax = fig.subplots()
    if numeric:
        for label, series in groups.items():
            xs = sorted(series)
            ax.plot(xs, [sum(series[x]) / len(series[x]) for x in xs], marker="o",
                    label=label or None)
    else:
        cats = sorted({x for series in groups.values() for x in series}, key=str)
        width = 0.8 / len(groups)
        for i, (label, series) in enumerate(groups.items()):
            pos = [j for j, c in enumerate(cats) if c in series]
            ax.bar([p - 0.4 + width * (i + 0.5) for p in pos],
                   [sum(series[cats[p]]) / len(series[cats[p]]) for p in pos], width=width,
                   label=label or None)
        ax.set_xticks(range(len(cats)), [str(c) for c in cats])
        ax.margins(y=0.25)  # head room for the legend above the bars
    direction = report.directions.get(metric)
    ax.set_xlabel(key)
    ax.set_ylabel(metric + _ARROWS[direction])
    used = {r.name for r, _ in points}
    ax.set_title(f"{metric} vs {key}\n{_excluded_note(report, used)}", fontsize=10)
    ax.grid(True, alpha=0.3)
    if others:
        ax.legend(fontsize=8, loc="best")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def write_plots(report: Report, plots_dir: Path) -> list[Path]:
    """``<metric>__vs__<key>.png`` for each plottable pair; the folder is replaced whole."""
    plots_dir = Path(plots_dir)
    written: list[Path] = []
    with atomic_dir(plots_dir) as tmp:
        names: set[str] = set()
        for key in report.swept_keys:
            for metric in report.metric_keys:
                png = _plot_png(report, metric, key)
                if png is None:
                    continue
                stem = sanitize(f"{metric}__vs__{key}")
                name, i = f"{stem}.png", 1
                while name in names:  # two keys that sanitize alike
                    i += 1
                    name = f"{stem}_{i}.png"
                names.add(name)
                write_bytes(tmp / name, png)
                written.append(plots_dir / name)
    return written


# --------------------------------------------------------------------------- output


def markdown_document(report: Report, plots: list[Path]) -> str:
    """``report.md``: summary, table, then the plots as images."""
    text = [f"# Sweep report: {report.sweep_dir}", "", report.summary(), "",
            markdown_table(report)]
    if report.best:
        text += ["Bold: the best value per column (\u2191 higher is better, \u2193 lower).", ""]
    if plots:
        text += ["## Plots", ""]
        text += [f"![{p.stem}](plots/{p.name})" for p in plots]
        text.append("")
    return "\n".join(text)


@dataclass
class ReportFiles:
    """What ``write_report`` wrote."""

    markdown: Path
    csv: Path
    json: Path
    plots: list[Path]


def write_report(report: Report, out_dir: Path) -> ReportFiles:
    """Write report.md, report.csv, report.json and plots/*.png under ``out_dir``, atomically."""
    out_dir = Path(out_dir)
    plots = write_plots(report, out_dir / "plots")
    csv_path = write_text(out_dir / "report.csv", csv_text(report))
    json_path = write_json(out_dir / "report.json",
                           report_json(report, [f"plots/{p.name}" for p in plots]))
    md_path = write_text(out_dir / "report.md", markdown_document(report, plots))
    return ReportFiles(markdown=md_path, csv=csv_path, json=json_path, plots=plots)


__all__ = ["Report", "ReportFiles", "RunRecord", "better", "build_report", "csv_text",
           "find_runs", "flatten_metrics", "load_run", "markdown_table", "missing_metrics",
           "parse_override", "report_json", "write_plots", "write_report"]
