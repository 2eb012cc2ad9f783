"""Offline rule reasoner: a knowledge base of category priors plus geometric tests.

Objects: the detector's label when the knowledge base knows it, else the category whose
typical dimensions (and mask fill: a table's legs leave holes) fit best. Parts, on
articulated categories: level patches are tops, thin patches are handles, upright
rectangular panels are fronts; a front whose handle sits near one side edge is a door
hinged on the other edge, a wide front with a centred handle is a drawer. Materials are
the category's candidates with cited constants.

By concern: ``rules_config`` (the knobs and the knowledge base), ``rules_labels`` (part
labels), ``rules_fronts`` (fronts and hinges), ``rules_lids`` (tops and lids); this
module is the reasoner that puts them together, and its relations.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from physgraph_core.interfaces import Reasoner
from physgraph_core.types import Material, PartAnswer, ReasoningView, RelationQuery, ViewAnswer

from .rules_config import RulesReasonerConfig, load_knowledge_base
from .rules_fronts import (FrontContext, door_answer, edge_along, front_answer, front_normal,
                           object_height, shared_facing, sliding_pairs)
from .rules_labels import part_labels
from .rules_lids import lid_hinge

UNINFORMATIVE_LABELS = frozenset({"", "object", "thing", "unknown"})


class RulesReasoner(Reasoner):
    def __init__(self, cfg: RulesReasonerConfig) -> None:
        self.cfg = cfg
        self.kb = load_knowledge_base()
        self.materials = {
            name: Material(name, m["youngs_modulus_pa"], m["poisson_ratio"], m["density_kg_m3"],
                           m["source"])
            for name, m in self.kb["materials"].items()
        }

    # -- objects ---------------------------------------------------------------------------
    def categorize(self, view: ReasoningView) -> tuple[str, str]:
        """(object label, knowledge-base category for the priors).

        A detector's own label (an oracle's or an open-vocabulary detector's) is kept as
        the object's name; its priors come from the category it is, an alias of
        (``aliases`` in the knowledge base: "drawer_cabinet" -> cabinet), or else the
        category nearest in size and shape. Uninformative labels ("object") are replaced
        by that category."""
        label = view.detector_label.strip().lower()
        if label in self.kb["categories"]:
            return label, label
        prior = self.kb.get("aliases", {}).get(label) or self._nearest_category(view)
        return (prior if label in UNINFORMATIVE_LABELS else label), prior

    def shell_prior(self, label: str, view: ReasoningView) -> tuple[float | None, bool]:
        """Wall thickness (None: solid) and closedness of ``label``'s category (its alias;
        else the category nearest in size), for the shell mass of any reasoner's answer."""
        key = label.strip().lower()
        key = key if key in self.kb["categories"] else \
            self.kb.get("aliases", {}).get(key) or self._nearest_category(view)
        cat = self.kb["categories"].get(key, {})
        wall = cat.get("wall_m")
        return (float(wall) if wall is not None else None), bool(cat.get("closed", False))

    def _nearest_category(self, view: ReasoningView) -> str:
        """The category whose typical dimensions and mask fill are closest."""
        ext = view.object_aabb.extent
        up = np.abs(view.up) / np.linalg.norm(view.up)
        height = float(ext @ up)
        horiz = sorted(_horizontal(ext, up), reverse=True)
        ys, xs = np.nonzero(view.object_mask)
        box_area = max((xs.max() - xs.min() + 1) * (ys.max() - ys.min() + 1), 1)
        fill = float(view.object_mask.sum() / box_area)
        dims = np.log(np.maximum([horiz[0], horiz[1], height], 0.01))
        best, best_cost = "object", np.inf
        for name, cat in self.kb["categories"].items():
            if cat.get("named_only"):
                continue
            proto = np.log(np.asarray(cat["dims"]))
            cost = float(np.abs(dims - proto).sum()) + 2.0 * abs(fill - cat["fill"])
            if cost < best_cost:
                best, best_cost = name, cost
        return best

    # -- parts -----------------------------------------------------------------------------
    def reason(self, view: ReasoningView) -> ViewAnswer:
        name, category = self.categorize(view)
        cat = self.kb["categories"].get(category, {})
        labels = part_labels(self.cfg, view, cat)
        answers = []
        handles = [p for p in view.parts if labels[p.index] == "handle"]
        knobs = [p for p in view.parts if labels[p.index] == "knob"]
        structure = [p for p in view.parts if labels[p.index] not in ("handle", "knob")]
        limits = cat.get("limits", {})
        up = view.up / np.linalg.norm(view.up)
        facing = front_normal(view, up)
        tall = self.cfg.drawer_height_share * object_height(view)
        sliding = sliding_pairs([p for p in view.parts if labels[p.index] == "front"
                                  and p.extent_2d[1] >= tall],
                                 up)  # drawers are short; sliding doors are not
        fronts_face = shared_facing([p for p in view.parts if labels[p.index] == "front"
                                      and p.extent_2d[1] < tall])
        fronts = FrontContext(view, handles, knobs, structure, cat.get("front_prior", "drawer"),
                              bool(cat.get("door_needs_cue")), fronts_face)
        for part in view.parts:
            label = labels[part.index]
            answer = PartAnswer(part.index, label, "fixed")
            if label == "front":
                kind = cat.get("fronts", "auto")
                if part.index in sliding and kind == "auto" and cat.get("sliding", True):
                    kind = "slide"
                answer = front_answer(self.cfg, fronts, part, kind)
            elif label == "knob":
                answer = PartAnswer(part.index, "knob", "revolute")
            elif label == "cap":
                answer = PartAnswer(part.index, "cap", "revolute", spin_axis="up")
            elif label == "lid":
                answer = door_answer(part.index, lid_hinge(view, part, handles), "lid")
            elif label == "open_drawer":  # seen from above: slides along the front's normal
                answer = PartAnswer(part.index, "drawer", "prismatic",
                                    slide_edge=edge_along(part, facing))
            if answer.motion == "revolute" and answer.label in limits:  # angles (rad)
                answer.limits = (float(limits[answer.label][0]), float(limits[answer.label][1]))
            answer.materials = self._materials(cat, answer.label)
            answers.append(answer)
        wall, closed = self.shell_prior(category, view)
        return ViewAnswer(name, answers, {"reasoner": "rules", "prior_category": category},
                          wall_thickness_m=wall, closed_shell=closed)

    def _materials(self, cat: dict[str, Any], label: str) -> list[tuple[Material, float]]:
        table = cat.get("materials", {})
        probs = table.get(label) or table.get("body") or self.kb["default_materials"]
        return [(self.materials[m], float(p)) for m, p in sorted(probs.items(), key=lambda kv: -kv[1])]

    # -- relations -------------------------------------------------------------------------
    def relate(self, query: RelationQuery) -> tuple[str, float]:
        a, b = query.source.aabb, query.target.aabb
        up = query.up / np.linalg.norm(query.up)
        k = int(np.argmax(np.abs(up)))
        sign = np.sign(up[k])
        a_lo, a_hi = (a.min[k], a.max[k]) if sign > 0 else (-a.max[k], -a.min[k])
        b_lo, b_hi = (b.min[k], b.max[k]) if sign > 0 else (-b.max[k], -b.min[k])
        other = [i for i in range(3) if i != k]
        overlap = all(a.min[i] < b.max[i] and b.min[i] < a.max[i] for i in other)
        if overlap and abs(a_lo - b_hi) < self.cfg.contact:
            return "on", 0.9
        if overlap and abs(b_lo - a_hi) < self.cfg.contact:
            return "under", 0.85  # the same contact read as "on" from the other side wins
        inside = np.all(a.min >= b.min - self.cfg.contact) and np.all(a.max <= b.max + self.cfg.contact)
        if inside:
            return "in", 0.7
        gap = np.maximum(np.maximum(a.min - b.max, b.min - a.max), 0.0)
        if float(np.linalg.norm(gap)) < self.cfg.contact:
            return "attached to", 0.5
        return "next to", 0.6


def _horizontal(ext: np.ndarray, up: np.ndarray) -> list[float]:
    k = int(np.argmax(up))
    return [float(ext[i]) for i in range(3) if i != k]


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="reasoner",
        name="rules",
        factory=RulesReasoner,
        config=RulesReasonerConfig,
        description="Knowledge-base priors and geometric tests; cited material constants (offline)",
    )
