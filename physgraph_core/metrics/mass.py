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
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..types import ObjectNode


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


def mass_metrics(pairs: list[tuple[ObjectNode, ObjectNode]]) -> dict[str, Any]:
    """The ``mass`` section over matched (prediction, ground truth) object pairs."""
    return mass_errors([point_estimate(p) for p, _ in pairs], [g.mass_kg for _, g in pairs])
