"""The procedural catalogue the scene composer draws from: one ``Category`` per kind
of furniture (seeded builder, placement, whether it holds things, mass range).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..assets import AssetSpec
from .appliances import make_fridge, make_microwave, make_oven
from .cabinets import (make_drawer_cabinet, make_front_cabinet, make_shelf,
                       make_sliding_cabinet)
from .small import make_bottle, make_random_mug, make_storage_box
from .tables import make_random_table


@dataclass(frozen=True)
class Category:
    """A catalogue entry: seeded builder, where the composer puts it ("wall": back to a
    wall, front out; "floor": free-standing; "surface": on a top or in a cavity), whether
    it has "in" cavities, and the plausible empty mass range (kg) its builds fall in."""

    build: Callable[[np.random.Generator], AssetSpec]
    placement: str
    holds: bool
    mass_kg: tuple[float, float]


CATEGORIES: dict[str, Category] = {
    "cabinet": Category(make_front_cabinet, "wall", True, (10.0, 80.0)),
    "drawer_cabinet": Category(make_drawer_cabinet, "wall", True, (10.0, 80.0)),
    "sliding_cabinet": Category(make_sliding_cabinet, "wall", True, (15.0, 80.0)),
    "shelf": Category(make_shelf, "wall", True, (8.0, 80.0)),
    "fridge": Category(make_fridge, "wall", True, (30.0, 120.0)),
    "oven": Category(make_oven, "wall", True, (20.0, 80.0)),
    "table": Category(make_random_table, "floor", False, (5.0, 60.0)),
    "microwave": Category(make_microwave, "surface", True, (4.0, 25.0)),
    "box": Category(make_storage_box, "surface", True, (0.05, 6.0)),
    "mug": Category(make_random_mug, "surface", False, (0.2, 0.6)),
    "bottle": Category(make_bottle, "surface", False, (0.01, 1.0)),
}


PROCEDURAL_ASSETS: dict[str, Callable[[np.random.Generator], AssetSpec]] = {
    name: cat.build for name, cat in CATEGORIES.items()}


def placement(category: str) -> str:
    """Where the composer puts ``category``: "wall", "floor" or "surface"."""
    return CATEGORIES[category].placement


def can_hold(category: str) -> bool:
    """Whether ``category`` has "in" cavities small objects can be put into."""
    return CATEGORIES[category].holds
