"""The rule reasoner's part labels: each part's label from its size, shape, orientation
and place on the object (top, handle, knob, cap, lid, front, open drawer, leg, body)."""

from __future__ import annotations

from typing import Any

import numpy as np

from physgraph_core.types import ReasoningView

from .rules_config import RulesReasonerConfig
from .rules_fronts import edge_along, front_normal, handle_shaped, in_front_of, is_front, is_panel
from .rules_lids import below_top, level_height, lid_candidate


def part_labels(cfg: RulesReasonerConfig, view: ReasoningView, cat: dict[str, Any]) -> dict[int, str]:
    """Each part's label from its size, shape, orientation and place on the object;
    the category says which movable parts to look for (``knobs``, ``top``)."""
    c = cfg
    articulated = bool(cat.get("articulated"))
    up = view.up / np.linalg.norm(view.up)
    facing = front_normal(view, up)  # drawers slide along it
    labels: dict[int, str] = {}
    biggest = max(view.parts, key=lambda p: p.area_px).index if view.parts else -1
    top_part = cat.get("top")  # "lid" or "cap": the movable part on top
    lo, hi = float(view.object_aabb.min @ up), float(view.object_aabb.max @ up)
    lo, hi = min(lo, hi), max(lo, hi)  # up may point along a negative axis
    lid_index = lid_candidate(view, up, hi - c.top_band * max(hi - lo, 1e-6)) \
        if top_part == "lid" else None
    # the largest level patch high on the object is its top, not an open drawer's
    # floor, even below a higher backsplash or sink
    high = [p for p in view.parts if abs(p.normal @ up) > c.level_cos
            and level_height(p, up) > hi - c.worktop_band * max(hi - lo, 1e-6)]
    top_patch = max(high, key=lambda p: p.area_px) if high else None
    worktop = top_patch.index if top_patch is not None else None
    shaped = [p for p in view.parts if handle_shaped(cfg, p)]
    for p in view.parts:
        w, h = p.extent_2d
        level = abs(p.normal @ up) > c.level_cos
        height = float(p.centroid @ up)
        at_top = height > hi - c.top_band * max(hi - lo, 1e-6)
        if top_part == "cap" and at_top and max(w, h) < c.cap_max_size \
                and p.index != biggest:
            labels[p.index] = "cap"
        elif top_part == "lid" and p.index == lid_index:
            labels[p.index] = "lid"
        elif cat.get("leaf") and p.index == biggest and not level:
            labels[p.index] = "front"  # a door leaf is the object itself
        elif cat.get("knobs") and p.index != biggest and max(w, h) < c.knob_max_size \
                and max(w, h) < c.knob_max_elongation * max(min(w, h), 1e-6) and not level:
            labels[p.index] = "knob"
        elif handle_shaped(cfg, p) and p.index != biggest:
            labels[p.index] = "handle"
        elif level and cat.get("drawers") and p.index != worktop \
                and (below_top(p, up, hi) or in_front_of(p, top_patch, facing)) \
                and p.plane_share < c.drawer_max_plane_share \
                and edge_along(p, facing) is not None:
            labels[p.index] = "open_drawer"  # an open drawer: below the top or out
            #                                  in front of it
        elif level:
            labels[p.index] = "top"
        elif articulated and cat.get("fronts") != "none" and is_panel(p) \
                and is_front(cfg, p, view, cat, shaped):
            labels[p.index] = "front"
        else:
            labels[p.index] = "body"
    if not articulated:
        # a plain object: its biggest patch is the body, upright rods are legs
        for p in view.parts:
            if labels[p.index] == "body" and p.index != biggest and p.extent_2d[1] > 2.5 * p.extent_2d[0]:
                labels[p.index] = "leg"
    return labels
