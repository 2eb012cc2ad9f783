"""The map backends (gaussian, points, tsdf) on synthetic views with exact depth: lifted
geometry on the surface, boxes, bounded merges, renders that reproduce the input, and
degenerate masks; plus the Gaussian covariance / opacity formulas and the TSDF's volumes."""

from __future__ import annotations

import dataclasses
import gc

import numpy as np
import pytest
from fixtures_maps import MAP_NAMES, DemoViews, MapView
from scipy.spatial import cKDTree

from physgraph_core.errors import ConfigError
from physgraph_core.geometry import backproject
from physgraph_core.interfaces import Detector, Embedder, Render
from physgraph_core.pipeline.params import AssociationParams, KeyframeParams
from physgraph_core.pipeline.perception import Perception
from physgraph_core.registry import load_registry
from physgraph_core.testing import check_gaussians, check_map_backend, check_render
from physgraph_core.testing.synthetic import cabinet_aabb
from physgraph_core.types import Detection, Frame, Gaussians, Intrinsics

# per backend: max distance of a mean from the surface (m), box tolerance (m), render
# depth median tolerance (m), painted fraction of the mask. Gaussians and points sit on
# back-projected pixels; the TSDF's surface is interpolated on a 1 cm grid (finer than the
# 1.5 cm pixel footprint at 160x120) and grows fringes at silhouettes.
TOL = {"gaussian": (1e-4, 0.01, 0.01, 0.9), "points": (0.01, 0.01, 0.01, 0.9),
       "tsdf": (0.05, 0.04, 0.015, 0.8)}


def _map(name: str, **cfg: object):  # type: ignore[no-untyped-def]
    return load_registry().create("map", {"name": name, **cfg})


def _surface(view: MapView) -> np.ndarray:
    f = view.frame
    return backproject(f.depth, f.intrinsics, f.pose, view.detection.mask)


