"""The ``viewer`` exporter: one self-contained HTML page to look at a scene graph.

Layout: ``<out_dir>/viewer/index.html``, written atomically. The page needs no network:
plotly.js is inlined (``include_plotlyjs=True``), no MathJax, no fonts or tiles. It shows

* left, a 3D scene: each part's points (subsampled evenly to ``max_points_per_part``),
  coloured by material (one legend entry per material, click to hide), or by part or by
  object (buttons), with a slider per joint that moves its part through its range
  (``joint_positions``); objects whose parts
  carry no points show their Gaussian means instead; every object's AABB as a wireframe;
  joint axes as lines with a cone arrowhead (revolute: the hinge line through the origin,
  arrow in the right-hand-rule direction; prismatic: an arrow from the origin along the
  axis); hover gives the object, part, material {name, E, nu, rho, source}, mass and mass
  range, joint type, axis, origin and limits;
* right, the graph: object nodes placed by a seeded networkx spring layout, relation edges
  labelled with their relation, and each object's parts on a ring around it with their part
  edges;
* below, a plain HTML table of objects, parts, materials and masses.

Point data: ``point_sets.graph_points(graph)`` (part points, object Gaussian means). A
graph loaded from ``scene_graph.json`` carries no geometry; then ``<out_dir>/geometry.npz``
(the run's point file, see ``point_sets.py``) is used when it exists.

Every label, id and material text comes from detectors and reasoners (untrusted) and is
passed through ``html.escape`` before it reaches the page, in the plot as in the table.

Self-check hooks: a small script before plotly.js records ``error`` and
``unhandledrejection`` events and ``console.error`` calls; after ``Plotly.newPlot``
resolves, ``<body>`` gets ``data-viewer-status="ready"`` (or ``"error"``) and
``data-viewer-errors`` (the messages, JSON), so a headless browser's ``--dump-dom`` shows
whether the page rendered cleanly (``tests/test_viewer.py``).
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from physgraph_core import atomic
from physgraph_core.errors import ConfigError
from physgraph_core.interfaces import Exporter, PluginConfig
from physgraph_core.point_sets import PointSets, export_points, graph_points
from physgraph_core.types import Material, ObjectNode, PartNode, SceneGraph

from .colors import PALETTE
from .scene_source import scene_source

FOLDER = "viewer"
PAGE = "index.html"
DIV_ID = "physgraph-viewer"

_OBJECT_POINT_COLOR = "#9a9a9a"
_BOX_COLOR = "#b0b0b0"
_JOINT_COLORS = {"revolute": "#C00000", "prismatic": "#0040C0"}
_OBJECT_NODE_COLOR = "#333333"


@dataclass
class ViewerExporterConfig(PluginConfig):
    """``max_points_per_part`` bounds the file size (points per part or object cloud, evenly
    subsampled); ``point_size`` is the 3D marker size in pixels; ``title`` heads the page."""

    max_points_per_part: int = 400
    point_size: float = 2.5
    title: str = "PhysGraph scene graph"
    max_joint_sliders: int = 12  # a slider per joint (the first ones) moves its part
    slider_steps: int = 9  # positions from the lower to the upper limit
    camera_path: bool = True  # the camera trajectory, when the graph names its data
    camera_ticks: int = 40  # at most this many view-direction ticks along it


# --- text -------------------------------------------------------------------------------


def _e(value: object) -> str:
    """Untrusted text, escaped for HTML (plotly also renders a subset of HTML in text)."""
    return html.escape(str(value), quote=True)


def _num(x: float) -> str:
    return f"{float(x):.4g}"


def _vec(v: object) -> str:
    return "[" + ", ".join(_num(c) for c in np.asarray(v, float).reshape(-1)) + "]"


def _mass_text(obj: ObjectNode) -> str:
    text = f"mass: {_num(obj.mass_kg)} kg"
    if obj.mass_range_kg is not None:
        lo, hi = obj.mass_range_kg
        text += f" (range {_num(lo)} to {_num(hi)} kg)"
    return text


def _material_text(m: Material) -> str:
    text = (f"material: {_e(m.name)}<br>E = {_num(m.youngs_modulus_pa)} Pa, "
            f"nu = {_num(m.poisson_ratio)}, rho = {_num(m.density_kg_m3)} kg/m³")
    if m.source:
        text += f"<br>source: {_e(m.source)}"
    return text


def _joint_text(part: PartNode) -> str:
    j = part.joint
    if j is None:
        return "joint: fixed"
    unit = "rad" if j.type == "revolute" else "m"
    text = (f"joint: {_e(j.type)}<br>axis {_vec(j.axis)}, origin {_vec(j.origin)}"
            f"<br>limits [{_num(j.limits[0])}, {_num(j.limits[1])}] {unit}")
    if j.state is not None:
        text += f", state {_num(j.state)}"
    return text


def _object_text(obj: ObjectNode) -> str:
    return (f"<b>{_e(obj.label)}</b> (object {_e(obj.id)})<br>{_mass_text(obj)}"
            f"<br>{len(obj.parts)} part(s)")


def _part_text(obj: ObjectNode, part: PartNode) -> str:
    return (f"<b>{_e(part.label)}</b> (part {_e(part.id)}) of "
            f"<b>{_e(obj.label)}</b> (object {_e(obj.id)})<br>{_material_text(part.material)}"
            f"<br>{_joint_text(part)}<br>confidence {_num(part.confidence)}"
            f"<br>object {_mass_text(obj)}")


# --- geometry ---------------------------------------------------------------------------


def _subsample(points: np.ndarray, k: int) -> np.ndarray:
    """At most ``k`` points, evenly spaced in the array (deterministic)."""
    pts = np.asarray(points, np.float32).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if k <= 0:
        return pts[:0]
    if len(pts) > k:
        pts = pts[np.linspace(0, len(pts) - 1, k).round().astype(int)]
    return pts


def _box_edges(lo: np.ndarray, hi: np.ndarray) -> list[list[float] | None]:
    """The 12 edges of a box as point pairs separated by ``None`` (plotly line breaks)."""
    corners = [[(lo, hi)[(i >> b) & 1][b] for b in range(3)] for i in range(8)]
    out: list = []
    for i in range(8):
        for b in range(3):
            j = i | (1 << b)
            if j != i:
                out += [[float(c) for c in corners[i]], [float(c) for c in corners[j]], None]
    return out


def _axis_length(obj: ObjectNode, pts: np.ndarray | None) -> float:
    ext = np.asarray(obj.aabb.max, float) - np.asarray(obj.aabb.min, float)
    if pts is not None and len(pts) >= 2:
        ext = np.ptp(pts, axis=0)
    length = 0.6 * float(np.linalg.norm(ext))
    return float(np.clip(length if math.isfinite(length) else 0.2, 0.1, 1.0))


# --- figure -----------------------------------------------------------------------------


def _material_colors(graph: SceneGraph) -> dict[str, str]:
    colors: dict[str, str] = {}
    for obj in graph.objects:
        for part in obj.parts:
            name = part.material.name
            if name not in colors:
                colors[name] = PALETTE[len(colors) % len(PALETTE)]
    return colors


def _graph_layout(graph: SceneGraph) -> tuple[dict[str, np.ndarray], dict[tuple, np.ndarray],
                                              float]:
    """Object positions (seeded spring layout), part positions on a ring around each."""
    import networkx as nx

    g = nx.Graph()
    g.add_nodes_from(o.id for o in graph.objects)
    g.add_edges_from((e.source, e.target) for e in graph.edges)
    n = max(len(graph.objects), 1)
    if n == 1:
        pos = {graph.objects[0].id: np.zeros(2)} if graph.objects else {}
    else:
        raw = nx.spring_layout(g, seed=0, k=2.0 / math.sqrt(n), iterations=100)
        pos = {k: np.asarray(v, float) for k, v in raw.items()}
    if len(pos) > 1:
        pts = np.array(list(pos.values()))
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
        d[np.eye(len(pts), dtype=bool)] = np.inf
        ring = float(np.clip(0.3 * d.min(), 0.03, 0.25))
    else:
        ring = 0.25
    part_pos: dict[tuple, np.ndarray] = {}
    for obj in graph.objects:
        m = len(obj.parts)
        for i, part in enumerate(obj.parts):
            a = 2.0 * math.pi * i / max(m, 1) + math.pi / 2
            part_pos[(obj.id, part.id)] = pos[obj.id] + ring * np.array([math.cos(a),
                                                                           math.sin(a)])
    return pos, part_pos, ring


def _lines(segments: list[tuple[np.ndarray, np.ndarray]]) -> tuple[list, list]:
    xs: list = []
    ys: list = []
    for a, b in segments:
        xs += [float(a[0]), float(b[0]), None]
        ys += [float(a[1]), float(b[1]), None]
    return xs, ys


def build_figure(graph: SceneGraph, config: ViewerExporterConfig | None = None,
                 points: PointSets | None = None, camera_poses: np.ndarray | None = None):
    """The plotly figure: 3D scene (col 1) and object/part graph (col 2); with
    ``camera_poses`` (N, 4, 4) the camera path and where it looked."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    cfg = config or ViewerExporterConfig(name="viewer")
    points = graph_points(graph) if points is None else points
    k = int(cfg.max_points_per_part)
    colors = _material_colors(graph)
    fig = make_subplots(rows=1, cols=2, column_widths=[0.62, 0.38], horizontal_spacing=0.03,
                        specs=[[{"type": "scene"}, {"type": "xy"}]],
                        subplot_titles=("3D: parts (colour by the buttons), joint axes (move: sliders)",
                                        "graph: objects, relations, parts"))
    shown_legend: set[str] = set()

    def legend_once(group: str) -> bool:
        first = group not in shown_legend
        shown_legend.add(group)
        return first

    # 3D: boxes
    box_xyz: list = []
    box_text: list = []
    for obj in graph.objects:
        edges = _box_edges(np.asarray(obj.aabb.min, float), np.asarray(obj.aabb.max, float))
        box_xyz += edges
        box_text += [None if p is None else _object_text(obj) for p in edges]
    if box_xyz:
        fig.add_trace(go.Scatter3d(
            x=[None if p is None else p[0] for p in box_xyz],
            y=[None if p is None else p[1] for p in box_xyz],
            z=[None if p is None else p[2] for p in box_xyz],
            mode="lines", line=dict(color=_BOX_COLOR, width=2), name="object boxes",
            hovertext=box_text, hoverinfo="text", legendgroup="boxes"), row=1, col=1)

    # 3D: points (colour schemes and movable parts kept for the toggle and the sliders)
    schemes: dict[str, list] = {"material": [], "part": [], "object": []}
    names: dict[str, list] = {"material": [], "part": [], "object": []}
    point_traces: list[int] = []
    movable: list[tuple[int, ObjectNode, PartNode, np.ndarray]] = []
    n_parts = 0
    for o_index, obj in enumerate(graph.objects):
        has_part_points = False
        for part in obj.parts:
            pts = points.parts.get(part.id)
            if pts is None or not len(pts):
                continue
            pts = _subsample(pts, k)
            if not len(pts):
                continue
            has_part_points = True
            mat = part.material.name
            point_traces.append(len(fig.data))
            schemes["material"].append(colors[mat])
            schemes["part"].append(PALETTE[n_parts % len(PALETTE)])
            schemes["object"].append(PALETTE[o_index % len(PALETTE)])
            names["material"].append(_e(mat))
            names["part"].append(f"{_e(obj.label)}: {_e(part.label)}")
            names["object"].append(_e(obj.label))
            n_parts += 1
            if part.joint is not None:
                movable.append((len(fig.data), obj, part, pts))
            fig.add_trace(go.Scatter3d(
                x=pts[:, 0], y=pts[:, 1], z=pts[:, 2], mode="markers",
                marker=dict(size=cfg.point_size, color=colors[mat]),
                name=_e(mat), legendgroup=f"mat:{_e(mat)}", showlegend=legend_once(f"mat:{mat}"),
                hovertext=_part_text(obj, part), hoverinfo="text"), row=1, col=1)
        opts = points.objects.get(obj.id)
        if not has_part_points and opts is not None and len(opts):
            pts = _subsample(opts, k)
            fig.add_trace(go.Scatter3d(
                x=pts[:, 0], y=pts[:, 1], z=pts[:, 2], mode="markers",
                marker=dict(size=cfg.point_size, color=_OBJECT_POINT_COLOR),
                name="object points (no part points)", legendgroup="objpts",
                showlegend=legend_once("objpts"),
                hovertext=_object_text(obj), hoverinfo="text"), row=1, col=1)

    # 3D: joint axes
    for obj in graph.objects:
        for part in obj.parts:
            j = part.joint
            if j is None:
                continue
            axis = np.asarray(j.axis, float)
            norm = float(np.linalg.norm(axis))
            if not norm > 0 or not math.isfinite(norm):
                continue
            u = axis / norm
            origin = np.asarray(j.origin, float)
            length = _axis_length(obj, points.parts.get(part.id))
            if j.type == "revolute":
                start, tip = origin - 0.5 * length * u, origin + 0.5 * length * u
            else:
                start, tip = origin, origin + length * u
            color = _JOINT_COLORS.get(j.type, "#000000")
            text = _part_text(obj, part)
            fig.add_trace(go.Scatter3d(
                x=[start[0], tip[0]], y=[start[1], tip[1]], z=[start[2], tip[2]],
                mode="lines+markers", line=dict(color=color, width=6),
                marker=dict(size=[3, 0], color=color),
                name=f"{_e(j.type)} joint", legendgroup=f"joint:{j.type}",
                showlegend=legend_once(f"joint:{j.type}"),
                hovertext=text, hoverinfo="text"), row=1, col=1)
            cone = 0.15 * length
            fig.add_trace(go.Cone(
                x=[tip[0]], y=[tip[1]], z=[tip[2]],
                u=[u[0] * cone], v=[u[1] * cone], w=[u[2] * cone],
                sizemode="absolute", sizeref=cone, anchor="tip", showscale=False,
                colorscale=[[0, color], [1, color]], legendgroup=f"joint:{j.type}",
                showlegend=False, hovertext=text, hoverinfo="text"), row=1, col=1)

    # 2D: graph
    pos, part_pos, ring = _graph_layout(graph)
    by_id = {o.id: o for o in graph.objects}
    part_links = []
    part_edge_segs = []
    part_edge_mid: list[tuple[np.ndarray, str]] = []
    for obj in graph.objects:
        for part in obj.parts:
            part_links.append((pos[obj.id], part_pos[(obj.id, part.id)]))
        for pe in obj.part_edges:
            a, b = part_pos.get((obj.id, pe.source)), part_pos.get((obj.id, pe.target))
            if a is None or b is None:
                continue
            part_edge_segs.append((a, b))
            part_edge_mid.append(((a + b) / 2, _e(pe.description)))
    if part_links:
        xs, ys = _lines(part_links)
        fig.add_trace(go.Scatter(x=xs, y=ys, mode="lines", hoverinfo="skip",
                                 line=dict(color="#cccccc", width=1, dash="dot"),
                                 name="has part", showlegend=False), row=1, col=2)
    if part_edge_segs:
        xs, ys = _lines(part_edge_segs)
        fig.add_trace(go.Scatter(x=xs, y=ys, mode="lines", hoverinfo="skip",
                                 line=dict(color="#999999", width=1),
                                 name="part edges", showlegend=False), row=1, col=2)
        fig.add_trace(go.Scatter(
            x=[float(m[0]) for m, _ in part_edge_mid], y=[float(m[1]) for m, _ in part_edge_mid],
            mode="markers", marker=dict(size=6, color="rgba(0,0,0,0)"),
            hovertext=[t for _, t in part_edge_mid], hoverinfo="text",
            name="part edge", showlegend=False), row=1, col=2)
    rel_segs = []
    rel_mid_x, rel_mid_y, rel_text, rel_hover = [], [], [], []
    for edge in graph.edges:
        if edge.source not in pos or edge.target not in pos:
            continue
        a, b = pos[edge.source], pos[edge.target]
        rel_segs.append((a, b))
        mid = (a + b) / 2
        rel_mid_x.append(float(mid[0]))
        rel_mid_y.append(float(mid[1]))
        rel_text.append(_e(edge.relation))
        rel_hover.append(f"{_e(by_id[edge.source].label)} <b>{_e(edge.relation)}</b> "
                         f"{_e(by_id[edge.target].label)}<br>confidence "
                         f"{_num(edge.confidence)}")
    if rel_segs:
        xs, ys = _lines(rel_segs)
        fig.add_trace(go.Scatter(x=xs, y=ys, mode="lines", hoverinfo="skip",
                                 line=dict(color="#555555", width=2),
                                 name="relations", showlegend=False), row=1, col=2)
        fig.add_trace(go.Scatter(x=rel_mid_x, y=rel_mid_y, mode="text", text=rel_text,
                                 textfont=dict(color="#8B0000", size=11),
                                 hovertext=rel_hover, hoverinfo="text",
                                 name="relation", showlegend=False), row=1, col=2)
    if part_pos:
        items = [(obj, part) for obj in graph.objects for part in obj.parts]
        fig.add_trace(go.Scatter(
            x=[float(part_pos[(o.id, p.id)][0]) for o, p in items],
            y=[float(part_pos[(o.id, p.id)][1]) for o, p in items],
            mode="markers+text", text=[_e(p.label) for _, p in items],
            textposition="bottom center", textfont=dict(size=9),
            marker=dict(size=10, color=[colors[p.material.name] for _, p in items],
                        symbol=["diamond" if p.joint is not None else "circle"
                                for _, p in items],
                        line=dict(color="#333333", width=1)),
            hovertext=[_part_text(o, p) for o, p in items], hoverinfo="text",
            name="parts", showlegend=False), row=1, col=2)
    if pos:
        objs = [o for o in graph.objects if o.id in pos]
        fig.add_trace(go.Scatter(
            x=[float(pos[o.id][0]) for o in objs], y=[float(pos[o.id][1]) for o in objs],
            mode="markers+text", text=[f"<b>{_e(o.label)}</b>" for o in objs],
            textposition="top center",
            marker=dict(size=18, color=_OBJECT_NODE_COLOR, symbol="square"),
            hovertext=[_object_text(o) for o in objs], hoverinfo="text",
            name="objects", showlegend=False), row=1, col=2)

    if camera_poses is not None and len(camera_poses):
        _add_camera_path(fig, np.asarray(camera_poses, float), cfg, go)
    _add_colour_toggle(fig, point_traces, schemes, names)
    n_sliders = _add_joint_sliders(fig, movable, cfg)

    fig.update_xaxes(visible=False, row=1, col=2)
    fig.update_yaxes(visible=False, scaleanchor="x", scaleratio=1, row=1, col=2)
    fig.update_scenes(aspectmode="data", xaxis_title="x (m)", yaxis_title="y (m)",
                      zaxis_title="z (m)", camera=dict(eye=dict(x=1.1, y=-1.9, z=1.1)))
    fig.update_layout(title=dict(text=_e(cfg.title)), template="plotly_white",
                      margin=dict(l=10, r=10, t=90, b=10 + SLIDER_PX * n_sliders),
                      hovermode="closest",
                      legend=dict(x=0.0, y=1.0, bgcolor="rgba(255,255,255,0.7)",
                                  itemsizing="constant"))
    return fig


