"""Tests of the ``viewer`` exporter: an offline HTML page of the scene graph.

Static checks read the file: it exists, loads no script from the network, escapes a
hostile label, names every object and mass. The browser checks load it in headless
Chromium (Debian package ``chromium``; skipped with a reason when no binary is found):

* ``--dump-dom``: the page's own hook (a script before plotly.js that records ``error`` /
  ``unhandledrejection`` events and ``console.error`` calls, then, once ``Plotly.newPlot``
  resolves, sets ``<body data-viewer-status="ready" data-viewer-errors="[]">``) must report
  ready with no errors, and Chromium's stderr log (``--enable-logging=stderr``) must hold
  no ``Uncaught`` page error;
* ``--screenshot``: the 3D scene area of the PNG is not one colour and shows the
  material colour of the parts (so WebGL drew the points, not only the page frame).
"""

from __future__ import annotations

import html
import importlib
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from physgraph_core.point_sets import graph_points, save_points
from physgraph_core.scene_io import load_graph, save_graph
from physgraph_core.testing import synthetic
from physgraph_core.testing import check_exporter
from physgraph_core.types import Material

pytest.importorskip("plotly")
pytest.importorskip("networkx")
viewer = importlib.import_module("physgraph_plugins.exporters.viewer")

HOSTILE = "<script>alert(1)</script>"
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def _graph():
    graph = synthetic.synthetic_graph()
    graph.objects[1].label = HOSTILE  # the table: labels come from reasoners, untrusted
    graph.objects[1].parts[0].material = Material(HOSTILE, 1.0e10, 0.3, 600.0, source=HOSTILE)
    graph.edges[0].relation = HOSTILE
    graph.objects[0].parts[1].mass_kg = 4.25  # the door's share of the cabinet
    return graph


@pytest.fixture(scope="module")
def page(tmp_path_factory, small_scene: Path) -> Path:
    out = tmp_path_factory.mktemp("viewer-run")
    graph = _graph()  # named as built from the demo scene: the page shows its camera path
    graph.provenance["config"] = {"dataset": {"name": "scene", "path": str(small_scene)}}
    paths = viewer.ViewerExporter().export(graph, out)
    assert paths == [out / "viewer" / "index.html"]
    return paths[0]


# --- static ------------------------------------------------------------------------------


def test_register_and_conformance(tmp_path) -> None:
    calls = []

    class _Reg:
        def register(self, **kw):
            calls.append(kw)

    viewer.register(_Reg())
    assert [c["name"] for c in calls] == ["viewer"] and calls[0]["kind"] == "exporter"
    assert calls[0]["config"] is viewer.ViewerExporterConfig
    cfg = viewer.ViewerExporterConfig(name="viewer", max_points_per_part=50, point_size=3.0,
                                      title="t")
    paths = check_exporter(calls[0]["factory"](cfg), synthetic.synthetic_graph(), tmp_path)
    assert [p.name for p in paths] == ["index.html"]


