"""The paper's visual prompt as chat messages for a vision-language model.

One key frame of one object: the annotated image (part outlines, hinge candidates drawn
and numbered ``<part>.<vertex>`` by ``physgraph_core.pipeline.visual_prompt``), cropped to
the object with some context and sent as a base64 data URL, plus the geometry as text:
per part its centroid, outward normal, in-plane size, colour, every numbered vertex with
its pixel and 3D world position, and every polygon edge with its 3D direction (the
sliding candidates). The model answers one JSON object (``vlm_answer.view_schema``).

All numbers are rounded (millimetres, 1e-3) so that the same view always makes the same
prompt, byte for byte: the prompt is the cache key.
"""

from __future__ import annotations

import base64
import json
from typing import Any

import cv2
import numpy as np

from physgraph_core.pipeline.visual_prompt import annotate
from physgraph_core.types import ReasoningView, RelationQuery

SYSTEM = (
    "You are the physical-reasoning module of a robot's 3D scene-graph builder. You look at "
    "one key frame of one object, split into numbered parts, and name the object, each "
    "part, how each part moves and what it is made of. Answer with one JSON object only, no "
    "prose, following the schema you are given."
)

SYSTEM_RELATION = (
    "You are the spatial-reasoning module of a robot's 3D scene-graph builder. You name how "
    "two neighbouring objects are related. Answer with one JSON object only, no prose."
)

VIEW_INSTRUCTIONS = """\
The image shows one object ({label_hint}) in a key frame. Each part's outline is drawn in
its own colour; its hinge candidates are the polygon vertices, drawn as dots labelled
"<part>.<vertex>" (e.g. "1.3" is vertex 3 of part 1). The 3D data below is in the world
frame, metres; "up" is the world up direction; normals point out of the part, towards the
camera.

For every part give:
- "part": its index; "label": what it is (e.g. body, door, drawer, handle, knob, top, leg,
  shelf, lid, seat, panel);
- "motion": "revolute" (rotates about a hinge: doors, lids, knobs), "prismatic" (slides:
  drawers, sliding doors) or "fixed";
- "hinge": for a revolute part hinged on an edge, {{"start": i, "end": j}}: two vertex
  indices of THIS part on the hinge edge, ordered by the right-hand rule: with the right
  thumb pointing from start to end, the fingers curl the way the part opens (away from the
  body, towards its outward normal), i.e. (end - start) x (centroid - start) . normal > 0.
  Use null for a knob turning about its own centre, and for every non-revolute part;
- "slide_edge": for a part that slides within its own plane (a sliding door), the index
  of the polygon edge whose direction it slides along; null for a drawer (it slides along
  its normal) and for every non-prismatic part;
- "materials": 1 to 5 candidates {{"name", "probability"}} from: {materials};
  probabilities in [0, 1], summing to at most 1.
Also give "object_label": the object's category (one or two words).
Answer every part listed below exactly once.
"""

RELATION_INSTRUCTIONS = """\
Two neighbouring objects of an indoor scene, with their axis-aligned boxes in the world
frame (metres; "up" is the world up direction). Name the relation that reads
"<source> RELATION <target>", one of: {relations}. Give your confidence in [0, 1].
Answer {{"relation": ..., "confidence": ...}} only.
"""