SLIDER_PX = 70  # layout height of one joint slider
_CAMERA_COLOR = "#2a9d8f"
CAMERA_TICK_M = 0.15  # length of a view-direction tick


def _add_camera_path(fig, poses: np.ndarray, cfg: ViewerExporterConfig, go) -> None:
    """The camera centres as a line, and at up to ``camera_ticks`` of them a tick along
    the view direction (the pose's z axis, OpenCV camera axes)."""
    centres = poses[:, :3, 3]
    fig.add_trace(go.Scatter3d(
        x=centres[:, 0].tolist(), y=centres[:, 1].tolist(), z=centres[:, 2].tolist(),
        mode="lines",
        line=dict(color=_CAMERA_COLOR, width=3), name=f"camera path ({len(poses)} frames)",
        hovertext=[f"frame {i}" for i in range(len(poses))], hoverinfo="text",
        legendgroup="camera"), row=1, col=1)
    step = max(1, int(np.ceil(len(poses) / max(int(cfg.camera_ticks), 1))))
    xs, ys, zs = [], [], []
    for pose in poses[::step]:
        a, b = pose[:3, 3], pose[:3, 3] + CAMERA_TICK_M * pose[:3, 2]
        xs += [a[0], b[0], None]
        ys += [a[1], b[1], None]
        zs += [a[2], b[2], None]
    fig.add_trace(go.Scatter3d(x=xs, y=ys, z=zs, mode="lines",
                               line=dict(color=_CAMERA_COLOR, width=2), name="view directions",
                               hoverinfo="skip", legendgroup="camera", showlegend=False),
                  row=1, col=1)


