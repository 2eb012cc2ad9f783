"""``reasoner=learned_rules``: the rules reasoner, told by PerceptionNet what it is unsure of.

Why: given perfect masks of unseen assets, the rules still guess an object's category
from its size (a fridge becomes a ``table``, so its door a fixed ``leg``) and a front's
motion from where its handle is (hinged and sliding fronts swapped). The model sees the
category, each part's class and, as in OPD, its motion class. What it cannot give is 3D
geometry, and the knowledge base's materials are cited constants no network should
re-learn. So this reasoner is the rules reasoner with three of its decisions taken by
the model wherever the model is confident (pooled probability, class 0 left out, at or
above a threshold; the thresholds are tuned on ``dev``, never on ``heldout``):

* category: the model's knowledge-base category replaces the size-and-shape guess (a
  detector's label that the knowledge base knows, an oracle's or an open-vocabulary
  detector's, is kept unless ``override_detector_label``);
* part class: the rules' part labels are replaced before their motion logic runs (door ->
  a front, drawer -> a drawer sliding out along the object's facing, lid, handle, knob,
  button, body); a front the rules then do not make what the model says (a door the
  rules call a drawer) takes the model's likeliest motion compatible with its class;
* motion class: the rules' geometric cues turn it into a joint: ``hinge_left/right/
  top/bottom`` -> the polygon edge of the part on that side of its image region (the
  rules' hinge search, right-hand rule opening towards the camera), ``turn_normal`` ->
  about the part's normal through its centre, ``slide_normal`` -> along its normal
  (drawers), ``slide_plane`` -> along its in-plane horizontal (else vertical) edge.

Everything else (relations, wall thickness, materials per label, joint limits per
category) is the rules'. With the model unsure everywhere, the answer is the rules' own.
The model's outputs are pooled over the object and part masks of the view, whichever part
segmenter made them, from the runtime's cached pass over the key frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.geometry import in_plane_axes
from physgraph_core.types import PartAnswer, PartView, ReasoningView, ViewAnswer

from ..reasoners.rules import UNINFORMATIVE_LABELS, RulesReasoner, RulesReasonerConfig
from ..reasoners.rules_fronts import door_answer, edge_along, front_normal, hinge
from .runtime import FrameOutputs, best_class, get_runtime, resolve_model_path

__all__ = ["LearnedRulesConfig", "LearnedRulesReasoner", "PartEvidence", "ViewEvidence",
           "motion_answer", "register"]

# image direction of each hinge class (x right, y down: the camera's own axes)
HINGE_DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "hinge_left": (-1.0, 0.0, 0.0), "hinge_right": (1.0, 0.0, 0.0),
    "hinge_top": (0.0, -1.0, 0.0), "hinge_bottom": (0.0, 1.0, 0.0)}
HINGES = tuple(HINGE_DIRECTIONS)
# the motions a part class admits (labels.py's motion rule, read backwards)
CLASS_MOTIONS: dict[str, tuple[str, ...]] = {
    "body": ("fixed",), "handle": ("fixed",), "door": (*HINGES, "slide_plane"),
    "drawer": ("slide_normal",), "lid": (*HINGES, "slide_normal", "turn_normal"),
    "knob": ("turn_normal", "fixed"), "button": ("slide_normal", "fixed")}
# the rules' part labels by what they do
FIXED_LABELS = frozenset({"body", "top", "leg", "handle"})
# which rules labels fit a motion; a label that does not fit is renamed after the motion
LABEL_MOTIONS: dict[str, frozenset[str]] = {
    "door": frozenset({*HINGES, "slide_plane"}), "drawer": frozenset({"slide_normal"}),
    "lid": frozenset({*HINGES, "slide_normal", "turn_normal"}),
    "knob": frozenset({"turn_normal"}), "cap": frozenset({"turn_normal", "slide_normal"}),
    "button": frozenset({"slide_normal"})}
# the model's part class -> the label the rules' motion logic starts from
RULES_LABEL = {"door": "front", "drawer": "front", "lid": "lid", "handle": "handle",
               "knob": "knob", "button": "button"}


@dataclass
class LearnedRulesConfig(RulesReasonerConfig):
    name: str = "learned_rules"
    model: str = ""  # PerceptionNet ONNX export; "" = plugins/learned/models/perception.onnx
    threads: int = 0  # onnxruntime intra-op threads; 0 = its default (first backend sets it)

    def model_files(self) -> dict[str, str]:
        return {"model": str(resolve_model_path(self.model))}
    category_threshold: float = 0.5  # the model's category is used at/above this probability
    part_threshold: float = 0.5  # ... a part's class
    motion_threshold: float = 0.6  # ... a part's motion class (a wrong axis costs 90 deg)
    override_detector_label: bool = False  # a confident category replaces a known label too


@dataclass
class PartEvidence:
    """The model's pooled classes over one part mask (probabilities without class 0)."""

    part_class: str
    part_p: float
    motion_class: str
    motion_p: float
    motion_probs: np.ndarray  # (M,) in MOTION_CLASSES order


