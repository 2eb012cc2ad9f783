"""The rule reasoner's knobs and its knowledge base (category priors, cited materials)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from typing import Any

from physgraph_core.interfaces import PluginConfig


@dataclass
class RulesReasonerConfig(PluginConfig):
    level_cos: float = 0.8  # |normal . up| above this: a level patch (top, shelf)
    handle_thickness: float = 0.05  # m: patches thinner than this are handles
    handle_max_length: float = 0.4  # m
    handle_max_size: float = 0.1  # m: smaller patches are handles whatever their shape
    side_offset: float = 0.2  # handle offset (fraction of width) that marks a door
    contact: float = 0.05  # m: gap under which two boxes touch
    drawer_height_share: float = 0.4  # a drawer front is lower than this share of its object
    max_front_share: float = 0.75  # a front covers less than this of its object face
    full_cover: float = 0.85  # a patch spanning this share of its face both ways is a side
    knob_max_size: float = 0.09  # m: on a category with knobs, smaller round patches are knobs
    knob_max_elongation: float = 2.0  # longest / shortest side of a knob patch
    cap_max_size: float = 0.07  # m: a patch this small at a capped object's top is its cap
    top_band: float = 0.15  # share of the object's height counted as its top
    drawer_max_plane_share: float = 0.85  # an open drawer's floor comes with its walls
    worktop_band: float = 0.25  # the largest level patch in this top share is the top
    guess_confidence: float = 0.5  # vote of a door hinged on its nearer edge for want of a cue
    leaf_max_depth: float = 0.2  # m: a door leaf's points (panel, bins, handle) lie this deep
    whole_view_share: float = 0.9  # a patch this much of the object's mask is all it shows
    drawer_turn_cos: float = 0.5  # a short patch turned further from the fronts is a wall


def load_knowledge_base() -> dict[str, Any]:
    text = resources.files(__package__).joinpath("knowledge_base.json").read_text("utf-8")
    return json.loads(text)