def _add_colour_toggle(fig, traces: list[int], schemes: dict[str, list],
                       names: dict[str, list]) -> None:
    """Buttons that recolour the part points by material, part or object (``restyle`` of
    the point traces' colours, legend names and which of them show in the legend)."""
    if not traces:
        return
    buttons = []
    for mode in ("material", "part", "object"):
        seen: set[str] = set()
        legend = []
        for name in names[mode]:
            legend.append(name not in seen)
            seen.add(name)
        buttons.append(dict(label=f"colour by {mode}", method="restyle",
                            args=[{"marker.color": schemes[mode], "name": names[mode],
                                   "showlegend": legend}, traces]))
    fig.update_layout(updatemenus=[dict(type="buttons", direction="right", x=0.3, y=1.13,
                                        xanchor="left", yanchor="top", showactive=True,
                                        buttons=buttons)])


def rotate_about(points: np.ndarray, origin: np.ndarray, axis: np.ndarray,
                 angle: float) -> np.ndarray:
    """``points`` turned by ``angle`` (rad, right-hand rule) about the line through
    ``origin`` along unit ``axis`` (Rodrigues)."""
    from scipy.spatial.transform import Rotation

    return (points - origin) @ Rotation.from_rotvec(axis * angle).as_matrix().T + origin