@dataclass
class ViewEvidence:
    """The model's pooled classes over one view's object and part masks."""

    category: str
    category_p: float
    parts: dict[int, PartEvidence] = field(default_factory=dict)
    category_from: str = "rules"  # who named the prior category: model, detector, rules


def motion_answer(view: ReasoningView, part: PartView, motion: str, label: str,
                  level_cos: float = RulesReasonerConfig.level_cos) -> PartAnswer | None:
    """The answer a motion class means for ``part``, from the rules' geometric cues; None
    where the geometry cannot say (no in-plane edge to slide along). A part sliding along
    its normal whose visible plane is level (an open drawer seen from above: its floor,
    not its front; ``|normal . up| > level_cos``, the rules' test) slides along the
    object's facing instead, as the rules' open drawer."""
    i = part.index
    if motion == "fixed":
        return PartAnswer(i, label, "fixed")
    if motion in HINGE_DIRECTIONS:
        toward = view.frame.pose[:3, :3] @ np.asarray(HINGE_DIRECTIONS[motion])
        toward = toward - float(toward @ part.normal) * part.normal
        if float(np.linalg.norm(toward)) < 1e-3:  # seen edge-on: no side to pick
            return door_answer(i, None, label)
        return door_answer(i, hinge(part, toward, part.normal), label)
    if motion == "turn_normal":  # a cap turns about the up axis (the rules' cue)
        return PartAnswer(i, label, "revolute", spin_axis="up" if label == "cap" else "normal")
    if motion == "slide_normal":
        up = view.up / np.linalg.norm(view.up)
        if abs(float(part.normal @ up)) > level_cos and label != "button":
            edge = edge_along(part, front_normal(view, up))
            if edge is not None:
                return PartAnswer(i, label, "prismatic", slide_edge=edge)
        return PartAnswer(i, label, "prismatic")  # no slide edge: along the normal
    if motion == "slide_plane":
        h_axis, v_axis = in_plane_axes(part.normal, view.up / np.linalg.norm(view.up),
                                       view.frame.pose)
        edge = edge_along(part, h_axis)
        edge = edge_along(part, v_axis) if edge is None else edge
        return None if edge is None else PartAnswer(i, label, "prismatic", slide_edge=edge)
    return None


def _fits(part_class: str, answer: PartAnswer) -> bool:
    """Whether the rules' answer moves the way a part of ``part_class`` can."""
    if part_class in ("body", "handle"):
        return answer.motion == "fixed"
    if part_class == "door":
        return answer.label == "door" and (answer.motion == "revolute" or (
            answer.motion == "prismatic" and answer.slide_edge is not None))
    if part_class == "drawer":
        return answer.motion == "prismatic"
    if part_class == "lid":
        return answer.motion != "fixed"
    if part_class == "knob":
        return answer.motion == "revolute" and answer.hinge is None
    return True  # button, other: the rules' answer stands


