"""Run status on disk, so sweeps survive failures and interruptions.

Why: a 40-run ablation must not die with its fifth run, nor redo 39 runs after a crash.
Every run folder (and every scene folder of a dataset-level run) gets ``status.json``:
``running`` when it starts, then ``done`` or ``failed`` (with the error and traceback).
A rerun into the same folder (``hydra.sweep.dir=...``) skips what is ``done`` with the
same config digest. ``SweepSummary`` (a Hydra callback in ``conf/config.yaml``) writes
``sweep.json`` over all runs when a multirun ends and prints what failed.
"""

from __future__ import annotations

import json
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from .atomic import write_json

T = TypeVar("T")

STATUS_FILE = "status.json"
SWEEP_FILE = "sweep.json"
FAILED_RUNS: list[str] = []  # filled by SweepSummary: the run folders that failed


def read_status(folder: Path) -> dict[str, Any] | None:
    """``folder/status.json``, or None when absent or unreadable (then: not done)."""
    try:
        data = json.loads((Path(folder) / STATUS_FILE).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def is_done(folder: Path, digest: str) -> bool:
    """Finished before with this very config: its outputs can be kept."""
    status = read_status(folder)
    return bool(status and status.get("state") == "done"
                and status.get("config_digest") == digest)


def mark_running(folder: Path, digest: str) -> float:
    write_json(Path(folder) / STATUS_FILE, {"state": "running", "config_digest": digest})
    return time.perf_counter()


def mark_done(folder: Path, digest: str, started: float) -> None:
    write_json(Path(folder) / STATUS_FILE, {"state": "done", "config_digest": digest,
                                            "seconds": time.perf_counter() - started})


def mark_failed(folder: Path, digest: str, started: float, exc: BaseException) -> None:
    """Record the error with its traceback (the message names the file, frame or field)."""
    write_json(Path(folder) / STATUS_FILE, {
        "state": "failed", "config_digest": digest, "seconds": time.perf_counter() - started,
        "error": {"type": type(exc).__name__, "message": str(exc),
                  "traceback": "".join(traceback.format_exception(exc))},
    })


def run_recorded(out_dir: Path, multirun: bool, digest_of: Callable[[], str],
                 work: Callable[[str], T], status: dict[str, int]) -> tuple[T, str, float] | None:
    """One Hydra job with its ``status.json``: skip it when a resumed sweep already did
    it with this config, else mark it running, run ``work(digest)`` and return (its
    result, the config digest, the start time). A failure is recorded in ``status.json`` and
    ``status["code"]`` set to 2; in a sweep the other jobs go on (None is returned), a
    single run stops with one line for our own errors and a traceback for others. The
    caller marks the job done (``mark_done``) when it really is."""
    from .errors import PhysGraphError

    digest, started = "", time.perf_counter()
    try:  # resolving the config may fail too (an unset ${oc.env:...}): recorded
        digest = digest_of()
        if multirun and is_done(out_dir, digest):
            print(f"physgraph: {out_dir}: done before with this config, kept")
            return None
        started = mark_running(out_dir, digest)
        return work(digest), digest, started
    except Exception as exc:  # noqa: BLE001 - recorded in status.json; see below
        mark_failed(out_dir, digest, started, exc)
        status["code"] = 2
        if not isinstance(exc, PhysGraphError):
            if multirun:  # the other runs of the sweep go on; the traceback is kept
                print(f"physgraph: run {out_dir} failed: {type(exc).__name__}: {exc}",
                      file=sys.stderr)
                return None
            raise
        print(f"physgraph: error: {exc}", file=sys.stderr)
        if multirun:
            return None
        raise SystemExit(2) from None


def call_hydra(task: Any, prog: str, argv: list[str], status: dict[str, int]) -> int:
    """Run a ``hydra.main`` task with ``argv`` as its command line; the exit code is 2
    when any job failed (a sweep's runs may have run in other processes, joblib or ray:
    SweepSummary read their status files in this one), else ``status["code"]``."""
    saved = sys.argv
    sys.argv = [prog, *argv]
    FAILED_RUNS.clear()
    try:
        task()
    finally:
        sys.argv = saved
    return 2 if FAILED_RUNS else status["code"]


def summarise_sweep(sweep_dir: Path, since: float | None = None) -> dict[str, Any]:
    """Every run folder's state under ``sweep_dir`` (those with ``.hydra/``), in job
    order; with ``since`` (a time.time()), only the runs launched since then (Hydra
    rewrites a job's ``.hydra/`` when it launches it), so folders left from an earlier,
    larger sweep into the same folder do not count."""
    from .errors import InputError
    from .report import find_runs

    try:
        folders = find_runs(sweep_dir)
    except InputError:  # no run folder (yet)
        folders = []
    runs = []
    for folder in folders:
        stamp = folder / ".hydra" / "overrides.yaml"
        if since is not None and (not stamp.is_file() or stamp.stat().st_mtime < since - 1.0):
            continue
        status = read_status(folder) or {"state": "incomplete"}
        runs.append({"run": folder.relative_to(sweep_dir).as_posix(),
                     "state": status.get("state"),
                     "error": (status.get("error") or {}).get("message")})
    counts: dict[str, int] = {}
    for r in runs:
        counts[str(r["state"])] = counts.get(str(r["state"]), 0) + 1
    return {"sweep_dir": str(sweep_dir), "counts": counts, "runs": runs}


try:  # the callback is only importable where Hydra is (always, for physgraph run)
    from hydra.experimental.callback import Callback
except ImportError:  # pragma: no cover
    Callback = object  # type: ignore[assignment,misc]


class SweepSummary(Callback):  # type: ignore[misc,valid-type]
    """At the end of a multirun: ``sweep.json`` and one line per failed run."""

    def __init__(self) -> None:
        self.started: float | None = None

    def on_multirun_start(self, config: Any, **kwargs: Any) -> None:
        self.started = time.time()

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        sweep_dir = Path(str(config.hydra.sweep.dir))
        if not sweep_dir.is_dir():
            return
        summary = summarise_sweep(sweep_dir, self.started)
        write_json(sweep_dir / SWEEP_FILE, summary)
        failed = [r for r in summary["runs"] if r["state"] != "done"]
        FAILED_RUNS[:] = [r["run"] for r in failed]
        counts = ", ".join(f"{n} {state}" for state, n in sorted(summary["counts"].items()))
        print(f"physgraph: sweep {sweep_dir}: {len(summary['runs'])} runs ({counts})")
        for r in failed:
            print(f"  run {r['run']}: {r['state']}: {r['error'] or ''}".rstrip(": "))