def joint_positions(part: PartNode, pts: np.ndarray, steps: int
                    ) -> list[tuple[float, np.ndarray]]:
    """(joint value, the part's points there) from the lower to the upper limit; the
    points were observed at the joint's ``state`` (else at its lower limit)."""
    j = part.joint
    assert j is not None
    axis = np.asarray(j.axis, float)
    axis = axis / np.linalg.norm(axis)
    origin = np.asarray(j.origin, float)
    lo, hi = (float(v) for v in j.limits)
    ref = float(j.state) if j.state is not None and math.isfinite(float(j.state)) else lo
    out = []
    for value in np.linspace(lo, hi, max(2, steps)):
        if j.type == "revolute":
            moved = rotate_about(pts, origin, axis, value - ref)
        else:
            moved = pts + axis * (value - ref)
        out.append((float(value), moved))
    return out


def _add_joint_sliders(fig, movable: list[tuple[int, ObjectNode, PartNode, np.ndarray]],
                       cfg: ViewerExporterConfig) -> int:
    """One slider per joint (up to ``max_joint_sliders``) that moves its part's points
    about (revolute) or along (prismatic) the joint axis; returns how many."""
    sliders = []
    for trace, obj, part, pts in movable[:max(0, int(cfg.max_joint_sliders))]:
        assert part.joint is not None
        unit = "rad" if part.joint.type == "revolute" else "m"
        steps = [dict(label=f"{value:.2f} {unit}", method="restyle",
                      args=[{"x": [moved[:, 0]], "y": [moved[:, 1]], "z": [moved[:, 2]]},
                            [trace]])
                 for value, moved in joint_positions(part, pts, cfg.slider_steps)]
        sliders.append(dict(active=0, steps=steps, x=0.0, len=0.6, xanchor="left",
                            y=-0.02, yanchor="top",
                            pad=dict(t=10 + SLIDER_PX * len(sliders)),
                            currentvalue=dict(prefix=f"{_e(obj.label)} {_e(part.label)} "
                                                     f"({_e(part.joint.type)}): ")))
    if sliders:
        fig.update_layout(sliders=sliders)
    return len(sliders)