def _expected(r: Render, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth, colour and feature normalised by alpha (the expected values) on ``mask``."""
    a = r.alpha[mask]
    return r.depth[mask] / a, r.color[mask] / a[:, None], r.feature[mask] / a[:, None]


@pytest.mark.parametrize("name", MAP_NAMES)
def test_backend_passes_the_conformance_kit(name: str) -> None:
    check_map_backend(_map(name))


@pytest.mark.parametrize("name", MAP_NAMES)
def test_lifted_gaussians_lie_on_the_surface(name, cabinet_views, map_feature) -> None:
    view = cabinet_views[0]
    g = check_gaussians(_map(name).lift(view.frame, view.detection, map_feature), name, 8)
    surface = _surface(view)
    dist = cKDTree(surface).query(g.means.astype(np.float64))[0]
    assert dist.max() <= TOL[name][0] + 1e-6, f"{name}: a mean is {dist.max():.4f} m off"
    assert np.median(dist) <= 0.01
    # stride 2 leaves 3 cm between samples at 2 m, more on surfaces seen edge-on (the top)
    covered = cKDTree(g.means).query(surface)[0] <= 0.03
    assert covered.mean() >= 0.9, f"{name} covers only {covered.mean():.0%} of the surface"
    assert np.allclose(g.features, map_feature, atol=1e-6)


@pytest.mark.parametrize("name", MAP_NAMES)
def test_aabb_matches_the_true_box(name, cabinet_views, map_feature) -> None:
    m = _map(name)
    gt, tol = cabinet_aabb(), TOL[name][1]
    a, b = (m.lift(v.frame, v.detection, map_feature) for v in cabinet_views)
    for g in (a, m.merge(a, b)):
        box = m.aabb(g)
        assert np.abs(box.min - gt.min).max() <= tol and np.abs(box.max - gt.max).max() <= tol, \
            f"{name}: box {box.min.round(3)} {box.max.round(3)} vs {gt.min} {gt.max}"


@pytest.mark.parametrize("name", MAP_NAMES)
def test_merging_views_keeps_the_count_bounded(name, cabinet_views, map_feature) -> None:
    m = _map(name)
    a, b = (m.lift(v.frame, v.detection, map_feature) for v in cabinet_views)
    merged = m.merge(a, b)
    assert max(len(a), len(b)) <= len(merged) <= len(a) + len(b)
    again = m.merge(merged, b)  # seeing a view again adds (almost) nothing
    assert len(again) <= 1.05 * len(merged)
    box, box2 = m.aabb(merged), m.aabb(again)
    assert np.abs(box.min - box2.min).max() <= 0.01 and np.abs(box.max - box2.max).max() <= 0.01
    for part in (a, b):  # the union covers both views
        assert cKDTree(merged.means).query(part.means)[0].max() <= 0.03


@pytest.mark.parametrize("name, key", [("gaussian", "max_gaussians"), ("points", "max_points"),
                                       ("tsdf", "max_gaussians")])
def test_the_per_object_cap_holds(name, key, cabinet_views, map_feature) -> None:
    m = _map(name, **{key: 300})
    a, b = (m.lift(v.frame, v.detection, map_feature) for v in cabinet_views)
    merged = m.merge(a, b)
    assert 0 < len(a) <= 300 and 0 < len(merged) <= 300
    gt = cabinet_aabb()  # a coarser cell still spans the object
    assert np.abs(m.aabb(merged).min - gt.min).max() <= 0.06


@pytest.mark.parametrize("name", MAP_NAMES)
def test_render_reproduces_the_input(name, cabinet_views, map_feature) -> None:
    m = _map(name)
    view = cabinet_views[0]
    f, mask = view.frame, view.detection.mask
    a, b = (m.lift(v.frame, v.detection, map_feature) for v in cabinet_views)
    for g in (a, m.merge(a, b)):
        r = check_render(m.render(g, f.intrinsics, f.pose), f.intrinsics, 8, name)
        seen = mask & (r.alpha > 0.5)
        assert seen.sum() >= TOL[name][3] * mask.sum(), \
            f"{name}: painted {seen.sum()} of {mask.sum()}"
        depth, color, feature = _expected(r, seen)
        err = np.abs(depth - f.depth[seen])
        assert np.median(err) <= TOL[name][2], f"{name}: median depth error {np.median(err):.4f}"
        assert np.median(np.abs(color - f.rgb[seen] / 255.0)) <= 0.03
        cos = feature @ map_feature / np.linalg.norm(feature, axis=1)
        assert cos.min() >= 0.999
        assert (r.alpha[~_dilated(mask, 3)] > 1e-3).mean() <= 0.01  # nothing far off the mask


def _dilated(mask: np.ndarray, r: int) -> np.ndarray:
    from scipy import ndimage

    return ndimage.binary_dilation(mask, iterations=r)


@pytest.mark.parametrize("name", MAP_NAMES)
def test_degenerate_masks(name, cabinet_views, map_feature) -> None:
    m = _map(name)
    f, det = cabinet_views[0].frame, cabinet_views[0].detection
    H, W = f.depth.shape
    empty = m.lift(f, Detection(np.zeros((H, W), bool), "x", 1.0, (0, 0, 0, 0)), map_feature)
    check_gaussians(empty, name, 8)
    assert len(empty) == 0
    ys, xs = np.nonzero(det.mask)
    one = np.zeros((H, W), bool)
    one[ys[len(ys) // 2] // 2 * 2, xs[len(xs) // 2] // 2 * 2] = True  # on the stride-2 grid
    g1 = check_gaussians(m.lift(f, Detection(one, "x", 1.0, Detection.box_of(one)), map_feature),
                         name, 8)
    assert len(g1) <= 50
    if len(g1):
        p = backproject(f.depth, f.intrinsics, f.pose, one)
        assert np.linalg.norm(g1.means - p, axis=1).max() <= 0.03
    holes = (np.arange(H)[:, None] + np.arange(W)[None]) % 3 == 0  # a third of the pixels
    nan = dataclasses.replace(f, depth=np.where(holes, np.float32(np.nan), f.depth))
    gn = check_gaussians(m.lift(nan, det, map_feature), name, 8)
    assert len(gn) > 0 and cKDTree(_surface(cabinet_views[0])).query(gn.means)[0].max() <= 0.05
    all_nan = dataclasses.replace(f, depth=np.full_like(f.depth, np.nan))
    assert len(m.lift(all_nan, det, map_feature)) == 0
    full = m.lift(f, det, map_feature)
    assert len(m.merge(full, empty)) == len(full) and len(m.merge(empty, full)) == len(full)
    check_render(m.render(empty, f.intrinsics, f.pose), f.intrinsics, 8, name)


# --- the Gaussian backend's formulas ------------------------------------------------------


def _plane_frame(tilt_deg: float = 0.0, z0: float = 2.0) -> tuple[Frame, Detection]:
    """A camera at the origin looking along +z at a plane tilted about the y axis."""
    K = Intrinsics(80, 60, 100.0, 100.0, 39.5, 29.5)
    u = (np.arange(80) - K.cx) / K.fx
    t = np.tan(np.radians(tilt_deg))
    depth = np.broadcast_to(z0 / (1.0 - t * u)[None, :], (60, 80)).astype(np.float32)
    rgb = np.full((60, 80, 3), 200, np.uint8)
    mask = np.zeros((60, 80), bool)
    mask[10:50, 20:60] = True
    return Frame(0, rgb, depth.copy(), K, np.eye(4)), Detection(mask, "plane", 1.0,
                                                                 Detection.box_of(mask))


def test_gaussian_covariance_follows_the_pixel_footprint() -> None:
    frame, det = _plane_frame()
    feat = np.ones(4, np.float32) / 2
    m = _map("gaussian", voxel_size=1e-4, neighbour_weight=0.0, thickness=0.3)  # no compaction
    g = m.lift(frame, det, feat)
    assert len(g) == 20 * 20
    centre = np.argmin(np.linalg.norm(g.means[:, :2], axis=1))  # the ray ~ the optical axis
    vals, vecs = np.linalg.eigh(g.covariances[centre].astype(np.float64))
    s_lat = 0.5 * 2 * 2.0 / 100.0  # half the 2-pixel footprint at 2 m
    assert np.allclose(np.sqrt(vals), [0.3 * s_lat, s_lat, s_lat], rtol=0.02)
    assert abs(vecs[2, 0]) > 0.999  # the thin axis is along the ray (camera z)
    noisy = _map("gaussian", voxel_size=1e-4, neighbour_weight=0.0, depth_sigma=0.002)
    vals = np.linalg.eigvalsh(noisy.lift(frame, det, feat).covariances[centre].astype(np.float64))
    assert np.sqrt(vals[0]) == pytest.approx(np.hypot(0.3 * s_lat, 0.002 * 4.0), rel=0.02)
    # the neighbour blend leaves a fronto-parallel patch as it was (c_k normalisation)
    blended = _map("gaussian", voxel_size=1e-4, neighbour_weight=1.0).lift(frame, det, feat)
    assert np.allclose(np.sqrt(np.linalg.eigvalsh(blended.covariances[centre].astype(float))),
                       [0.3 * s_lat, s_lat, s_lat], rtol=0.05)


def test_gaussian_neighbours_stretch_along_a_slanted_surface() -> None:
    frame, det = _plane_frame(tilt_deg=60.0)
    feat = np.ones(4, np.float32) / 2
    g = _map("gaussian", voxel_size=1e-4).lift(frame, det, feat)
    flat = _map("gaussian", voxel_size=1e-4, neighbours=0).lift(frame, det, feat)
    normal = np.array([np.sin(np.radians(60.0)), 0.0, -np.cos(np.radians(60.0))])
    i = len(g) // 2 + 10
    vals, vecs = np.linalg.eigh(g.covariances[i].astype(np.float64))
    assert abs(vecs[:, 0] @ normal) > 0.95  # thinnest along the surface normal
    assert vals[2] > 1.5 * np.linalg.eigvalsh(flat.covariances[i].astype(np.float64))[2]
    # grazing incidence lowers the confidence (opacity), isolated pixels get the floor
    head_on = _map("gaussian", voxel_size=1e-4).lift(*_plane_frame(), feat)
    assert np.median(g.opacities) < np.median(head_on.opacities) <= 0.9


def test_gaussian_merge_fuses_opacity_as_evidence(cabinet_views, map_feature) -> None:
    m = _map("gaussian")
    v = cabinet_views[0]
    g = m.lift(v.frame, v.detection, map_feature)
    twice = m.merge(g, g)
    assert len(twice) == len(g)
    expected = np.minimum(1.0 - (1.0 - g.opacities.astype(np.float64)) ** 2, 0.99)
    order = np.lexsort(g.means.T), np.lexsort(twice.means.T)
    assert np.allclose(twice.opacities[order[1]], expected[order[0]], atol=1e-5)
    assert np.allclose(twice.means[order[1]], g.means[order[0]], atol=1e-6)


def test_gaussian_splat_matches_the_projected_gaussian() -> None:
    """One isotropic Gaussian straight ahead: alpha follows the EWA-projected 2D Gaussian."""
    K = Intrinsics(41, 41, 200.0, 200.0, 20.0, 20.0)
    s = 0.01
    g = Gaussians(np.array([[0.0, 0.0, 2.0]], np.float32),
                  (s * s * np.eye(3, dtype=np.float32))[None], np.array([0.8], np.float32),
                  np.array([[1.0, 0.5, 0.0]], np.float32), np.array([[1.0, 0.0]], np.float32))
    r = _map("gaussian").render(g, K, np.eye(4))
    var = (200.0 * s / 2.0) ** 2 + 0.3  # projected variance (f s / z)² + the low-pass
    for dx in (0, 1, 2):
        assert r.alpha[20, 20 + dx] == pytest.approx(0.8 * np.exp(-0.5 * dx * dx / var), rel=1e-4)
    assert r.depth[20, 20] / r.alpha[20, 20] == pytest.approx(2.0, abs=1e-6)
    assert np.allclose(r.color[20, 20] / r.alpha[20, 20], [1.0, 0.5, 0.0], atol=1e-6)
    assert r.alpha[20, 20 + int(np.ceil(3 * np.sqrt(var))) + 1] == 0.0  # cut at 3 sigma


def test_gaussian_refine_without_cuda_is_a_config_error() -> None:
    from plugins.maps.gsplat_refine import gsplat_available

    if gsplat_available():
        pytest.skip("CUDA and gsplat are available here")
    with pytest.raises(ConfigError, match="map.refine"):
        _map("gaussian", refine=True)


def test_gaussian_config_errors_name_the_key() -> None:
    with pytest.raises(ConfigError, match="map.voxel_size"):
        _map("gaussian", voxel_size=0.0)
    with pytest.raises(ConfigError, match="map.render_mode"):
        _map("tsdf", render_mode="mesh")
    with pytest.raises(ConfigError, match="map.max_points"):
        _map("points", max_points=0)


# --- the TSDF backend's volumes -----------------------------------------------------------


def test_tsdf_fusion_equals_integrating_both_views(cabinet_views, map_feature) -> None:
    m = _map("tsdf")
    a, b = (m.lift(v.frame, v.detection, map_feature) for v in cabinet_views)
    before = m.volume(a).attribute("tsdf").numpy().copy()
    merged = m.merge(a, b)
    assert np.array_equal(m.volume(a).attribute("tsdf").numpy(), before)  # inputs untouched
    joint = m._new_grid()
    for v in cabinet_views:
        depth = np.where(v.detection.mask, v.frame.depth, 0).astype(np.float32)
        m._integrate(joint, v.frame, depth)
    fused = m.volume(merged)
    pa, pb = (v.extract_point_cloud(m.cfg.min_weight).point.positions.numpy()
              for v in (fused, joint))
    assert abs(len(pa) - len(pb)) <= 0.01 * len(pb)
    assert cKDTree(pb).query(pa)[0].max() <= 1e-4


def test_tsdf_keeps_one_volume_per_live_map(cabinet_views, map_feature) -> None:
    m = _map("tsdf")
    v = cabinet_views[0]
    g = m.lift(v.frame, v.detection, map_feature)
    assert m.volume(g) is not None and m.n_volumes == 1
    assert m.volume(dataclasses.replace(g)) is None  # a copy has no volume: it splats
    g = m.merge(g, m.lift(cabinet_views[1].frame, cabinet_views[1].detection, map_feature))
    gc.collect()
    assert m.volume(g) is not None and m.n_volumes == 1  # the replaced maps freed theirs
    del g
    gc.collect()
    assert m.n_volumes == 0


# --- in the pipeline ----------------------------------------------------------------------


class _GTDetector(Detector):
    def detect(self, frame: Frame) -> list[Detection]:
        out = []
        for i in np.unique(frame.gt_instances):
            mask = frame.gt_instances == i
            if 0 < i < 100 and mask.sum() >= 30:
                out.append(Detection(mask, f"obj{i}", 1.0, Detection.box_of(mask)))
        return out


class _IdEmbedder(Embedder):
    dim = 8

    def embed(self, frame: Frame, detections: list[Detection]) -> np.ndarray:
        out = np.zeros((len(detections), 8), np.float32)
        for row, d in zip(out, detections):
            row[int(d.label[3:]) % 8] = 1.0
        return out


@pytest.mark.parametrize("name", MAP_NAMES)
def test_backend_in_the_perception_pipeline(name, demo_views: DemoViews) -> None:
    m = _map(name)
    p = Perception(_GTDetector(), _IdEmbedder(), m, AssociationParams(), KeyframeParams())
    for f in demo_views.frames:
        p.add_frame(f)
    objs = p.objects()
    labels = sorted(o.label for o in objs)
    assert labels == sorted(set(labels)), f"{name}: an object split in two: {labels}"
    table = next(o for o in objs if o.label == "obj2")
    assert table.n_detections == len(demo_views.frames)
    gt = demo_views.boxes[2]
    assert np.abs(table.aabb.max[:2] - gt.max[:2]).max() <= 0.05  # the top is fully seen
    assert np.abs(table.aabb.min[:2] - gt.min[:2]).max() <= 0.05
    if name == "tsdf":
        gc.collect()
        assert all(m.volume(o.gaussians) is not None for o in objs)
