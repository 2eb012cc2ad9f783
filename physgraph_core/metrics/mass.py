"""Mass metrics as NeRF2Physics ``evaluation.py``: ADE, ALDE, APE, MnRE.

Over the matched object pairs. The point estimate of a prediction is its ``mass_kg``;
a prediction that states only a range (``mass_kg`` not > 0, as NeRF2Physics predicts a
range and averages it) is scored at the range's mean. A range is a plausible span, often
skewed (a 20 % chance of steel among wooden candidates), and its arithmetic mean is not
the estimate a method states. With point estimate ``p`` and truth ``g`` (kg):
ADE = mean |p - g|; ALDE = mean |ln p - ln g|; APE = mean |p - g| / g;
MnRE = mean min(p / g, g / p). Logs and ratios need positive masses: a pair whose truth
is not > 0 has no ground truth and is left out; a pair whose prediction is not > 0 is
left out too and counted in ``n_invalid_pred`` (so a run cannot hide it).

``parts``: over the matched part pairs (``parts.match_parts``) whose GT part has a mass
(ground truth of generated scenes does), the share of predicted part masses within 2x of
the truth (``within_2x``: min(p / g, g / p) >= 0.5) and their ALDE; a matched part with
no predicted mass counts as outside (``n_missing_pred``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..types import ObjectNode
from .parts import PartMatch


def point_estimate(obj: ObjectNode) -> float:
    """The predicted mass; for a range-only prediction, the range's mean (kg)."""
    if obj.mass_kg <= 0 and obj.mass_range_kg is not None:
        return float(np.mean(obj.mass_range_kg))
    return float(obj.mass_kg)


def mass_errors(pred_kg: list[float], gt_kg: list[float]) -> dict[str, Any]:
    """ADE, ALDE, APE, MnRE over (prediction, truth) pairs with both masses > 0."""
    p = np.asarray(pred_kg, dtype=np.float64)
    g = np.asarray(gt_kg, dtype=np.float64)
    has_gt = g > 0
    ok = has_gt & (p > 0)
    p, g = p[ok], g[ok]
    out: dict[str, Any] = {"n_evaluated": int(ok.sum()),
                           "n_invalid_pred": int((has_gt & ~ok).sum())}
    if len(p) == 0:
        return {"ade": None, "alde": None, "ape": None, "mnre": None, **out}
    return {
        "ade": float(np.mean(np.abs(p - g))),
        "alde": float(np.mean(np.abs(np.log(p) - np.log(g)))),
        "ape": float(np.mean(np.abs(p - g) / g)),
        "mnre": float(np.mean(np.minimum(p / g, g / p))),
        **out,
    }


def part_mass_metrics(pairs: list[tuple[ObjectNode, ObjectNode]],
                      part_pairs: dict[str, list[PartMatch]]) -> dict[str, Any]:
    """``within_2x`` and ALDE of the matched parts' masses (module docstring)."""
    ratios: list[float] = []
    missing = 0
    for pred, gt in pairs:
        pred_parts = {p.id: p for p in pred.parts}
        gt_parts = {g.id: g for g in gt.parts}
        for m in part_pairs.get(gt.id, []):
            g_kg = gt_parts[m.gt].mass_kg
            if g_kg is None or g_kg <= 0:
                continue
            p_kg = pred_parts[m.pred].mass_kg
            if p_kg is None or p_kg <= 0:
                missing += 1
                continue
            ratios.append(float(p_kg) / float(g_kg))
    r = np.asarray(ratios, dtype=np.float64)
    n = len(r) + missing
    within = int(np.sum(np.minimum(r, 1.0 / r) >= 0.5)) if len(r) else 0
    return {"n_evaluated": n, "n_missing_pred": missing, "n_within_2x": within,
            "within_2x": within / n if n else None,
            "alde": float(np.mean(np.abs(np.log(r)))) if len(r) else None}


def mass_metrics(pairs: list[tuple[ObjectNode, ObjectNode]],
                 part_pairs: dict[str, list[PartMatch]] | None = None) -> dict[str, Any]:
    """The ``mass`` section over matched (prediction, ground truth) object pairs, with the
    ``parts`` subsection when the part matches are given."""
    out = mass_errors([point_estimate(p) for p, _ in pairs], [g.mass_kg for _, g in pairs])
    if part_pairs is not None:
        out["parts"] = part_mass_metrics(pairs, part_pairs)
    return out
