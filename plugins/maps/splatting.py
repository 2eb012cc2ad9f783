"""EWA splatting renderer for Gaussian maps (CPU), shared by the map backends.

The ``gaussian`` backend renders with ``splat``, ``tsdf`` does with ``render_mode="splat"``
or when its Gaussians have no volume; ``points`` uses ``_empty_render`` and the
(splat, pixel) pair enumeration ``_splat_pairs`` for its z-buffer splats.

Render (``splat``): EWA splatting (Zwicker et al. 2001, as in 3DGS). Each Gaussian's
camera covariance is projected with the perspective Jacobian ``J``, ``Sigma' = J W Sigma
Wᵀ Jᵀ + 0.3 I`` (a one-pixel low-pass), evaluated at every pixel within 3 sigma, and the
splats are composited front to back, ``C = sum_j c_j a_j prod_{q<j} (1 - a_q)`` for colour,
depth and feature (the paper's Eq. 1), with ``a_j = min(0.99, alpha_j exp(-delta^T Sigma'^-1
delta / 2))``. The depth a splat contributes at pixel offset
``delta`` is its conditional mean ``z + Sigma_{z,uv} Sigma'^-1 delta``, so a slanted surface
renders as a slanted surface, not a staircase of flat discs; the order is by that per-pixel
depth. ``depth`` in the ``Render`` is the accumulated ``sum w_j z_j`` (divide by ``alpha``
for the expected depth). Vectorised numpy + scipy.sparse on the CPU: about 45 ms for 3,000
Gaussians at 160x120, 0.2-0.5 s for 10-20k Gaussians at 640x480.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from physgraph_core.interfaces import Render
from physgraph_core.types import Gaussians, Intrinsics


def _empty_render(K: Intrinsics, D: int) -> Render:
    H, W = K.height, K.width
    return Render(np.zeros((H, W), np.float32), np.zeros((H, W, 3), np.float32),
                  np.zeros((H, W, D), np.float32), np.zeros((H, W), np.float32))


def splat(g: Gaussians, K: Intrinsics, pose: np.ndarray, *, near: float = 0.01,
          eps2d: float = 0.3, max_radius: int = 64, chunk_pairs: int = 4_000_000) -> Render:
    """Front-to-back alpha compositing of the projected 2D Gaussians (EWA splatting).

    Gaussians are taken in order of their mean depth, in chunks of about ``chunk_pairs``
    (Gaussian, pixel) pairs; inside a chunk each pixel's splats are sorted by their
    per-pixel depth, and the transmittance carries over from chunk to chunk.
    """
    H, W, D = K.height, K.width, g.features.shape[1]
    out = _empty_render(K, D)
    if len(g) == 0:
        return out
    pose = np.asarray(pose, np.float64)
    Rcw = pose[:3, :3].T
    cam = (g.means.astype(np.float64) - pose[:3, 3]) @ Rcw.T
    z = cam[:, 2]
    keep = np.nonzero(z > near)[0]
    if len(keep) == 0:
        return out
    cam, z = cam[keep], z[keep]
    lim_x = 1.3 * max(K.cx + 0.5, W - 0.5 - K.cx) / K.fx
    lim_y = 1.3 * max(K.cy + 0.5, H - 0.5 - K.cy) / K.fy
    tx = np.clip(cam[:, 0] / z, -lim_x, lim_x)
    ty = np.clip(cam[:, 1] / z, -lim_y, lim_y)
    J = np.zeros((len(z), 2, 3))
    J[:, 0, 0] = K.fx / z
    J[:, 0, 2] = -K.fx * tx / z
    J[:, 1, 1] = K.fy / z
    J[:, 1, 2] = -K.fy * ty / z
    S = np.einsum("ij,njk,lk->nil", Rcw, g.covariances[keep].astype(np.float64), Rcw)
    S2 = np.einsum("nij,njk,nlk->nil", J, S, J)
    a, b, c = S2[:, 0, 0] + eps2d, S2[:, 0, 1], S2[:, 1, 1] + eps2d
    det = a * c - b * b
    # the 3-sigma ellipse's bounding box: half-widths 3 sqrt(Sigma'_xx), 3 sqrt(Sigma'_yy)
    rx = np.minimum(np.ceil(3.0 * np.sqrt(a)), max_radius).astype(np.int64)
    ry = np.minimum(np.ceil(3.0 * np.sqrt(c)), max_radius).astype(np.int64)
    u = K.fx * cam[:, 0] / z + K.cx
    v = K.fy * cam[:, 1] / z + K.cy
    ok = (det > 1e-12) & (u + rx >= 0) & (u - rx <= W - 1) & (v + ry >= 0) & (v - ry <= H - 1)
    sel = np.nonzero(ok)[0]
    if len(sel) == 0:
        return out
    sel = sel[np.argsort(z[sel], kind="stable")]  # near to far by mean depth
    inv_det = 1.0 / det[sel]
    conic = np.stack([c[sel] * inv_det, -b[sel] * inv_det, a[sel] * inv_det], axis=1)
    cz = np.einsum("nk,njk->nj", S[sel, 2, :], J[sel])  # Cov(z, uv)
    gain = np.stack([cz[:, 0] * conic[:, 0] + cz[:, 1] * conic[:, 1],
                     cz[:, 0] * conic[:, 1] + cz[:, 1] * conic[:, 2]], axis=1)
    u, v, z, rx, ry = u[sel], v[sel], z[sel], rx[sel], ry[sel]
    src = keep[sel]  # index into g of each splat
    opac = g.opacities[src].astype(np.float64)
    values = np.concatenate([g.colors[src], g.features[src]], axis=1).astype(np.float64)
    sizes = (2 * rx + 1) * (2 * ry + 1)
    chunk_of = (np.cumsum(sizes) - sizes) // chunk_pairs
    starts = np.r_[np.nonzero(np.r_[True, chunk_of[1:] != chunk_of[:-1]])[0], len(sel)]
    log_T = np.zeros(H * W)  # log transmittance per pixel so far
    depth = np.zeros(H * W)
    alpha_acc = np.zeros(H * W)
    accum = np.zeros((H * W, 3 + D))
    for start, stop in zip(starts[:-1], starts[1:]):
        ids = np.arange(start, stop)
        gi, pix, dx, dy = _splat_pairs(u[ids], v[ids], rx[ids], ry[ids], W, H)
        gi += start
        q = conic[gi]
        power = -0.5 * (q[:, 0] * dx * dx + 2.0 * q[:, 1] * dx * dy + q[:, 2] * dy * dy)
        live = power >= -4.5  # within 3 sigma
        alpha = np.minimum(0.99, opac[gi[live]] * np.exp(power[live]))
        keep_a = alpha >= 1.0 / 255.0
        gi, pix, alpha = gi[live][keep_a], pix[live][keep_a], alpha[keep_a]
        dx, dy = dx[live][keep_a], dy[live][keep_a]
        if len(gi) == 0:
            continue
        zp = np.maximum(z[gi] + gain[gi, 0] * dx + gain[gi, 1] * dy, near)
        order = np.lexsort((zp, pix))  # per pixel, near to far by the splat's own depth
        gi, pix, zp, alpha = gi[order], pix[order], zp[order], alpha[order]
        lt = np.log1p(-alpha)
        cum = np.cumsum(lt)
        first = np.r_[True, pix[1:] != pix[:-1]]
        base = np.maximum.accumulate(np.where(first, np.arange(len(pix)), 0))
        before = cum - lt - (cum[base] - lt[base])  # exclusive prefix within the pixel
        w = alpha * np.exp(log_T[pix] + before)
        depth += np.bincount(pix, w * zp, H * W)
        alpha_acc += np.bincount(pix, w, H * W)
        accum += sparse.csr_matrix((w, (pix, gi - start)), shape=(H * W, stop - start)) \
            @ values[start:stop]
        log_T += np.bincount(pix, lt, H * W)
    return Render(
        depth.reshape(H, W).astype(np.float32),
        np.clip(accum[:, :3], 0.0, 1.0).reshape(H, W, 3).astype(np.float32),
        accum[:, 3:].reshape(H, W, D).astype(np.float32),
        np.clip(alpha_acc, 0.0, 1.0).reshape(H, W).astype(np.float32),
    )


def _splat_pairs(u: np.ndarray, v: np.ndarray, rx: np.ndarray, ry: np.ndarray, W: int, H: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(splat, pixel) pairs of each splat's box inside the image: ids, pixel, dx, dy."""
    sx, sy = 2 * rx + 1, 2 * ry + 1
    n = sx * sy
    gi = np.repeat(np.arange(len(u)), n)
    local = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    px = (np.round(u).astype(np.int64) - rx)[gi] + local % sx[gi]
    py = (np.round(v).astype(np.int64) - ry)[gi] + local // sx[gi]
    inside = (px >= 0) & (px < W) & (py >= 0) & (py < H)
    gi, px, py = gi[inside], px[inside], py[inside]
    return gi, py * W + px, px - u[gi], py - v[gi]
