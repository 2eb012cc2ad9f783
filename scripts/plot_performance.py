"""Plots for docs/performance.md from a ``physgraph bench`` result: stage times per detector,
cost per frame and memory against frames, cost per frame against objects mapped.

    .venv/bin/python scripts/plot_performance.py bench/results/bench.json docs/img
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

STAGES = ("load", "detect", "embed", "lift", "associate")


def stage_bars(bench: dict, out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6, 3.2))
    names = list(bench["detectors"])
    bottom = np.zeros(len(names))
    for stage in STAGES:
        values = np.array([bench["detectors"][d]["per_stage_ms"][stage] for d in names])
        ax.bar(names, values, bottom=bottom, label=stage)
        bottom += values
    ax.set_ylabel("ms per frame")
    ax.set_title("perception stages, frame-weighted over the suite")
    ax.legend(fontsize=8, ncol=5, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    return _save(fig, out / "performance_stages.png")


def growth_with_frames(bench: dict, out: Path) -> Path:
    fig, (ax_t, ax_m) = plt.subplots(1, 2, figsize=(10, 3.6))
    for det, d in bench["detectors"].items():
        rows = [r for r in d["scenes"] if "series" in r]
        for r in rows:
            s = r["series"]
            ax_t.plot(s["frame"], s["ms_per_frame"], lw=0.5, alpha=0.35, color="C0")
            ax_m.plot(s["frame"], s["rss_mb"], lw=0.5, alpha=0.35, color="C1")
        frames = min(len(r["series"]["frame"]) for r in rows)
        x = rows[0]["series"]["frame"][:frames]
        ax_t.plot(x, np.mean([r["series"]["ms_per_frame"][:frames] for r in rows], axis=0),
                  lw=2, color="C0", label=f"{det}: mean of {len(rows)} scenes")
        ax_m.plot(x, np.mean([r["series"]["rss_mb"][:frames] for r in rows], axis=0),
                  lw=2, color="C1", label=f"{det}: mean")
        break  # the first detector (the default's figures)
    ax_t.set(xlabel="frame", ylabel="ms per frame (10-frame mean)", title="cost per frame")
    ax_m.set(xlabel="frame", ylabel="resident memory (MB)", title="memory")
    ax_t.legend(fontsize=8)
    ax_m.legend(fontsize=8)
    return _save(fig, out / "performance_frames.png")


def growth_with_objects(bench: dict, out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6, 3.6))
    det, d = next(iter(bench["detectors"].items()))
    xs, ys = [], []
    for r in d["scenes"]:
        s = r.get("series")
        if s:
            xs += s["objects"][1:]
            ys += s["ms_per_frame"][1:]
    ax.scatter(xs, ys, s=4, alpha=0.3, label=f"{det}, full suite (10-frame windows)")
    scaling = bench.get("scaling")
    if scaling:
        for r in scaling["scenes"]:
            s = r.get("series")
            if s:
                ax.scatter(s["objects"][1:], s["ms_per_frame"][1:], s=6, alpha=0.5,
                           label=f"scaling: {r['scene']}")
    ax.set(xlabel="objects in the map", ylabel="ms per frame",
           title="cost per frame against map size")
    ax.legend(fontsize=7)
    return _save(fig, out / "performance_objects.png")


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str]) -> int:
    bench = json.loads(Path(argv[0]).read_text())
    out = Path(argv[1])
    for path in (stage_bars(bench, out), growth_with_frames(bench, out),
                 growth_with_objects(bench, out)):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
