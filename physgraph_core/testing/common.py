"""What every conformance check shares: raising with the backend and call named, safe
calls, frame copies and comparisons."""

from __future__ import annotations

from collections.abc import Callable
import copy
from typing import Any

import numpy as np

from ..types import Frame


MOTIONS = ("revolute", "prismatic", "fixed")
UNIT_ATOL = 1e-3  # |norm - 1| allowed for an embedding row


# --- helpers ------------------------------------------------------------------------------


def require(cond: object, where: str, msg: str) -> None:
    if not cond:
        raise AssertionError(f"{where}: {msg}")


def backend_name(backend: object) -> str:
    return type(backend).__name__


def shape_of(a: object) -> str:
    return str(tuple(a.shape)) if isinstance(a, np.ndarray) else type(a).__name__


def is_int(x: object) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))


def is_real(x: object) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(
        x, (bool, np.bool_))


def copy_frame(frame: Frame) -> Frame:
    return copy.deepcopy(frame)


def frame_unchanged(before: Frame, after: Frame, where: str) -> None:
    for field in ("rgb", "depth", "pose", "gt_instances", "gt_parts"):
        a, b = getattr(before, field), getattr(after, field)
        if a is None and b is None:
            continue
        require(a is not None and b is not None and np.array_equal(a, b, equal_nan=True),
                where, f"modified its input frame's {field!r} (backends must not write to "
                        "their inputs; copy first)")


def call_checked(fn: Callable[..., Any], where: str, *args: Any) -> Any:
    """Call a backend method; an exception becomes an AssertionError naming the call."""
    try:
        return fn(*args)
    except AssertionError:
        raise
    except Exception as exc:  # noqa: BLE001 - any crash is a contract failure
        raise AssertionError(f"{where} raised {type(exc).__name__}: {exc}") from exc


def dilate(mask: np.ndarray, r: int) -> np.ndarray:
    from scipy import ndimage

    return ndimage.binary_dilation(mask, iterations=r) if r > 0 else mask.copy()


def nearest_distance(points: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Distance of each point to its nearest reference point."""
    from scipy.spatial import cKDTree

    if len(points) == 0:
        return np.zeros(0)
    if len(reference) == 0:
        return np.full(len(points), np.inf)
    return cKDTree(reference).query(points, k=1)[0]


def check_frame_input(frame: Frame, where: str) -> None:
    require(isinstance(frame, Frame), where, f"input is a {type(frame).__name__}, not a Frame")
