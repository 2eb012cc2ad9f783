"""Progress bars for long work, one live display at a time.

rich allows one live display per console, and long work nests (a benchmark renders a suite,
which renders scenes, which render frames; a run perceives, reasons, exports, scores). So
:func:`progress_task` adds a line to the bar already on screen when there is one and opens
a bar otherwise; nested lines are removed when their work ends, top-level ones stay.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn,
                           TimeElapsedColumn, TimeRemainingColumn)

_LIVE: list[Progress] = []


class ProgressTask:
    """One line of the live bar (does nothing when progress is off)."""

    def __init__(self, bar: Progress | None = None, task: TaskID | None = None) -> None:
        self._bar, self._task = bar, task

    def advance(self, steps: float = 1.0) -> None:
        if self._bar is not None and self._task is not None:
            self._bar.advance(self._task, steps)

    def describe(self, description: str) -> None:
        if self._bar is not None and self._task is not None:
            self._bar.update(self._task, description=description)


def new_bar(**kwargs: Any) -> Progress:
    """A bar with PhysGraph's columns: what, bar, done/total, elapsed, remaining."""
    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), TimeRemainingColumn(), **kwargs)


@contextmanager
def progress_task(description: str, total: float | None, enabled: bool = True,
                  completed: float = 0) -> Iterator[ProgressTask]:
    """A progress line for ``total`` steps: on the live bar if one is up, else a new bar."""
    if not enabled:
        yield ProgressTask()
        return
    if _LIVE:
        bar = _LIVE[-1]
        task = bar.add_task(description, total=total, completed=completed)
        try:
            yield ProgressTask(bar, task)
        finally:
            bar.remove_task(task)
        return
    bar = new_bar()
    _LIVE.append(bar)
    try:
        with bar:
            yield ProgressTask(bar, bar.add_task(description, total=total, completed=completed))
    finally:
        _LIVE.pop()


__all__ = ["ProgressTask", "new_bar", "progress_task"]
