"""Where messages go: PhysGraph's own through ``logging``, the rest quiet unless asked for.

Under Hydra (``run``, ``train``) the job is named ``physgraph`` and
``conf/hydra/job_logging/physgraph.yaml`` sends PhysGraph's loggers (``physgraph``,
``physgraph_core.*``, ``physgraph_plugins.*``) at INFO to the run's ``physgraph.log`` and,
as bare messages, to stderr; other libraries' INFO lines are dropped (root at WARNING), and
stdout keeps the progress bars and the summary table. ``hydra.verbose=true`` (or a logger
name) brings them back, and with them other libraries' progress bars. The other commands
call :func:`setup_cli_logging` for the same split without a log file.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Sequence

PHYSGRAPH_LOGGERS = ("physgraph", "physgraph_core", "physgraph_plugins")
# foreign progress bars (tqdm: Hugging Face's "Loading weights", ultralytics, ...)
QUIET_ENV = {"HF_HUB_DISABLE_PROGRESS_BARS": "1", "TQDM_DISABLE": "1",
             "TRANSFORMERS_VERBOSITY": "error"}


class ConsoleFilter(logging.Filter):
    """Keeps records logged with ``extra={"file_only": True}`` out of the terminal: the
    run's summary goes to the log file while the terminal shows the table instead."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not getattr(record, "file_only", False)


def wants_verbose(overrides: Sequence[str]) -> bool:
    """Whether Hydra overrides ask for verbose logging (``hydra.verbose=...``)."""
    return any(o.lstrip("+~").startswith("hydra.verbose=") and
               o.split("=", 1)[1].strip().lower() not in ("", "false", "[]", "null")
               for o in overrides)


def quiet_foreign_output(verbose: bool = False) -> None:
    """Silence other libraries' progress bars (env, read when they import) unless verbose;
    a value the user set already is kept."""
    if verbose:
        return
    for key, value in QUIET_ENV.items():
        os.environ.setdefault(key, value)


def setup_cli_logging(verbose: bool = False) -> None:
    """Non-Hydra commands: PhysGraph's INFO as bare lines on stderr, others' WARNING."""
    quiet_foreign_output(verbose)
    root = logging.getLogger()
    if not root.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(message)s"))
        handler.addFilter(ConsoleFilter())
        root.addHandler(handler)
    root.setLevel(logging.DEBUG if verbose else logging.WARNING)
    for name in PHYSGRAPH_LOGGERS:
        logging.getLogger(name).setLevel(logging.INFO)
