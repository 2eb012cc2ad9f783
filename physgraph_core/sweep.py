"""Run status on disk, so sweeps survive failures and interruptions.

Why: a 40-run ablation must not die with its fifth run, nor redo 39 runs after a crash.
Every run folder (and every scene folder of a dataset-level run) gets ``status.json``:
``running`` when it starts, then ``done``, ``failed`` (with the error and traceback) or
``interrupted`` (SIGINT / SIGTERM: one line, no traceback, exit 130). A run holds
``.physgraph.lock`` in its folder while it works, so a second run into the same folder
stops at once instead of interleaving files; a lock whose process is gone is taken over.
A run lists what it wrote in ``outputs.json``; the next run into that folder deletes
those files first (``clear_outputs``), so no output of an earlier config survives beside
the new ones, and nothing else in the folder is touched.
A rerun into the same folder (``hydra.sweep.dir=...``) skips what is ``done`` with the
same config digest. ``SweepSummary`` (a Hydra callback in ``conf/config.yaml``) writes
``sweep.json`` over all runs when a multirun ends and prints what failed.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import socket
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from .atomic import write_json

log = logging.getLogger("physgraph")

T = TypeVar("T")

STATUS_FILE = "status.json"
SWEEP_FILE = "sweep.json"
LOCK_FILE = ".physgraph.lock"
OUTPUTS_FILE = "outputs.json"
EXIT_INTERRUPTED = 130
FAILED_RUNS: list[str] = []  # filled by SweepSummary: the run folders that failed
# sweep values refused before launch (an unknown plugin name), with why; see reject_unknown
REJECTED: list[dict[str, str]] = []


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


def require_done(run_dir: Path, allow_incomplete: bool = False) -> None:
    """Stop with a one-line ``InputError`` when ``run_dir``'s status says it did not
    finish (running, failed, interrupted, stopped): its outputs may be partial or an
    earlier run's. A folder without ``status.json`` (made by hand) is taken as it is."""
    from .errors import InputError

    status = read_status(run_dir)
    state = status.get("state") if status else None
    if state is None or state == "done" or allow_incomplete:
        return
    raise InputError(f"run {run_dir} is {state}, not done, so its outputs may be partial or "
                     "a previous run's; rerun it, or pass --allow-incomplete",
                     path=Path(run_dir) / STATUS_FILE)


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


class Interrupted(BaseException):
    """SIGTERM, raised like KeyboardInterrupt so the same handler records it."""


def mark_interrupted(folder: Path, digest: str, started: float, why: str) -> None:
    write_json(Path(folder) / STATUS_FILE, {"state": "interrupted", "config_digest": digest,
                                            "seconds": time.perf_counter() - started,
                                            "signal": why})


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True


@contextlib.contextmanager
def run_lock(folder: Path) -> Iterator[None]:
    """Hold ``folder/.physgraph.lock`` (pid and host) while the body runs; another live
    holder stops this run with a one-line ``RunLocked`` naming the folder and the pid."""
    from .errors import RunLocked

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_FILE
    me = {"pid": os.getpid(), "host": socket.gethostname()}
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                held = json.loads(path.read_text())
                pid, host = int(held["pid"]), str(held.get("host", ""))
            except (OSError, ValueError, KeyError, TypeError):
                pid, host = -1, me["host"]  # unreadable: a crashed writer's; take it
            if host == me["host"] and (pid < 0 or not _pid_alive(pid)):
                path.unlink(missing_ok=True)  # its process is gone: stale
                continue
            raise RunLocked(f"another run (pid {pid} on {host}) is writing into {folder}; "
                             f"wait for it, or delete {path} if it is not running",
                             path=folder) from None
        with os.fdopen(fd, "w") as f:
            json.dump(me, f)
        break
    else:  # taken over twice and lost both times: another run is starting right now
        raise RunLocked(f"another run is starting in {folder}; try again", path=folder)
    try:
        yield
    finally:
        path.unlink(missing_ok=True)


