"""Position words for parts laid out in a grid ("top left drawer"): one rule for the
benchmark's queries (``physgraph_bench/synth/queries.py``) and the query index
(``queries/index.py``), so the phrases a scene's ground truth uses are the phrases the
reasoner resolves."""

from __future__ import annotations

import numpy as np

ORDINALS = ("top", "second", "third", "fourth", "fifth", "sixth")


def ranks(values: np.ndarray, tol: float) -> np.ndarray:
    """Group sorted 1-D values into bands (a new band after a gap > ``tol``): band index
    per value, in ascending order of value."""
    order = np.argsort(values, kind="stable")
    bands = np.zeros(len(values), dtype=int)
    band = 0
    for prev, cur in zip(order[:-1], order[1:]):
        if values[cur] - values[prev] > tol:
            band += 1
        bands[cur] = band
    return bands


def row_words(n: int) -> list[str]:
    """Words for n rows from the top ([] when there are too many to name)."""
    if n == 1:
        return [""]
    if n == 2:
        return ["top", "bottom"]
    if n == 3:
        return ["top", "middle", "bottom"]
    return [*ORDINALS[: n - 1], "bottom"] if n <= len(ORDINALS) else []


def col_words(n: int) -> list[str]:
    """Words for n columns from the left ([] when there are too many to name)."""
    return {1: [""], 2: ["left", "right"], 3: ["left", "middle", "right"]}.get(n, [])