# --- page -------------------------------------------------------------------------------

_HOOK = """<script>
(function () {
  var errs = [];
  window.__physgraphViewerErrors = errs;
  function record(msg) {
    errs.push(String(msg));
    if (document.body) {
      document.body.setAttribute("data-viewer-errors", JSON.stringify(errs));
      document.body.setAttribute("data-viewer-status", "error");
    }
  }
  window.addEventListener("error", function (ev) {
    record("error: " + (ev.message || (ev.target && ev.target.tagName) || "unknown"));
  }, true);
  window.addEventListener("unhandledrejection", function (ev) {
    record("unhandledrejection: " + (ev.reason && ev.reason.message || ev.reason));
  });
  var origError = console.error;
  console.error = function () {
    record("console.error: " + Array.prototype.join.call(arguments, " "));
    return origError.apply(console, arguments);
  };
})();
</script>"""

_POST = """
var errs = window.__physgraphViewerErrors || [];
var gl = null;
try {
  var c = document.createElement("canvas");
  gl = c.getContext("webgl2") || c.getContext("webgl");
} catch (e) {}
document.body.setAttribute("data-viewer-webgl", gl ? "yes" : "no");
document.body.setAttribute("data-viewer-errors", JSON.stringify(errs));
document.body.setAttribute("data-viewer-status", errs.length ? "error" : "ready");
if (window.location.hash === "#selftest") {
  // apply every colour button and every slider step as a click would, in order
  var gd = document.getElementById("physgraph-viewer");
  var calls = [];
  (gd.layout.updatemenus || []).forEach(function (m) {
    m.buttons.forEach(function (b) { calls.push(b.args); });
  });
  (gd.layout.sliders || []).forEach(function (s) {
    s.steps.forEach(function (st) { calls.push(st.args); });
  });
  calls.reduce(function (p, args) {
    return p.then(function () { return Plotly.restyle(gd, args[0], args[1]); });
  }, Promise.resolve()).then(function () {
    var e = window.__physgraphViewerErrors || [];
    document.body.setAttribute("data-viewer-selftest",
                               (e.length ? "error:" : "ok:") + calls.length);
  }, function (err) {
    document.body.setAttribute("data-viewer-selftest", "error:" + err);
  });
}
"""

