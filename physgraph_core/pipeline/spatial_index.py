"""A uniform-grid index over object boxes, so association looks only at nearby objects.

Without it every detection is compared with every mapped object, and the cost per frame
grows with the map. Boxes are registered in the grid cells they cover (cell size about an
object's size); a query returns the ids registered in the cells its box covers, a small
superset of the boxes it overlaps, whatever the number of objects mapped elsewhere.
"""

from __future__ import annotations

from collections import defaultdict
from itertools import product

import numpy as np

from ..types import AABB

Cell = tuple[int, int, int]
MAX_CELLS_PER_BOX = 4096  # a box spanning more cells goes on the "large" list instead


class AABBGrid:
    """Object id -> box, indexed by the grid cells each box covers."""

    def __init__(self, cell_size: float = 0.5) -> None:
        if not cell_size > 0:
            raise ValueError(f"cell_size must be > 0, got {cell_size}")
        self.cell = float(cell_size)
        self._cells: dict[Cell, set[int]] = defaultdict(set)
        self._where: dict[int, list[Cell]] = {}
        self._large: set[int] = set()
        self.boxes: dict[int, AABB] = {}

    def __len__(self) -> int:
        return len(self.boxes)

    def _span(self, box: AABB, margin: float) -> list[Cell] | None:
        lo = np.floor((np.asarray(box.min) - margin) / self.cell).astype(np.int64)
        hi = np.floor((np.asarray(box.max) + margin) / self.cell).astype(np.int64)
        if np.prod(hi - lo + 1) > MAX_CELLS_PER_BOX:
            return None
        return list(product(*(range(int(a), int(b) + 1) for a, b in zip(lo, hi))))

    def insert(self, obj_id: int, box: AABB) -> None:
        """Add or move ``obj_id`` to ``box``."""
        if obj_id in self.boxes:
            self.remove(obj_id)
        self.boxes[obj_id] = box
        cells = self._span(box, 0.0)
        if cells is None:
            self._large.add(obj_id)
            return
        self._where[obj_id] = cells
        for c in cells:
            self._cells[c].add(obj_id)

    def remove(self, obj_id: int) -> None:
        for c in self._where.pop(obj_id, []):
            ids = self._cells[c]
            ids.discard(obj_id)
            if not ids:
                del self._cells[c]
        self._large.discard(obj_id)
        self.boxes.pop(obj_id, None)

    def query(self, box: AABB, margin: float = 0.0) -> list[int]:
        """Ids whose cells meet ``box`` grown by ``margin`` (sorted, for determinism)."""
        cells = self._span(box, margin)
        if cells is None:
            return sorted(self.boxes)
        found: set[int] = set(self._large)
        for c in cells:
            found |= self._cells.get(c, set())
        return sorted(found)


__all__ = ["AABBGrid"]
