"""The part colours every exporter shares (viewer, PLY, GLB), so a part looks the same in
each: Okabe-Ito plus a few, readable on white and distinguishable for most colour vision."""

from __future__ import annotations

PALETTE = ("#E69F00", "#56B4E9", "#009E73", "#D55E00", "#0072B2", "#CC79A7", "#F0E442",
           "#8C564B", "#7F7F7F", "#17BECF", "#BCBD22", "#9467BD")


def rgba8(k: int) -> tuple[int, int, int, int]:
    """The ``k``-th palette colour as 8-bit RGBA (it repeats after ``len(PALETTE)``)."""
    h = PALETTE[k % len(PALETTE)].lstrip("#")
    return int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16), 255
