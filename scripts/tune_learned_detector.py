"""Choose the learned detector's decoding settings on ``dev`` frames, cheaply.

Why: the bench maps, reasons and exports every scene (minutes per row); the instance
decoding settings (foreground threshold, vote window, blur, minimum size) change only the
per-frame masks. This runs the model once per frame and scores every setting in a grid on
the frame's own ground truth: the mean per-frame class-agnostic instance IoU
(``evaluate.instance_iou_2d``, GT instances of at least 200 pixels) and detections per GT
instance. Run it on ``dev`` only: the chosen values become the config defaults, and
``heldout`` is never looked at for them.

    python scripts/tune_learned_detector.py DATA/dev --model M.onnx --every 15 \\
        --grid fg_threshold=0.4,0.5,0.6 nms_size=3,5,7 sigma=0,1,2 --geometric
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np

from physgraph_core.registry import load_registry
from physgraph_plugins.learned.evaluate import instance_iou_2d


def _grid(items: list[str]) -> list[dict[str, Any]]:
    from omegaconf import OmegaConf

    axes = []
    for item in items:
        key, _, values = item.partition("=")
        axes.append([(key, OmegaConf.from_dotlist([f"v={v}"])["v"])
                     for v in values.split(",")])
    return [dict(c) for c in itertools.product(*axes)] if axes else [{}]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("suite", type=Path, help="a dev suite folder (its dev_mj_* scenes are used)")
    ap.add_argument("--model", default="", help="model.onnx (default: the shipped one)")
    ap.add_argument("--prefix", default="dev_mj_", help="scene folder names to use")
    ap.add_argument("--every", type=int, default=15, help="every N-th frame of each scene")
    ap.add_argument("--grid", nargs="*", default=[], metavar="KEY=V1,V2")
    ap.add_argument("--geometric", action="store_true", help="also score detector=geometric")
    ap.add_argument("--out", type=Path, default=None, help="write the table as JSON here")
    args = ap.parse_args()
    reg = load_registry()
    configs = _grid(args.grid)
    dets = [reg.create("detector", {"name": "learned", "model": args.model, **c}, "detector")
            for c in configs]
    names = [json.dumps(c, sort_keys=True) for c in configs]
    if args.geometric:
        dets.append(reg.create("detector", {"name": "geometric"}, "detector"))
        names.append("geometric")
    ious: dict[str, list[float]] = {n: [] for n in names}
    ratio: dict[str, list[float]] = {n: [] for n in names}
    scenes = sorted(d for d in args.suite.iterdir() if d.name.startswith(args.prefix))
    if not scenes:
        raise SystemExit(f"no {args.prefix}* scene folders in {args.suite}")
    for scene in scenes:
        src = reg.create("dataset", {"name": "scene", "path": str(scene)})
        src.load_gt_ids = True
        for i in range(0, len(src), args.every):
            frame = src.frame(i)
            gt = frame.gt_instances
            if gt is None:
                raise SystemExit(f"{scene}: no ground-truth instance ids")
            ids, counts = np.unique(gt[gt > 0], return_counts=True)
            n_gt = int((counts >= 200).sum())
            for name, det in zip(names, dets):
                masks = [d.mask for d in det.detect(frame)]
                iou = instance_iou_2d(masks, gt, min_pixels=200)
                if iou is not None:
                    ious[name].append(iou)
                    ratio[name].append(len(masks) / max(n_gt, 1))
        print(f"{scene.name}: {len(ious[names[0]])} frames so far", flush=True)
    rows = sorted(((float(np.mean(ious[n])), float(np.mean(ratio[n])), n) for n in names
                   if ious[n]), reverse=True)
    for iou, r, n in rows:
        print(f"{iou:.3f}  det/gt {r:.2f}  {n}")
    if args.out is not None:
        args.out.write_text(json.dumps([{"instance_iou": i, "detections_per_gt": r,
                                         "config": n} for i, r, n in rows], indent=1))


if __name__ == "__main__":
    main()
