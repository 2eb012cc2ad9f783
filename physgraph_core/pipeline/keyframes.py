"""Key frames: which detections of an object the reasoner looks at.

While frames stream in, each object keeps a pool of candidate detections
(``KeyframeParams.candidates``): the largest masks above ``min_score``, one per view (two
views differ when the camera moved ``min_view_change_m`` or turned
``min_view_change_deg``). When the map is read, ``select_keyframes`` picks ``count`` of
them:

- ``largest``: the largest masks, as the paper says;
- ``coverage`` (the default): the largest mask first, then, one at a time, the candidate
  that shows the most surface the chosen ones do not, counted in ``coverage_voxel_m``
  voxels of the points the detection lifted. The three largest views of a 3 m counter
  all show its middle, and those of a chest of drawers all show the opened top drawer
  in front of the others; a view of each end, or from the side, shows the parts the
  largest views hide.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .params import KEYFRAME_SELECTIONS, KeyframeParams

_MASK = (1 << 21) - 1  # voxel indices are packed into one int64: 21 bits per axis


@dataclass(order=True)
class KeyframeCandidate:
    """A detection that may serve as one of an object's key frames. Ordered by mask
    area (then frame index). ``voxels`` are the packed voxel keys of its lifted points
    (``surface_voxels``), for the coverage selection."""

    area: int
    frame_index: int
    score: float = field(compare=False)
    mask: np.ndarray = field(compare=False, repr=False)
    pose: np.ndarray | None = field(default=None, compare=False, repr=False)
    voxels: np.ndarray | None = field(default=None, compare=False, repr=False)


def surface_voxels(points: np.ndarray, size: float) -> np.ndarray:
    """The distinct ``size`` voxels that ``points`` (N, 3) occupy, each packed into one
    int64 (sorted), so that views compare by set difference on small integer arrays.
    Each axis keeps its index modulo 2**21: voxels that far apart (105 km at 5 cm) share
    a key, which no two views of one object can tell apart, and world coordinates of
    any size (a map in UTM) pack without overflow."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    idx = np.floor(pts / size).astype(np.int64) & _MASK
    return np.unique((idx[:, 0] << 42) | (idx[:, 1] << 21) | idx[:, 2])


def select_keyframes(candidates: list[KeyframeCandidate], params: KeyframeParams
                     ) -> list[KeyframeCandidate]:
    """``params.count`` of the candidates, largest mask first (see the module docstring).
    A candidate without voxels adds no coverage; ties go to the larger mask."""
    if params.selection not in KEYFRAME_SELECTIONS:
        raise ValueError(f"pipeline.keyframes.selection: {params.selection!r} is not one "
                         f"of {KEYFRAME_SELECTIONS}")
    ranked = sorted(candidates, reverse=True)
    if params.selection == "largest" or len(ranked) <= params.count:
        return ranked[:params.count]
    empty = np.zeros(0, dtype=np.int64)
    chosen = [ranked[0]]
    rest = ranked[1:]
    seen = ranked[0].voxels if ranked[0].voxels is not None else empty
    while len(chosen) < params.count and rest:
        gains = [0 if c.voxels is None else int(np.count_nonzero(
            ~np.isin(c.voxels, seen, assume_unique=True))) for c in rest]
        best = int(np.argmax(gains))  # the first of equal gains: the larger mask
        pick = rest.pop(best)
        chosen.append(pick)
        if pick.voxels is not None:
            seen = np.union1d(seen, pick.voxels)
    return chosen


__all__ = ["KeyframeCandidate", "select_keyframes", "surface_voxels"]
