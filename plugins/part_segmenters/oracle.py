"""The ``oracle`` part segmenter: part masks from the ground truth, for ablations.

The object is the ground-truth instance covering most of the object mask; its parts are
the frame's ground-truth part ids of that object (part ``k`` of object ``i`` has id
``100 * i + k + 1``, docs/scene-format.md), each cut to the object mask. Like the
``geometric`` segmenter it returns every part, the fixed body included, so the reasoner
names the body and the movers as it does on estimated parts. Needs ground-truth ids
(``gt/parts/`` and ``gt/instances/`` of a scene folder); ``needs_ground_truth`` makes the
pipeline ask the reader to decode them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physgraph_core.errors import InputError
from physgraph_core.interfaces import PartSegmenter, PluginConfig
from physgraph_core.types import Frame

PART_ID_STRIDE = 100  # part k of object i: 100 * i + k + 1


@dataclass
class OraclePartConfig(PluginConfig):
    name: str = "oracle"
    min_pixels: int = 20  # parts with fewer pixels inside the object mask are dropped


class OraclePartSegmenter(PartSegmenter):
    """Ground-truth parts of the object the mask covers most."""

    needs_ground_truth = True  # the pipeline then has the reader decode gt ids

    def __init__(self, cfg: OraclePartConfig | None = None) -> None:
        self.cfg = cfg or OraclePartConfig()
        if self.cfg.min_pixels < 1:
            raise ValueError("part_segmenter.min_pixels must be >= 1")

    def segment(self, frame: Frame, object_mask: np.ndarray) -> list[np.ndarray]:
        parts = frame.gt_parts
        if parts is None:
            raise InputError("part_segmenter=oracle needs ground-truth part ids (gt/parts/ "
                             "in a scene folder); this frame has none",
                             path=frame.source or None, frame=frame.index)
        mask = np.asarray(object_mask, dtype=bool)
        object_id = self._object_id(frame, mask)
        if object_id is None:
            return []
        ids = parts[mask].astype(np.int64)
        ids = ids[(ids > 0) & ((ids - 1) // PART_ID_STRIDE == object_id)]
        values, counts = np.unique(ids, return_counts=True)
        out = []
        for pid, n in zip(values.tolist(), counts.tolist()):  # in part order (k ascending)
            if n >= self.cfg.min_pixels:
                out.append(mask & (parts == pid))
        return out

    @staticmethod
    def _object_id(frame: Frame, mask: np.ndarray) -> int | None:
        """The majority ground-truth object id inside ``mask`` (structure, 0, excluded);
        from ``gt_instances`` where the frame has them, else from the part ids."""
        if frame.gt_instances is not None:
            ids = frame.gt_instances[mask].astype(np.int64)
        else:
            assert frame.gt_parts is not None
            ids = frame.gt_parts[mask].astype(np.int64)
            ids = np.where(ids > 0, (ids - 1) // PART_ID_STRIDE, 0)
        ids = ids[ids > 0]
        if len(ids) == 0:
            return None
        values, counts = np.unique(ids, return_counts=True)
        return int(values[int(np.argmax(counts))])  # ties: the smaller id


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="part_segmenter",
        name="oracle",
        factory=OraclePartSegmenter,
        config=OraclePartConfig,
        description="ground-truth part masks of the majority GT object (ablations; needs "
                    "gt/parts)",
    )