class LearnedRulesReasoner(RulesReasoner):
    """The rules reasoner with category, part class and motion from the model where sure."""

    def __init__(self, cfg: LearnedRulesConfig) -> None:
        for key in ("category_threshold", "part_threshold", "motion_threshold"):
            v = float(getattr(cfg, key))
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"reasoner.{key} must be in [0, 1], got {v}")
        super().__init__(cfg)
        self.cfg: LearnedRulesConfig = cfg
        self.runtime = get_runtime(cfg.model, threads=cfg.threads, key="reasoner.model")
        from .labels import CATEGORY_CLASSES, MOTION_CLASSES, PART_CLASSES

        self.part_classes, self.motion_classes = PART_CLASSES, MOTION_CLASSES
        self.category_classes = CATEGORY_CLASSES
        self._evidence: ViewEvidence | None = None

    # -- what the model says ---------------------------------------------------------------
    def evidence(self, view: ReasoningView, outputs: FrameOutputs | None = None
                 ) -> ViewEvidence:
        """The model's category over the object mask and classes over each part mask."""
        out = self.runtime.outputs(view.frame) if outputs is None else outputs
        k, p = best_class(out.pool("category", view.object_mask))
        ev = ViewEvidence(self.category_classes[k] if k else "background", p)
        for pv in view.parts:
            kp, pp = best_class(out.pool("part", pv.mask))
            mp = out.pool("motion", pv.mask)
            km, pm = best_class(mp)
            ev.parts[pv.index] = PartEvidence(self.part_classes[kp], pp,
                                              self.motion_classes[km], pm, mp)
        return ev

    def _sure_class(self, index: int) -> str | None:
        pe = self._evidence.parts.get(index) if self._evidence is not None else None
        if pe is None or pe.part_p < self.cfg.part_threshold:
            return None
        return pe.part_class if pe.part_class in CLASS_MOTIONS else None

    def _sure_motion(self, index: int) -> str | None:
        pe = self._evidence.parts.get(index) if self._evidence is not None else None
        if pe is None or pe.motion_p < self.cfg.motion_threshold or pe.motion_class == "ignore":
            return None
        return pe.motion_class

    # -- the rules' hooks, overridden ------------------------------------------------------
    def categorize(self, view: ReasoningView) -> tuple[str, str]:
        ev = self._evidence
        label = view.detector_label.strip().lower()
        known = label in self.kb["categories"] or label in self.kb.get("aliases", {})
        sure = ev is not None and ev.category_p >= self.cfg.category_threshold \
            and ev.category in self.kb["categories"]
        if sure and ev is not None and (not known or self.cfg.override_detector_label):
            ev.category_from = "model"
            keep_name = label not in UNINFORMATIVE_LABELS and not known
            return (label if keep_name else ev.category), ev.category
        if ev is not None:
            ev.category_from = "detector" if known else "rules"
        return super().categorize(view)

    def _part_labels(self, view: ReasoningView, cat: dict[str, Any]) -> dict[int, str]:
        labels = super()._part_labels(view, cat)
        for p in view.parts:
            cls = self._sure_class(p.index)
            if cls == "body":
                labels[p.index] = labels[p.index] if labels[p.index] in FIXED_LABELS - {"handle"} \
                    else "body"
            elif cls in RULES_LABEL:
                labels[p.index] = RULES_LABEL[cls]
        return labels

    # -- the answer ------------------------------------------------------------------------
    def reason(self, view: ReasoningView) -> ViewAnswer:
        self._evidence = ev = self.evidence(view)
        try:
            answer = super().reason(view)
            cat = self.kb["categories"].get(str(answer.provenance.get("prior_category")), {})
            by_index = {pv.index: pv for pv in view.parts}
            decided = {"class": 0, "motion": 0}
            for j, a in enumerate(answer.parts):
                pv = by_index.get(a.part_index)
                if pv is not None:
                    answer.parts[j] = self._revise(view, pv, a, cat, decided)
        finally:
            self._evidence = None
        answer.provenance.update({
            "reasoner": "learned_rules", "model_category": ev.category,
            "model_category_p": round(ev.category_p, 4), "category_from": ev.category_from,
            "parts_by_model_class": decided["class"], "parts_by_model_motion": decided["motion"],
        })
        return answer

    def _revise(self, view: ReasoningView, pv: PartView, a: PartAnswer, cat: dict[str, Any],
                decided: dict[str, int]) -> PartAnswer:
        """The rules' answer for one part, with the model's confident class and motion."""
        pe = self._evidence.parts.get(pv.index) if self._evidence is not None else None
        if pe is None:
            return a
        cls, motion = self._sure_class(pv.index), self._sure_motion(pv.index)
        new: PartAnswer | None = None
        if motion is not None:
            label = self._label_for(cls, a.label, motion, pv, view)
            new = motion_answer(view, pv, motion, label, self.cfg.level_cos)
            if new is not None:
                new.confidence = float(pe.motion_p)
                decided["motion"] += 1
        if new is None and cls is not None:
            decided["class"] += 1
            if _fits(cls, a):
                same = a.label == cls or cls == "button" or (
                    cls == "body" and a.label in FIXED_LABELS - {"handle"})
                new = a if same else self._relabel(a, cls)
            else:  # the rules' cues disagree with the class: its likeliest motion
                probs = pe.motion_probs
                ranked = sorted(CLASS_MOTIONS[cls],
                                key=lambda m: -float(probs[self.motion_classes.index(m)]))
                new = next((n for n in (motion_answer(view, pv, m, cls, self.cfg.level_cos)
                                        for m in ranked)
                            if n is not None), PartAnswer(pv.index, cls, "fixed"))
                new.confidence = min(a.confidence, self.cfg.guess_confidence)
        if new is None:
            return a
        if new is not a:
            new.limits = None
            if new.motion == "revolute" and new.label in (cat.get("limits") or {}):
                lo, hi = cat["limits"][new.label]
                new.limits = (float(lo), float(hi))
            new.materials = self._materials(cat, new.label)
        return new

    def _relabel(self, a: PartAnswer, label: str) -> PartAnswer:
        """The rules' motion under the model's label (a "front" the rules made a door)."""
        return PartAnswer(a.part_index, label, a.motion, hinge=a.hinge, slide_edge=a.slide_edge,
                          spin_axis=a.spin_axis, limits=a.limits, confidence=a.confidence)

    def _label_for(self, cls: str | None, rules_label: str, motion: str, pv: PartView,
                   view: ReasoningView) -> str:
        """The part's label under a confident motion: the model's class where it is sure,
        else the rules' label where it fits the motion, else a label after the motion."""
        if cls is not None:
            return cls
        moving = motion != "fixed"
        if not moving:
            return "body" if rules_label in LABEL_MOTIONS else rules_label
        if rules_label in LABEL_MOTIONS and motion in LABEL_MOTIONS[rules_label]:
            return rules_label
        if motion in ("hinge_top", "hinge_bottom"):
            up = view.up / np.linalg.norm(view.up)
            return "lid" if abs(float(pv.normal @ up)) > self.cfg.level_cos else "door"
        return {"slide_normal": "drawer", "turn_normal": "knob"}.get(motion, "door")


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="reasoner",
        name="learned_rules",
        factory=LearnedRulesReasoner,
        config=LearnedRulesConfig,
        requires=("onnxruntime",),
        description="Rules reasoner taking PerceptionNet's category, part class and motion "
                    "class where confident; rules' geometry turns motion into joints, KB "
                    "materials",
    )
