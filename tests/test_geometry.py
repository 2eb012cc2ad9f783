"""Tests of physgraph_core.geometry: projection round trips, rigid checks, normals, planes."""

from __future__ import annotations

import numpy as np
import pytest

from physgraph_core.geometry import (
    backproject,
    check_rigid,
    fit_plane,
    normals_from_depth,
    pixel_rays,
    project,
    transform_points,
    valid_depth_mask,
)
from physgraph_core.types import Intrinsics

K = Intrinsics(width=32, height=24, fx=30.0, fy=28.0, cx=15.5, cy=11.5)


def rot(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def pose_of(R: np.ndarray, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


POSE = pose_of(rot("z", 0.3) @ rot("x", -2.0), [0.5, -1.0, 1.4])


def test_pixel_rays_centre_and_corners():
    rays = pixel_rays(K)
    assert rays.shape == (24, 32, 3)
    assert np.allclose(rays[..., 2], 1.0)
    assert np.allclose(rays[0, 0, :2], [(0 - 15.5) / 30.0, (0 - 11.5) / 28.0])
    assert np.allclose(rays[23, 31, :2], [(31 - 15.5) / 30.0, (23 - 11.5) / 28.0])


def test_transform_points_matches_matrix_product():
    pts = np.random.default_rng(0).normal(size=(10, 3))
    homo = np.c_[pts, np.ones(10)] @ POSE.T
    assert np.allclose(transform_points(POSE, pts), homo[:, :3])
    assert transform_points(POSE, pts.reshape(2, 5, 3)).shape == (2, 5, 3)


def test_backproject_then_project_returns_the_pixels():
    rng = np.random.default_rng(1)
    depth = rng.uniform(0.5, 4.0, size=(24, 32)).astype(np.float32)
    depth[3, 4] = 0.0
    depth[5, 6] = np.nan
    pts = backproject(depth, K, POSE)
    valid = valid_depth_mask(depth)
    assert len(pts) == valid.sum() == 24 * 32 - 2
    uv, z = project(pts, K, POSE)
    vs, us = np.nonzero(valid)
    assert np.allclose(uv, np.c_[us, vs], atol=1e-6)
    assert np.allclose(z, depth[valid], atol=1e-5)


def test_backproject_mask_and_stride():
    depth = np.full((24, 32), 2.0, dtype=np.float32)
    mask = np.zeros((24, 32), bool)
    mask[10:14, 8:20] = True
    assert len(backproject(depth, K, np.eye(4), mask=mask)) == 4 * 12
    pts = backproject(depth, K, np.eye(4), stride=4)
    assert len(pts) == 6 * 8
    uv, _ = project(pts, K, np.eye(4))
    vs, us = np.mgrid[0:24:4, 0:32:4]
    assert np.allclose(uv, np.c_[us.ravel(), vs.ravel()], atol=1e-9)  # every 4th row/col
    with pytest.raises(ValueError):
        backproject(np.ones((10, 10)), K, np.eye(4))


def test_project_behind_camera_is_nan():
    uv, z = project(np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 2.0]]), K, np.eye(4))
    assert z[0] < 0 and np.all(np.isnan(uv[0]))
    assert np.allclose(uv[1], [K.cx, K.cy])


def test_check_rigid_accepts_rotation_and_translation():
    assert check_rigid(POSE) is None
    assert check_rigid(np.eye(4)) is None


@pytest.mark.parametrize(
    "edit, word",
    [
        (lambda T: T.__setitem__((slice(0, 3), slice(0, 3)), T[:3, :3] * 1.1), "scale"),
        (lambda T: T.__setitem__((0, 1), T[0, 1] + 0.2), "orthonormal"),
        (lambda T: T.__setitem__((3, 0), 0.5), "bottom row"),
        (lambda T: T.__setitem__((slice(0, 3), 0), -T[:3, 0]), "det"),
        (lambda T: T.__setitem__((1, 3), np.nan), "non-finite"),
    ],
    ids=["scale", "shear", "bottom-row", "reflection", "nan"],
)
def test_check_rigid_catches_bad_transforms(edit, word):
    T = POSE.copy()
    edit(T)
    reason = check_rigid(T)
    assert reason is not None and word in reason


def test_check_rigid_shape_and_tolerance():
    assert "4x4" in check_rigid(np.eye(3))
    T = POSE.copy()
    T[:3, :3] *= 1.00001
    assert check_rigid(T) is None  # within the default 1e-4
    assert check_rigid(T, atol=1e-7) is not None


def test_fit_plane_recovers_a_known_plane():
    rng = np.random.default_rng(2)
    n = np.array([1.0, 2.0, 2.0]) / 3.0
    d = -1.5
    a = np.cross(n, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    st = rng.uniform(-2, 2, size=(500, 2))
    pts = -d * n + st[:, :1] * a + st[:, 1:] * b
    noisy = pts + rng.normal(scale=0.001, size=(len(pts), 1)) * n
    normal, off, rms = fit_plane(noisy)
    assert np.allclose(normal, n, atol=1e-3)
    assert off == pytest.approx(d, abs=2e-3)
    assert rms == pytest.approx(0.001, rel=0.2)
    # deterministic sign, NaN rows ignored
    normal2, off2, _ = fit_plane(np.r_[noisy[::-1], [[np.nan, 0, 0]]])
    assert np.allclose(normal2, normal) and off2 == pytest.approx(off)
    with pytest.raises(ValueError):
        fit_plane(pts[:2])


def _plane_depth(intr: Intrinsics, pose: np.ndarray, n: np.ndarray, d: float) -> np.ndarray:
    """Z-depth of the world plane n.x + d = 0 seen from ``pose`` (ray-plane intersection)."""
    rays_w = pixel_rays(intr) @ pose[:3, :3].T
    t = -(pose[:3, 3] @ n + d) / (rays_w @ n)
    return np.where(t > 0, t, 0.0)


def test_normals_of_a_tilted_plane_point_to_the_camera():
    n_world = np.array([0.0, 0.0, 1.0])  # floor z = 0, camera above looking down-ish
    pose = pose_of(rot("x", -2.2), [0.0, 0.0, 1.5])
    depth = _plane_depth(K, pose, n_world, 0.0)
    assert np.all(depth > 0)
    normals = normals_from_depth(depth, K)
    assert normals.shape == (24, 32, 3) and normals.dtype == np.float32
    inner = normals[1:-1, 1:-1].reshape(-1, 3)
    expected_cam = pose[:3, :3].T @ n_world  # floor normal (up) faces this camera
    assert np.allclose(inner, expected_cam, atol=1e-4)
    assert np.all(normals[0] == 0) and np.all(normals[:, -1] == 0)
    # n . p < 0: towards the camera
    pts = pixel_rays(K)[1:-1, 1:-1].reshape(-1, 3) * depth[1:-1, 1:-1].reshape(-1, 1)
    assert np.all(np.einsum("ij,ij->i", inner, pts) < 0)


def test_normals_zero_where_invalid_and_at_jumps():
    depth = np.full((24, 32), 2.0)
    depth[10, 10] = 0.0
    depth[:, 20:] = 4.0
    normals = normals_from_depth(depth, K, max_rel_jump=0.1)
    norm = np.linalg.norm(normals, axis=-1)
    assert np.all(norm[9:12, 9:12][[0, 1, 1, 2], [1, 0, 2, 1]] == 0)  # neighbours of the hole
    assert norm[10, 10] == 0
    assert np.all(norm[5, 19:21] == 0)  # at the discontinuity
    assert np.allclose(normals[5, 5], [0, 0, -1])
    assert np.allclose(norm[5, 25], 1.0)
