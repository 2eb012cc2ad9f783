"""Errors that name what was wrong: the file, frame, field or key.

Every error a user can cause derives from ``PhysGraphError``; the CLI prints its message
alone, without a traceback.
"""

from __future__ import annotations


class PhysGraphError(Exception):
    """Base of all user-facing errors."""


class InputError(PhysGraphError):
    """Bad input data: names the file and, where known, the frame and field."""

    def __init__(self, message: str, *, path: object = None, frame: int | None = None,
                 field: str | None = None) -> None:
        where = []
        if path is not None:
            where.append(f"file {path}")
        if frame is not None:
            where.append(f"frame {frame}")
        if field is not None:
            where.append(f"field {field!r}")
        self.path, self.frame, self.field = path, frame, field
        super().__init__(f"{message} ({', '.join(where)})" if where else message)


class ConfigError(PhysGraphError):
    """An invalid configuration value: names the key."""


class PluginNotFoundError(ConfigError):
    """An unknown plugin name: lists the names that exist for that kind."""

    def __init__(self, kind: str, name: str, available: list[str]) -> None:
        self.kind, self.name, self.available = kind, name, available
        names = ", ".join(sorted(available)) or "(none installed)"
        super().__init__(f"unknown {kind} plugin {name!r}; available {kind} plugins: {names}")


class RunLocked(InputError):
    """Another live run is writing into the same folder: nothing of it may be touched."""


class SystemLimitError(PhysGraphError):
    """The machine refused: no permission, a full or read-only disk, not enough memory,
    input nested deeper than Python parses. The user can fix it; no traceback helps."""


def as_user_error(exc: BaseException) -> PhysGraphError | None:
    """``exc`` as one line a user can act on, or None for a bug (which keeps its traceback).

    OSErrors name the path and the reason (``[Errno 28] No space left on device``), a
    MemoryError asks for smaller sizes, a RecursionError names over-deep input.
    """
    if isinstance(exc, PhysGraphError):
        return exc
    if isinstance(exc, OSError) and exc.errno is not None:
        where = f" {exc.filename}" if exc.filename else ""
        return SystemLimitError(f"cannot write or read{where}: [Errno {exc.errno}] "
                                f"{exc.strerror}")
    if isinstance(exc, MemoryError):
        return SystemLimitError("out of memory: the sizes asked for (image size, frames, "
                                "voxels, map resolution) do not fit; choose smaller ones")
    if isinstance(exc, RecursionError):
        return SystemLimitError("input nested too deeply to process (RecursionError)")
    return None
