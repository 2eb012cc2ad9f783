"""Shared camera geometry: back-projection, projection, rigid checks, normals, planes.

Conventions (as in ``physgraph_core.types``): metres; poses are camera-to-world 4x4
matrices; camera axes follow OpenCV (x right, y down, z forward); pixel ``(u, v)`` is
column ``u``, row ``v``, with pixel centres at integer coordinates (so ``cx = (W - 1) / 2``
for a centred principal point). All functions are vectorised numpy and never modify their
inputs.
"""

from __future__ import annotations

import functools

import numpy as np

from .types import Intrinsics

__all__ = [
    "backproject",
    "MAX_TRANSLATION_M", "check_rigid",
    "dominant_plane",
    "fit_plane",
    "in_plane_axes",
    "look_at",
    "normals_from_depth",
    "pixel_rays",
    "project",
    "transform_points",
    "valid_depth_mask",
]


def _check_image_shape(name: str, shape: tuple[int, ...], intrinsics: Intrinsics) -> None:
    if tuple(shape[:2]) != (intrinsics.height, intrinsics.width):
        raise ValueError(
            f"{name} has shape {tuple(shape)}, intrinsics expect "
            f"(H, W) = ({intrinsics.height}, {intrinsics.width})"
        )


def pixel_rays(intrinsics: Intrinsics) -> np.ndarray:
    """Camera-frame rays through every pixel centre, scaled to ``z = 1``: (H, W, 3) float64.

    ``ray[v, u] = ((u - cx) / fx, (v - cy) / fy, 1)``, so ``ray * depth`` is the camera
    point of a pixel with metric (z-buffer) depth. Cached per intrinsics (every detection
    of a frame lifts through the same rays) and returned read-only.
    """
    return _pixel_rays(intrinsics)


@functools.lru_cache(maxsize=8)
def _pixel_rays(intrinsics: Intrinsics) -> np.ndarray:
    u = (np.arange(intrinsics.width, dtype=np.float64) - intrinsics.cx) / intrinsics.fx
    v = (np.arange(intrinsics.height, dtype=np.float64) - intrinsics.cy) / intrinsics.fy
    rays = np.empty((intrinsics.height, intrinsics.width, 3), dtype=np.float64)
    rays[..., 0] = u[None, :]
    rays[..., 1] = v[:, None]
    rays[..., 2] = 1.0
    rays.flags.writeable = False
    return rays


