"""Procedural furniture: cabinets, shelves, tables, appliances and small objects built
from watertight primitives, plus the catalogue the scene composer draws from.

The generator works with no external assets thanks to these. Each builder takes a seeded
``rng`` for colour (and, where stated, size, layout and material) variation and returns an
``AssetSpec`` in its local frame (z up, front facing -y, bottom at z = 0, centred in x/y)
at its zero (closed) configuration. Meshes are watertight and parts do not overlap there,
so part volume x density is the exact ground-truth mass. Positive joint values open:
doors swing out to -y, drawers slide to -y, sliding doors uncover their half, lids lift.
Handles and knobs are their own parts riding on (``attached_to``) what they move with.
Builders of containers return a ``FurnitureAsset`` that also lists its ``Cavity`` boxes.

Modules: ``parts`` (colours, cavities, seeded draws, shared handles / knobs / hinges /
shells), ``cabinets`` (cabinets, sideboard, shelf), ``tables``, ``appliances`` (oven,
microwave, fridge), ``small`` (mug, bottle, boxes) and ``catalogue`` (``CATEGORIES``).
"""

from __future__ import annotations

from .appliances import make_fridge, make_microwave, make_oven
from .cabinets import (GAUGES, CabinetDims, FrontRow, make_cabinet, make_drawer_cabinet,
                       make_front_cabinet, make_shelf, make_sliding_cabinet)
from .catalogue import CATEGORIES, PROCEDURAL_ASSETS, Category, can_hold, placement
from .parts import OPEN_HEADROOM, Cavity, FurnitureAsset, cavities, interiors
from .small import make_bottle, make_box, make_mug, make_random_mug, make_storage_box
from .tables import make_random_table, make_round_table, make_table

__all__ = [
    "CATEGORIES", "GAUGES", "OPEN_HEADROOM", "PROCEDURAL_ASSETS", "CabinetDims", "Category",
    "Cavity", "FrontRow", "FurnitureAsset", "can_hold", "cavities", "interiors", "make_bottle",
    "make_box", "make_cabinet", "make_drawer_cabinet", "make_fridge", "make_front_cabinet",
    "make_microwave", "make_mug", "make_oven", "make_random_mug", "make_random_table",
    "make_round_table", "make_shelf", "make_sliding_cabinet", "make_storage_box", "make_table",
    "placement",
]