def _r(x: Any, digits: int = 3) -> Any:
    """Round numbers (NaN -> None) so the prompt is stable and short."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 0:
        v = float(arr)
        return round(v, digits) if np.isfinite(v) else None
    return [_r(v, digits) for v in arr]


def prompt_image(view: ReasoningView, max_side: int, margin: float) -> tuple[np.ndarray, float, tuple[int, int]]:
    """The annotated key frame cropped to the object (+ ``margin`` of its box on each side)
    and shrunk so its longer side is at most ``max_side``; returns (rgb, scale, (x0, y0))
    so that a frame pixel p is at ``(p - (x0, y0)) * scale`` in the image."""
    img = view.annotated_image
    if img is None:
        img = annotate(view.frame, view.parts)
    H, W = img.shape[:2]
    x0, y0, x1, y1 = 0, 0, W, H
    ys, xs = np.nonzero(view.object_mask)
    if margin >= 0 and len(xs):
        bw, bh = xs.max() + 1 - xs.min(), ys.max() + 1 - ys.min()
        pad_x, pad_y = int(round(margin * bw)), int(round(margin * bh))
        x0, x1 = max(int(xs.min()) - pad_x, 0), min(int(xs.max()) + 1 + pad_x, W)
        y0, y1 = max(int(ys.min()) - pad_y, 0), min(int(ys.max()) + 1 + pad_y, H)
    crop = img[y0:y1, x0:x1]
    scale = 1.0
    longest = max(crop.shape[:2])
    if max_side > 0 and longest > max_side:
        scale = max_side / longest
        size = (max(1, int(round(crop.shape[1] * scale))), max(1, int(round(crop.shape[0] * scale))))
        crop = cv2.resize(crop, size, interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(crop), scale, (x0, y0)


def encode_image(rgb: np.ndarray, fmt: str, jpeg_quality: int = 90) -> str:
    """A ``data:`` URL of the image, encoded by OpenCV (PNG: lossless, labels stay sharp)."""
    bgr = cv2.cvtColor(rgb.astype(np.uint8), cv2.COLOR_RGB2BGR)
    if fmt == "jpeg":
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
        mime = "image/jpeg"
    else:
        ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 6])
        mime = "image/png"
    if not ok:
        raise ValueError(f"OpenCV could not encode the prompt image as {fmt}")
    return f"data:{mime};base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def view_geometry(view: ReasoningView, scale: float, offset: tuple[int, int]) -> dict[str, Any]:
    """The 3D (and image) data of the view as a JSON-able dict."""
    off = np.asarray(offset, dtype=np.float64)
    parts = []
    for p in view.parts:
        v2 = (np.asarray(p.vertices_2d, dtype=np.float64) - off) * scale
        parts.append({
            "part": p.index,
            "centroid": _r(p.centroid),
            "normal": _r(p.normal),
            "size_m": {"width": _r(p.extent_2d[0]), "height": _r(p.extent_2d[1])},
            "mean_rgb": _r(p.mean_color, 2),
            "area_px": int(p.area_px),
            "vertices": [{"vertex": j, "pixel": _r(v2[j], 1), "xyz": _r(p.vertices_3d[j])}
                         for j in range(len(p.vertices_2d))],
            "edges": [{"edge": j, "from": j, "to": (j + 1) % len(p.edge_directions),
                       "direction": _r(p.edge_directions[j])}
                      for j in range(len(p.edge_directions))],
        })
    box = view.object_aabb
    return {
        "detector_label": view.detector_label,
        "up": _r(view.up),
        "camera_position": _r(view.frame.pose[:3, 3]),
        "object_box": {"min": _r(box.min), "max": _r(box.max)},
        "parts": parts,
    }


def view_messages(view: ReasoningView, materials: list[str], *, max_side: int, margin: float,
                  image_format: str) -> list[dict[str, Any]]:
    """System + user messages (image and text) for one key frame."""
    image, scale, offset = prompt_image(view, max_side, margin)
    label = view.detector_label.strip()
    text = VIEW_INSTRUCTIONS.format(
        label_hint=f"the detector says {json.dumps(label)}" if label else "unnamed",
        materials=", ".join(materials))
    geometry = json.dumps(view_geometry(view, scale, offset), separators=(",", ":"))
    return [
        {"role": "system", "content": SYSTEM},
        {"role": "user", "content": [
            {"type": "text", "text": text + "\nGeometry (JSON):\n" + geometry},
            {"type": "image_url", "image_url": {"url": encode_image(image, image_format),
                                                "detail": "high"}},
        ]},
    ]


def relation_messages(query: RelationQuery, relations: list[str]) -> list[dict[str, Any]]:
    def obj(o: Any) -> dict[str, Any]:
        return {"id": o.id, "label": o.label, "box_min": _r(o.aabb.min), "box_max": _r(o.aabb.max),
                "center": _r(o.aabb.center), "size": _r(o.aabb.extent)}

    data = {"up": _r(query.up), "source": obj(query.source), "target": obj(query.target)}
    text = RELATION_INSTRUCTIONS.format(relations=", ".join(json.dumps(r) for r in relations))
    return [
        {"role": "system", "content": SYSTEM_RELATION},
        {"role": "user", "content": text + "\nObjects (JSON):\n"
         + json.dumps(data, separators=(",", ":"))},
    ]