@contextlib.contextmanager
def sigterm_raises() -> Iterator[None]:
    """Turn SIGTERM into ``Interrupted`` for the body (main thread only), then restore."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise Interrupted(signal.Signals(signum).name)

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def clear_outputs(folder: Path) -> list[Path]:
    """Delete the files the previous run into ``folder`` listed in ``outputs.json`` (and
    the folders that leaves empty); returns what was deleted. Files it did not list, a
    user's among them, stay."""
    folder = Path(folder).resolve()
    try:
        listed = json.loads((folder / OUTPUTS_FILE).read_text())["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    gone: list[Path] = []
    parents: set[Path] = set()
    for rel in listed if isinstance(listed, list) else []:
        path = (folder / str(rel)).resolve()
        if folder not in path.parents or not path.is_file():
            continue  # never outside the run folder
        path.unlink()
        gone.append(path)
        parents.update(p for p in path.parents if folder in p.parents)
    for p in sorted(parents, key=lambda q: len(q.parts), reverse=True):
        with contextlib.suppress(OSError):
            p.rmdir()  # only if empty
    (folder / OUTPUTS_FILE).unlink(missing_ok=True)
    return gone


def record_outputs(folder: Path, paths: Iterable[Path]) -> Path:
    """``outputs.json``: every file under ``folder`` among ``paths`` (folders expanded)."""
    folder = Path(folder).resolve()
    files: set[str] = set()
    for p in paths:
        p = Path(p).resolve()
        for f in (p.rglob("*") if p.is_dir() else [p]):
            if folder in f.parents and f.is_file():
                files.add(f.relative_to(folder).as_posix())
    return write_json(folder / OUTPUTS_FILE, {"files": sorted(files)})


def run_recorded(out_dir: Path, multirun: bool, digest_of: Callable[[], str],
                 work: Callable[[str], T], status: dict[str, int]) -> tuple[T, str, float] | None:
    """One Hydra job with its ``status.json``: skip it when a resumed sweep already did
    it with this config, else mark it running, run ``work(digest)`` and return (its
    result, the config digest, the start time). A failure is recorded in ``status.json`` and
    ``status["code"]`` set to 2; in a sweep the other jobs go on (None is returned), a
    single run stops with one line for our own errors and a traceback for others. The
    caller marks the job done (``mark_done``) when it really is."""
    from .errors import RunLocked, as_user_error

    digest, started = "", time.perf_counter()
    try:  # resolving the config may fail too (an unset ${oc.env:...}): recorded
        digest = digest_of()
        if multirun and is_done(out_dir, digest):
            log.info("physgraph: %s: done before with this config, kept", out_dir)
            return None
        with run_lock(out_dir), sigterm_raises():
            started = mark_running(out_dir, digest)
            return work(digest), digest, started
    except RunLocked as exc:  # the folder is another run's: its status stays as it is
        status["code"] = 2
        log.error("physgraph: error: %s", exc)
        if multirun:
            return None
        raise SystemExit(2) from None
    except (KeyboardInterrupt, Interrupted) as exc:
        why = str(exc) or "SIGINT"
        mark_interrupted(out_dir, digest, started, why)
        log.warning("physgraph: interrupted (%s); %s is marked interrupted (a rerun into it "
                    "resumes what can be resumed)", why, out_dir)
        raise SystemExit(EXIT_INTERRUPTED) from None
    except Exception as exc:  # noqa: BLE001 - recorded in status.json; see below
        try:
            mark_failed(out_dir, digest, started, exc)
        except OSError as why:  # the disk that failed the run may refuse the status too
            log.error("physgraph: cannot record the failure in %s: %s", out_dir, why)
        status["code"] = 2
        user = as_user_error(exc)  # a full disk, no permission, too little memory: one line
        if user is None:
            # the traceback goes to the run log; a single run also shows it (a bug of ours)
            log.error("physgraph: run %s failed", out_dir, exc_info=exc,
                      extra={"file_only": True})
            if multirun:  # the other runs of the sweep go on
                log.error("physgraph: run %s failed: %s: %s (traceback in its log)", out_dir,
                          type(exc).__name__, exc)
                return None
            raise
        log.error("physgraph: error: %s", user)
        if multirun:
            return None
        raise SystemExit(2) from None


def redact_snapshot(out_dir: Path) -> None:
    """The job's ``.hydra/`` files without the secrets a command line gave (Hydra wrote
    them before the job started)."""
    from hydra.core.hydra_config import HydraConfig

    from .provenance import redact_hydra_snapshot

    subdir = HydraConfig.get().output_subdir
    if subdir is not None:
        redact_hydra_snapshot(out_dir / str(subdir))


def reject_unknown(argv: list[str], known: dict[str, list[str]]) -> list[str]:
    """A multirun's overrides without the plugin names no installed plugin has.

    Hydra checks every job's config before it launches any, so one unknown name in
    ``detector=geometric,nosuch`` would stop the whole sweep. Each such name is left out
    and recorded in ``REJECTED`` (``sweep.json``, the summary, exit code 2); the others run.
    ``known`` maps a plugin kind to its names; sweep syntax beyond a plain comma list
    (``choice()``, ``range()``, globs) and a list of only unknown names go to Hydra as given.
    """
    from .errors import PluginNotFoundError

    REJECTED.clear()
    out = []
    for arg in argv:
        key, sep, value = arg.partition("=")
        kind = key.lstrip("+~")
        if sep and kind in known and "," in value and not any(c in value for c in "()[]{}*"):
            names = [v.strip() for v in value.split(",")]
            good = [n for n in names if n in known[kind]]
            if good and len(good) < len(names):
                for bad in (n for n in names if n not in known[kind]):
                    REJECTED.append({"override": f"{kind}={bad}",
                                     "error": str(PluginNotFoundError(kind, bad, known[kind]))})
                arg = f"{key}={','.join(good)}"
        out.append(arg)
    return out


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
    return 2 if FAILED_RUNS or REJECTED else status["code"]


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
        if REJECTED:
            summary["rejected"] = list(REJECTED)
        write_json(sweep_dir / SWEEP_FILE, summary)
        failed = [r for r in summary["runs"] if r["state"] != "done"]
        FAILED_RUNS[:] = [r["run"] for r in failed]
        counts = ", ".join(f"{n} {state}" for state, n in sorted(summary["counts"].items()))
        # the sweep's summary, like a run's table: stdout (the full record is sweep.json)
        print(f"physgraph: sweep {sweep_dir}: {len(summary['runs'])} runs ({counts})")
        for r in failed:
            print(f"  run {r['run']}: {r['state']}: {r['error'] or ''}".rstrip(": "))
        for r in REJECTED:
            print(f"  not run: {r['override']}: {r['error']}")