_STYLE = """<style>
body { font-family: sans-serif; margin: 0; }
#physgraph-viewer-wrap { height: 78vh; min-height: 480px; }
table.physgraph { border-collapse: collapse; margin: 12px; font-size: 13px; }
table.physgraph th, table.physgraph td {
  border: 1px solid #ccc; padding: 2px 6px; text-align: left;
}
table.physgraph th { background: #f2f2f2; }
</style>"""


def _table(graph: SceneGraph) -> str:
    rows = ["<tr><th>object</th><th>id</th><th>mass (kg)</th><th>mass range (kg)</th>"
            "<th>part</th><th>part mass (kg)</th><th>joint</th><th>material</th>"
            "<th>E (Pa)</th><th>nu</th><th>rho (kg/m³)</th></tr>"]
    for obj in graph.objects:
        rng = ("" if obj.mass_range_kg is None
               else f"{_num(obj.mass_range_kg[0])} to {_num(obj.mass_range_kg[1])}")
        parts = obj.parts or [None]
        for i, part in enumerate(parts):
            head = (f"<td>{_e(obj.label)}</td><td>{_e(obj.id)}</td>"
                    f"<td>{_num(obj.mass_kg)}</td><td>{rng}</td>" if i == 0
                    else "<td></td><td></td><td></td><td></td>")
            if part is None:
                rows.append(f"<tr>{head}<td colspan=7>(no parts)</td></tr>")
                continue
            m = part.material
            joint = "fixed" if part.joint is None else _e(part.joint.type)
            mass = "" if part.mass_kg is None else _num(part.mass_kg)
            rows.append(f"<tr>{head}<td>{_e(part.label)} ({_e(part.id)})</td><td>{mass}</td>"
                        f"<td>{joint}</td>"
                        f"<td>{_e(m.name)}</td><td>{_num(m.youngs_modulus_pa)}</td>"
                        f"<td>{_num(m.poisson_ratio)}</td><td>{_num(m.density_kg_m3)}</td></tr>")
    rel = "".join(f"<li>{_e(e.source)} {_e(e.relation)} {_e(e.target)}</li>"
                  for e in graph.edges)
    return (f'<table class="physgraph">{"".join(rows)}</table>'
            + (f'<ul class="physgraph-relations">{rel}</ul>' if rel else ""))


