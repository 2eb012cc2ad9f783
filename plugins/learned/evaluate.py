"""Quick per-head pixel metrics of an exported PerceptionNet on generated scenes.

Why: choosing a model (steps, learning rate, working size) needs a number that is cheap
right after training and that measures the file that ships, so the exported ONNX graph
is run in onnxruntime here, never the torch module: a broken export cannot score well.
The figures are read on the net's stride-4 cells with the training targets' own
definition (``train.build_targets``), so they mean what the losses optimise:

* ``foreground_iou``: IoU of ``foreground > 0`` with the object cells;
* ``part_accuracy``, ``motion_accuracy``, ``category_accuracy``: argmax over the real
  classes (index 0, background / ignore, is never a target) on the cells whose target is
  labelled (not 0), pooled over every evaluated frame; ``*_balanced``: the mean of the
  per-class recalls over the classes present (a body-only guess scores low there).

These are pixel figures for choosing a model on ``dev``; the scene-graph figures
(objects R3, joints) come from ``physgraph run`` / ``physgraph bench`` with the backends.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["HEADS", "evaluate_onnx", "frame_indices", "instance_iou_2d"]

HEADS = ("part", "motion", "category")


def frame_indices(n: int, per_scene: int | None = None, stride: int = 1) -> list[int]:
    """Every ``stride``-th of ``n`` frames, then ``per_scene`` of them evenly spaced."""
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    idx = list(range(0, n, stride))
    if per_scene is not None and 0 < per_scene < len(idx):
        picks = np.linspace(0, len(idx) - 1, per_scene).round().astype(int)
        idx = [idx[k] for k in dict.fromkeys(picks.tolist())]
    return idx


def instance_iou_2d(masks: Sequence[np.ndarray], instance: np.ndarray,
                    min_pixels: int = 1) -> float | None:
    """Class-agnostic instance IoU of one frame: each ground-truth instance (ids > 0 of
    ``instance`` with at least ``min_pixels`` pixels) takes its best IoU with any of
    ``masks`` (bool, the frame's size), and those are averaged; None without instances.

    This is the per-frame form of the benchmark's instance IoU (which is measured on the
    fused 3D map): what a detector alone gets right, before association can repair it."""
    inst = np.asarray(instance)
    ids, counts = np.unique(inst[inst > 0], return_counts=True)
    ids = ids[counts >= min_pixels]
    if len(ids) == 0:
        return None
    if not masks:
        return 0.0
    stack = np.stack([np.asarray(m, bool).ravel() for m in masks])  # (M, N)
    flat = inst.ravel()
    area_pred = stack.sum(1)
    best = []
    for i in ids:
        gt = flat == i
        inter = stack[:, gt].sum(1)
        union = area_pred + int(gt.sum()) - inter
        best.append(float(np.max(inter / np.maximum(union, 1))))
    return float(np.mean(best))


class _Counts:
    """Pooled intersections, unions and confusion counts over frames."""

    def __init__(self, n_classes: dict[str, int]) -> None:
        self.inter = 0
        self.union = 0
        self.confusion = {h: np.zeros((n, n), dtype=np.int64) for h, n in n_classes.items()}
        self.frames = 0

    def add(self, out: dict[str, np.ndarray], target: dict[str, np.ndarray]) -> None:
        fg_pred = out["foreground"][0, 0] > 0
        fg_true = target["fg"][0] > 0.5
        self.inter += int((fg_pred & fg_true).sum())
        self.union += int((fg_pred | fg_true).sum())
        for head, conf in self.confusion.items():
            want = target[head]
            keep = want > 0
            if not keep.any():
                continue
            logits = out[head][0]
            pred = np.argmax(logits[1:], axis=0) + 1  # class 0 is never a target
            np.add.at(conf, (want[keep], pred[keep]), 1)
        self.frames += 1

    def summary(self) -> dict[str, Any]:
        res: dict[str, Any] = {
            "n_frames": self.frames,
            "foreground_iou": self.inter / self.union if self.union else None,
        }
        for head, conf in self.confusion.items():
            total = int(conf.sum())
            rows = conf.sum(axis=1)
            present = rows > 0
            res[f"{head}_accuracy"] = float(np.trace(conf) / total) if total else None
            res[f"{head}_balanced"] = (float(np.mean(np.diag(conf)[present] / rows[present]))
                                       if present.any() else None)
            res[f"{head}_labelled"] = total
        return res


def evaluate_onnx(model: str | Path, scene_dirs: Sequence[str | Path], size: tuple[int, int],
                  *, frames_per_scene: int | None = 8, threads: int = 2,
                  session: Any = None) -> dict[str, Any]:
    """The pixel metrics (module docstring) of the ONNX model on ``scene_dirs``.

    Each scene's frames (``frames_per_scene`` evenly spaced, None: all) are resized to the
    model's fixed input ``size`` = (w, h). Returns the pooled figures, ``n_scenes`` and
    ``per_scene`` (the same figures per scene folder name).
    """
    from .export import load_session
    from .labels import CATEGORY_CLASSES, MOTION_CLASSES, PART_CLASSES, SceneTargets
    from .model import OUTPUTS
    from .train import build_targets

    sess = session if session is not None else load_session(model, threads=threads)
    n_classes = {"part": len(PART_CLASSES), "motion": len(MOTION_CLASSES),
                 "category": len(CATEGORY_CLASSES)}
    w, h = int(size[0]), int(size[1])
    names = [o for o in OUTPUTS if o != "features"]
    pooled = _Counts(n_classes)
    per_scene: dict[str, Any] = {}
    for d in scene_dirs:
        st = SceneTargets(Path(d))
        scene = _Counts(n_classes)
        for i in frame_indices(len(st), frames_per_scene):
            t = st.frame(i, size=(w, h))
            rgb = (t.rgb.astype(np.float32) / 255.0).transpose(2, 0, 1)[None]
            depth = t.depth.astype(np.float32)[None, None]
            got = sess.run(names, {"rgb": np.ascontiguousarray(rgb),
                                   "depth": np.ascontiguousarray(depth)})
            out = dict(zip(names, got))
            target = {k: v.numpy() for k, v in build_targets(
                t.instance, t.boundary, t.part_class, t.motion, t.category).items()}
            scene.add(out, target)
            pooled.add(out, target)
        per_scene[Path(d).name] = scene.summary()
    return {**pooled.summary(), "n_scenes": len(per_scene), "size": [w, h],
            "per_scene": per_scene}