def transform_points(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply the 4x4 transform ``T`` to points of shape (..., 3); returns float64 (..., 3)."""
    T = np.asarray(T, dtype=np.float64)
    pts = np.asarray(pts, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"transform must be 4x4, got shape {T.shape}")
    if pts.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., 3), got {pts.shape}")
    out = pts @ T[:3, :3].T + T[:3, 3]
    if not np.allclose(T[3], (0.0, 0.0, 0.0, 1.0)):  # projective: divide by w
        w = pts @ T[3, :3] + T[3, 3]
        out = out / w[..., None]
    return out


def valid_depth_mask(depth: np.ndarray, mask: np.ndarray | None = None,
                     stride: int = 1) -> np.ndarray:
    """Pixels of ``depth[::stride, ::stride]`` with finite depth > 0 (and inside ``mask``).

    This is the selection ``backproject`` uses, so ``rgb[::s, ::s][valid_depth_mask(...)]``
    gives the colours of its points, in the same (row-major) order.
    """
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"depth must be (H, W), got shape {depth.shape}")
    d = depth[::stride, ::stride]
    valid = np.isfinite(d) & (d > 0)
    if mask is not None:
        mask = np.asarray(mask)
        if mask.shape != depth.shape:
            raise ValueError(f"mask shape {mask.shape} != depth shape {depth.shape}")
        valid &= mask[::stride, ::stride].astype(bool)
    return valid


def backproject(depth: np.ndarray, intrinsics: Intrinsics, pose: np.ndarray,
                mask: np.ndarray | None = None, stride: int = 1) -> np.ndarray:
    """World points (N, 3) float64 of the pixels with finite depth > 0.

    ``depth`` is (H, W) metric z-depth; ``pose`` is camera-to-world; ``mask`` (H, W) keeps
    only its true pixels; ``stride`` samples every n-th row and column. Points come in
    row-major pixel order of the kept pixels (see ``valid_depth_mask``).
    """
    depth = np.asarray(depth)
    _check_image_shape("depth", depth.shape, intrinsics)
    valid = valid_depth_mask(depth, mask, stride)
    rays = pixel_rays(intrinsics)[::stride, ::stride][valid]
    cam = rays * depth[::stride, ::stride][valid].astype(np.float64)[:, None]
    return transform_points(pose, cam)


def project(points_world: np.ndarray, intrinsics: Intrinsics,
            pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project world points (N, 3) into the camera with camera-to-world ``pose``.

    Returns ``uv`` (N, 2) pixel coordinates (column, row; NaN where ``z <= 0``) and ``z``
    (N,) the depth along the optical axis. Points outside the image are not removed:
    filter with ``z > 0`` and ``0 <= u < W``, ``0 <= v < H`` (or round first).
    """
    pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    cam = transform_points(np.linalg.inv(np.asarray(pose, dtype=np.float64)), pts)
    z = cam[:, 2]
    uv = np.full((len(pts), 2), np.nan)
    front = z > 0
    uv[front, 0] = intrinsics.fx * cam[front, 0] / z[front] + intrinsics.cx
    uv[front, 1] = intrinsics.fy * cam[front, 1] / z[front] + intrinsics.cy
    return uv, z


# A camera pose in metres beyond this from the origin is a unit or parsing error (a scan
# spans metres to a few hundred); past it the map's arithmetic overflows or hangs.
MAX_TRANSLATION_M = 1.0e4


def check_rigid(pose: np.ndarray, atol: float = 1e-4,
                max_translation_m: float = MAX_TRANSLATION_M) -> str | None:
    """Why ``pose`` is not a proper rigid 4x4 transform, or None when it is one.

    Checks: shape 4x4, all finite, translation within ``max_translation_m`` per axis,
    bottom row ``[0, 0, 0, 1]``, ``R^T R = I`` (no scale or shear) and ``det(R) = +1``
    (no reflection), each within ``atol``.
    """
    T = np.asarray(pose, dtype=np.float64)
    if T.shape != (4, 4):
        return f"pose must be 4x4, got shape {T.shape}"
    if not np.all(np.isfinite(T)):
        return "pose has non-finite entries (NaN or inf)"
    if np.abs(T[:3, 3]).max() > max_translation_m:
        return (f"translation {np.array2string(T[:3, 3], precision=4)} is beyond "
                f"{max_translation_m:g} m (poses are in metres)")
    if not np.allclose(T[3], (0.0, 0.0, 0.0, 1.0), rtol=0.0, atol=atol):
        return f"bottom row is {T[3].tolist()}, expected [0, 0, 0, 1]"
    R = T[:3, :3]
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > atol:
        scales = np.linalg.norm(R, axis=0)
        return (f"rotation is not orthonormal (max |R^T R - I| = {err:.3g}; column norms "
                f"{np.array2string(scales, precision=4)}): scale or shear")
    det = float(np.linalg.det(R))
    if abs(det - 1.0) > atol:
        return f"det(R) = {det:.4g}, expected +1 (a reflection, e.g. a flipped axis)"
    return None


def normals_from_depth(depth: np.ndarray, intrinsics: Intrinsics,
                       max_rel_jump: float | None = None) -> np.ndarray:
    """Camera-frame unit normals (H, W, 3) float32 from central differences of the depth.

    Normals point towards the camera (``n . p < 0`` for camera point ``p``). Zero where the
    pixel or one of its four neighbours has no valid depth, on the image border, and,
    when ``max_rel_jump`` is given, where a neighbour's depth differs by more than that
    fraction of the pixel's depth (a depth discontinuity).
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"depth must be (H, W), got shape {depth.shape}")
    _check_image_shape("depth", depth.shape, intrinsics)
    H, W = depth.shape
    normals = np.zeros((H, W, 3), dtype=np.float32)
    if H < 3 or W < 3:
        return normals
    valid = np.isfinite(depth) & (depth > 0)
    d = np.where(valid, depth, 0.0)
    pts = pixel_rays(intrinsics) * d[..., None]

    du = pts[1:-1, 2:] - pts[1:-1, :-2]  # along +u (right)
    dv = pts[2:, 1:-1] - pts[:-2, 1:-1]  # along +v (down)
    n = np.cross(du, dv)
    centre = pts[1:-1, 1:-1]
    flip = np.einsum("ijk,ijk->ij", n, centre) > 0
    n[flip] *= -1.0
    norm = np.linalg.norm(n, axis=-1)

    ok = (valid[1:-1, 1:-1] & valid[1:-1, 2:] & valid[1:-1, :-2]
          & valid[2:, 1:-1] & valid[:-2, 1:-1] & (norm > 1e-12))
    if max_rel_jump is not None:
        c = d[1:-1, 1:-1]
        limit = max_rel_jump * c
        for nb in (d[1:-1, 2:], d[1:-1, :-2], d[2:, 1:-1], d[:-2, 1:-1]):
            ok &= np.abs(nb - c) <= limit
    inner = np.zeros_like(n)
    inner[ok] = n[ok] / norm[ok][:, None]
    normals[1:-1, 1:-1] = inner
    return normals


def fit_plane(points: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Least-squares plane ``normal . x + d = 0`` through (N, 3) points, by SVD.

    Returns the unit ``normal`` (3,), the offset ``d`` and the RMS point-to-plane
    distance. Non-finite rows are ignored. The normal's sign is made deterministic: its
    largest-magnitude component is positive (flip it yourself to face a camera or up).
    Raises ``ValueError`` with fewer than 3 finite points.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 3:
        raise ValueError(f"fit_plane needs at least 3 finite points, got {len(pts)}")
    centroid = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - centroid, full_matrices=False)
    normal = vt[-1]
    if normal[np.argmax(np.abs(normal))] < 0:
        normal = -normal
    d = float(-normal @ centroid)
    rms = float(np.sqrt(np.mean((pts @ normal + d) ** 2)))
    return normal, d, rms


def dominant_plane(points: np.ndarray, threshold: float = 0.01, iterations: int = 200,
                   min_inliers: int = 10, seed: int = 0) -> tuple[np.ndarray, float, np.ndarray]:
    """The plane most points lie on (RANSAC), refitted by least squares on its inliers.

    A part's mask often shows more than one face (an open drawer's front and side, a
    door and its edge, a knob's panel around a corner); a least-squares plane through
    all of them tilts between the faces, while the largest face is the one that moves
    or carries the part. Returns ``(normal, d, inliers)`` with ``normal`` signed as in
    ``fit_plane`` and ``inliers`` a boolean mask over the finite rows of ``points``.
    Falls back to ``fit_plane`` over all points when fewer than ``min_inliers`` are found.

    The loop is here, not Open3D's ``segment_plane``: that one runs its trials on
    several threads and, seeded or not, returned planes that differed in the fourth
    decimal from run to run, so equal runs did not give equal scene graphs. These
    ``iterations`` trials come from a generator seeded with ``seed``, all scored at once.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    inliers = np.ones(len(pts), dtype=bool)
    if len(pts) >= max(min_inliers, 3):
        rng = np.random.default_rng(seed)
        tri = pts[rng.integers(0, len(pts), size=(iterations, 3))]  # (T, 3, 3)
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        length = np.linalg.norm(normals, axis=1)
        ok = length > 1e-12  # degenerate (collinear or repeated) samples score nothing
        normals = normals[ok] / length[ok, None]
        if len(normals):
            offsets = -np.einsum("ij,ij->i", normals, tri[ok, 0])
            near = np.abs(pts @ normals.T + offsets) <= threshold  # (N, T)
            best = int(np.argmax(near.sum(axis=0)))  # ties: the first trial
            if near[:, best].sum() >= min_inliers:
                inliers = near[:, best]
    normal, d, _ = fit_plane(pts[inliers])
    return normal, d, inliers


def look_at(eye: np.ndarray | list[float], target: np.ndarray | list[float],
            up: np.ndarray | list[float] | tuple[float, ...] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """Camera-to-world pose with OpenCV axes (x right, y down, z forward) at ``eye``."""
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, eye
    return pose


def in_plane_axes(normal: np.ndarray, up: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal and vertical unit directions in a part's plane (camera x if level)."""
    h = np.cross(up, normal)
    if np.linalg.norm(h) < 0.3:  # a level surface: use the camera's x axis
        h = pose[:3, 0] - (pose[:3, 0] @ normal) * normal
    h = h / np.linalg.norm(h)
    return h, np.cross(normal, h)