def render_html(graph: SceneGraph, config: ViewerExporterConfig | None = None,
                points: PointSets | None = None, camera_poses: np.ndarray | None = None) -> str:
    """The whole page as a string (plotly.js inlined; no network needed to view it)."""
    import plotly.io as pio

    cfg = config or ViewerExporterConfig(name="viewer")
    fig = build_figure(graph, cfg, points, camera_poses)
    div = pio.to_html(fig, include_plotlyjs=True, include_mathjax=False, full_html=False,
                      div_id=DIV_ID, post_script=_POST, default_height="100%",
                      config={"displaylogo": False, "responsive": True,
                              "showSendToCloud": False})
    title = _e(cfg.title)
    n_obj, n_parts = len(graph.objects), sum(len(o.parts) for o in graph.objects)
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{title}</title>\n{_STYLE}\n{_HOOK}\n</head>\n"
            f"<body data-viewer-status=\"loading\">\n"
            f"<div id=\"physgraph-viewer-wrap\">{div}</div>\n"
            f"<p style=\"margin:12px\">{n_obj} object(s), {n_parts} part(s), "
            f"{len(graph.edges)} relation(s).</p>\n{_table(graph)}\n</body>\n</html>\n")


class ViewerExporter(Exporter):
    """Writes ``<out_dir>/viewer/index.html``."""

    def __init__(self, config: ViewerExporterConfig | None = None) -> None:
        self.config = config or ViewerExporterConfig(name="viewer")
        if int(self.config.max_points_per_part) < 0:
            raise ConfigError("exporter.viewer.max_points_per_part must be >= 0, got "
                              f"{self.config.max_points_per_part!r}")
        if not float(self.config.point_size) > 0:
            raise ConfigError("exporter.viewer.point_size must be > 0, got "
                              f"{self.config.point_size!r}")

    def export(self, graph: SceneGraph, out_dir: Path) -> list[Path]:
        out_dir = Path(out_dir)
        source = scene_source(graph, "viewer camera path") if self.config.camera_path else None
        poses = source.camera_poses() if source is not None else None
        page = render_html(graph, self.config, export_points(graph, out_dir), poses)
        return [atomic.write_text(out_dir / FOLDER / PAGE, page)]


def register(registry) -> None:
    registry.register(
        kind="exporter",
        name="viewer",
        factory=ViewerExporter,
        config=ViewerExporterConfig,
        description="viewer/index.html: offline 3D view (plotly) of parts, materials, "
                    "joint axes, masses, and the object/part graph",
    )


__all__ = ["ViewerExporter", "ViewerExporterConfig", "build_figure", "register",
           "render_html"]
