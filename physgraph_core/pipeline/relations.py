"""Object-level edges: a minimum spanning tree over objects, labelled by the reasoner.

As in ConceptGraphs, the MST proposes which pairs are related at all (distance between
AABBs, so touching objects are neighbours whatever their size); the reasoner names each
relation, in the direction it reads ("mug on table").
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import minimum_spanning_tree

from ..interfaces import Reasoner
from ..types import ObjectEdge, ObjectNode, RelationQuery


def aabb_distances(objects: list[ObjectNode]) -> np.ndarray:
    """Gap between every two AABBs (0 when they touch or overlap)."""
    mins = np.stack([o.aabb.min for o in objects])
    maxs = np.stack([o.aabb.max for o in objects])
    gap = np.maximum(mins[:, None] - maxs[None], mins[None] - maxs[:, None])
    return np.linalg.norm(np.maximum(gap, 0.0), axis=-1)


def object_edges(objects: list[ObjectNode], reasoner: Reasoner, up: np.ndarray) -> list[ObjectEdge]:
    if len(objects) < 2:
        return []
    dist = aabb_distances(objects) + 1e-6  # csgraph treats 0 as "no edge"
    np.fill_diagonal(dist, 0.0)
    tree = minimum_spanning_tree(dist).tocoo()
    edges = []
    for i, j in sorted(zip(tree.row.tolist(), tree.col.tolist())):
        a, b = objects[i], objects[j]
        # ask both ways and keep the more confident reading
        r_ab, c_ab = reasoner.relate(RelationQuery(a, b, up))
        r_ba, c_ba = reasoner.relate(RelationQuery(b, a, up))
        if c_ba > c_ab:
            edges.append(ObjectEdge(b.id, a.id, r_ba, c_ba))
        else:
            edges.append(ObjectEdge(a.id, b.id, r_ab, c_ab))
    return edges