def test_page_is_offline(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    assert not re.search(r"<script[^>]*\ssrc\s*=", text, re.I), "every script must be inlined"
    assert not re.search(r"<link[^>]*href\s*=\s*[\"']?(https?:)?//", text, re.I)
    assert not re.search(r"@import\s+url\(\s*[\"']?(https?:)?//", text, re.I)
    assert "Plotly.newPlot" in text and len(text) > 1_000_000  # plotly.js is in the page


def test_hostile_label_is_escaped(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    assert HOSTILE not in text
    assert "alert(1)" in text
    # table / title text: HTML entities; plot data: entities inside JSON (plotly also
    # writes < > / as \u escapes there)
    assert html.escape(HOSTILE) in text
    assert "&lt;script&gt;alert(1)&lt;\\u002fscript&gt;" in text
    # the <script> elements are ours and plotly's only: the error hook, plotly's config,
    # plotly.js, the newPlot call
    assert len(re.findall(r"<script\b", text, re.I)) == 4


def test_objects_masses_and_parts_listed(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    for obj in _graph().objects:
        assert html.escape(obj.label) in text
        assert f"<td>{obj.mass_kg:.4g}</td>" in text
        for part in obj.parts:
            assert html.escape(part.label) in text
    assert "20 to 40" in text  # the cabinet's mass range
    assert "(0.1)</td><td>4.25</td>" in text  # the door's part mass
    assert "1.1e+10" in text and "7850" in text  # E of wood, rho of steel


def test_figure_content() -> None:
    graph = _graph()
    cfg = viewer.ViewerExporterConfig(name="viewer", max_points_per_part=10)
    fig = viewer.build_figure(graph, cfg)
    points = [t for t in fig.data if t.type == "scatter3d" and t.mode == "markers"]
    assert len(points) == 6  # every part with points (the table leg has none)
    assert all(len(t.x) <= 10 for t in points)
    cones = [t for t in fig.data if t.type == "cone"]
    assert len(cones) == 2  # door (revolute) and drawer (prismatic) arrowheads
    names = {t.name for t in fig.data if t.type == "scatter3d" and t.mode != "markers"}
    assert {"revolute joint", "prismatic joint", "object boxes"} <= names
    # prismatic arrow: from the origin along the axis
    drawer = next(t for t in fig.data if t.name == "prismatic joint")
    d = np.array([drawer.x[1] - drawer.x[0], drawer.y[1] - drawer.y[0],
                  drawer.z[1] - drawer.z[0]])
    assert np.allclose(d / np.linalg.norm(d), [0.0, -1.0, 0.0])
    assert np.allclose([drawer.x[0], drawer.y[0], drawer.z[0]], [0.2, -0.235, 0.6])
    # graph: objects and parts as nodes, hover texts escaped
    objs = next(t for t in fig.data if t.name == "objects")
    assert len(objs.x) == 3
    parts = next(t for t in fig.data if t.name == "parts")
    assert len(parts.x) == sum(len(o.parts) for o in graph.objects)
    for t in fig.data:
        for s in np.atleast_1d(t.hovertext if t.hovertext is not None else []):
            assert s is None or HOSTILE not in s


def test_json_graph_uses_geometry_file(tmp_path) -> None:
    """A graph read back from scene_graph.json has no points: geometry.npz is used."""
    graph = synthetic.synthetic_graph()
    save_graph(graph, tmp_path / "scene_graph.json")
    save_points(tmp_path / "geometry.npz", graph_points(graph))
    loaded = load_graph(tmp_path / "scene_graph.json")
    cfg = viewer.ViewerExporterConfig(name="viewer", max_points_per_part=7)
    page = viewer.ViewerExporter(cfg).export(loaded, tmp_path)[0]
    data = _plot_data(page.read_text(encoding="utf-8"))
    assert sum(1 for t in data if t.get("type") == "scatter3d" and t.get("mode") == "markers") == 6
    (tmp_path / "geometry.npz").unlink()
    data = _plot_data(viewer.ViewerExporter(cfg).export(loaded, tmp_path)[0].read_text())
    assert not any(t.get("mode") == "markers" for t in data if t.get("type") == "scatter3d")


def _plot_data(text: str) -> list[dict]:
    start = text.index('"physgraph-viewer",') + len('"physgraph-viewer",')
    data, _ = json.JSONDecoder().raw_decode(text[start:].lstrip())
    return data


def test_the_camera_path_is_the_one_of_the_data_the_graph_names(page: Path, small_scene: Path,
                                                                tmp_path: Path) -> None:
    from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

    poses = SceneFolderSource(SceneFolderConfig(path=str(small_scene))).camera_poses()
    data = _plot_data(page.read_text())
    (path,) = [t for t in data if str(t.get("name", "")).startswith("camera path")]
    assert path["name"] == f"camera path ({len(poses)} frames)"
    xyz = np.stack([np.asarray(path[k], float) for k in ("x", "y", "z")], axis=1)
    assert np.allclose(xyz, poses[:, :3, 3])
    (ticks,) = [t for t in data if t.get("name") == "view directions"]
    first = np.array([ticks[k][1] - ticks[k][0] for k in ("x", "y", "z")])
    assert np.allclose(first, viewer.CAMERA_TICK_M * poses[0, :3, 2])  # along the view
    # data that is gone: the page is written without a path
    graph = synthetic.synthetic_graph()
    graph.provenance["config"] = {"dataset": {"name": "scene", "path": str(tmp_path / "gone")}}
    (out,) = viewer.ViewerExporter().export(graph, tmp_path)
    assert not any(str(t.get("name", "")).startswith("camera path")
                   for t in _plot_data(out.read_text()))


def test_bad_config_is_refused() -> None:
    from physgraph_core.errors import ConfigError

    with pytest.raises(ConfigError, match="max_points_per_part"):
        viewer.ViewerExporter(viewer.ViewerExporterConfig(name="viewer", max_points_per_part=-1))
    with pytest.raises(ConfigError, match="point_size"):
        viewer.ViewerExporter(viewer.ViewerExporterConfig(name="viewer", point_size=0))


def test_empty_graph_exports(tmp_path) -> None:
    from physgraph_core.types import SceneGraph

    page = viewer.ViewerExporter().export(SceneGraph(), tmp_path)[0]
    assert "0 object(s)" in page.read_text(encoding="utf-8")


# --- headless browser ----------------------------------------------------------------------


def _chromium() -> str:
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no headless browser: none of " + ", ".join(CHROMIUM_NAMES) + " on PATH "
                "(Debian: apt-get install -y chromium)")


def _run_chromium(page: Path, *args: str, tmp: Path) -> subprocess.CompletedProcess:
    cmd = [_chromium(), "--headless", "--disable-gpu", "--no-sandbox",
           "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--hide-scrollbars",
           "--enable-logging=stderr", "--v=0", "--window-size=1200,800",
           "--virtual-time-budget=15000", f"--user-data-dir={tmp / 'profile'}",
           "--no-first-run", "--disable-extensions", *args, page.resolve().as_uri()]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=180)


@pytest.mark.slow
def test_browser_renders_without_errors(page: Path, tmp_path) -> None:
    proc = _run_chromium(page, "--dump-dom", tmp=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    body = re.search(r"<body\b[^>]*>", proc.stdout)
    assert body, proc.stdout[:500]
    attrs = dict(re.findall(r'([\w-]+)="([^"]*)"', body.group(0)))
    errors = json.loads(html.unescape(attrs.get("data-viewer-errors", "null")) or "null")
    assert attrs.get("data-viewer-status") == "ready", (attrs, proc.stderr[-2000:])
    assert errors == [], errors
    assert attrs.get("data-viewer-webgl") == "yes"
    uncaught = [ln for ln in proc.stderr.splitlines() if "CONSOLE" in ln and "Uncaught" in ln]
    assert not uncaught, uncaught
    # the label is text in the DOM (serialised escaped), never an element
    assert html.escape(HOSTILE, quote=False) in proc.stdout and HOSTILE not in proc.stdout


@pytest.mark.slow
def test_browser_screenshot_is_not_blank(page: Path, tmp_path) -> None:
    import cv2  # opencv-python-headless: a core dependency

    shot = tmp_path / "shot.png"
    proc = _run_chromium(page, f"--screenshot={shot}", tmp=tmp_path)
    assert proc.returncode == 0 and shot.is_file(), proc.stderr[-2000:]
    bgr = cv2.imread(str(shot), cv2.IMREAD_COLOR)
    assert bgr is not None, f"unreadable PNG {shot}"
    img = bgr[:, :, ::-1]  # RGB
    assert img.shape[:2] == (800, 1200)
    scene = img[100:600, 0:700].reshape(-1, 3)  # the 3D subplot (left ~60% of the width)
    colors = np.unique(scene, axis=0)
    assert len(colors) > 50, f"3D area nearly uniform: {len(colors)} colours"
    non_white = float(np.mean(np.any(scene < 235, axis=1)))
    assert non_white > 0.01, f"3D area almost empty: {non_white:.4f} non-white"
    wood = np.array([0xE6, 0x9F, 0x00])  # first material colour: the cabinet's wood
    near = int(np.sum(np.abs(scene.astype(int) - wood).sum(axis=1) < 60))
    assert near > 100, f"only {near} pixels of the wood colour: were the points drawn?"


# --- colour toggle and joint sliders --------------------------------------------------------


def test_joint_positions_turn_and_slide_the_part_from_its_observed_state() -> None:
    graph = synthetic.synthetic_graph()
    door, drawer = graph.objects[0].parts[1], graph.objects[0].parts[2]
    pts = door.points[:20]
    steps = viewer.joint_positions(door, pts, 3)  # 0, pi/4, pi/2 about +z through the origin
    assert [v for v, _ in steps] == pytest.approx([0.0, np.pi / 4, np.pi / 2])
    np.testing.assert_allclose(steps[0][1], pts)  # observed closed (no state: the lower limit)
    o = np.asarray(door.joint.origin)
    quarter = steps[2][1] - o
    rel = pts - o
    np.testing.assert_allclose(quarter[:, 0], -rel[:, 1], atol=1e-9)  # +90 deg about z
    np.testing.assert_allclose(quarter[:, 1], rel[:, 0], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(quarter, axis=1), np.linalg.norm(rel, axis=1))
    out = viewer.joint_positions(drawer, drawer.points[:5], 2)[-1][1]
    np.testing.assert_allclose(out - drawer.points[:5], [[0.0, -0.35, 0.0]] * 5, atol=1e-9)


def test_the_figure_has_a_colour_toggle_and_a_slider_per_joint() -> None:
    fig = viewer.build_figure(synthetic.synthetic_graph())
    (menu,) = fig.layout.updatemenus
    assert [b.label for b in menu.buttons] == ["colour by material", "colour by part",
                                               "colour by object"]
    by_part = menu.buttons[1].args
    traces = by_part[1]
    assert len(set(by_part[0]["marker.color"])) == len(traces)  # every part its own colour
    assert len(set(menu.buttons[0].args[0]["marker.color"])) == 3  # wood, steel, plastic
    sliders = fig.layout.sliders
    assert [s.currentvalue.prefix for s in sliders] == ["cabinet door (revolute): ",
                                                        "cabinet drawer (prismatic): "]
    door_trace = sliders[0].steps[0].args[1][0]
    assert fig.data[door_trace].name == "wood" and len(sliders[0].steps) == 9


@pytest.mark.slow
def test_browser_clicks_every_button_and_slider_step_without_errors(page: Path,
                                                                    tmp_path) -> None:
    selftest = tmp_path / "selftest.html"  # the same page, asked to run its self-test
    selftest.write_text(page.read_text(encoding="utf-8").replace(
        'if (window.location.hash === "#selftest")', "if (true)"), encoding="utf-8")
    proc = _run_chromium(selftest, "--dump-dom", tmp=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    body = re.search(r"<body\b[^>]*>", proc.stdout)
    attrs = dict(re.findall(r'([\w-]+)="([^"]*)"', body.group(0)))
    assert attrs.get("data-viewer-selftest") == f"ok:{3 + 2 * 9}", attrs
    assert json.loads(html.unescape(attrs.get("data-viewer-errors", "[]")) or "[]") == []
