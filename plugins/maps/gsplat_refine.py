"""Optional photometric refinement of lifted Gaussians with gsplat (CUDA only).

Refinement (the ``gaussian`` backend's ``refine=true``): the lifted Gaussians are optimised
photometrically against the detection's masked colour and depth with
``gsplat.rasterization`` on CUDA (Adam on means, log-scales, quaternions, opacity and
colour logits). It needs CUDA and the ``gsplat`` package; asking for it without them is a
``ConfigError`` (``gsplat_available(raise_why=True)``). torch and gsplat are imported only
when used.
"""

from __future__ import annotations

import importlib.util
from typing import TYPE_CHECKING

import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.types import Frame, Gaussians

from .gaussian_ops import symmetrised

if TYPE_CHECKING:
    from .gaussian import GaussianMapConfig


def gsplat_available(raise_why: bool = False) -> bool:
    """Whether ``gsplat`` and a CUDA device can run the photometric refinement."""
    why = None
    try:
        import torch
    except ImportError:
        why = "map.refine=true needs PyTorch with CUDA and the gsplat package: torch is missing"
    else:
        if not torch.cuda.is_available():
            why = ("map.refine=true needs a CUDA GPU (gsplat rasterises on CUDA only); "
                   "torch.cuda.is_available() is False: set map.refine=false")
        elif importlib.util.find_spec("gsplat") is None:
            why = "map.refine=true needs the gsplat package: pip install gsplat"
    if why and raise_why:
        raise ConfigError(why)
    return why is None


def refine_with_gsplat(g: Gaussians, frame: Frame, mask: np.ndarray,
                       cfg: GaussianMapConfig) -> Gaussians:
    """Optimise the lifted Gaussians against the masked frame with ``gsplat.rasterization``.

    The image is cropped to the mask's box (plus a margin) and rendered with
    ``render_mode="RGB+ED"``; the loss is ``L1(colour) + refine_depth_weight * L1(depth)``
    inside the mask plus a silhouette term ``BCE(alpha, mask)`` over the crop. Means,
    log-scales, quaternions (wxyz, gsplat's convention), opacity and colour logits are
    optimised with Adam; features are kept. Runs on CUDA only (see ``gsplat_available``).
    """
    import torch
    from gsplat import rasterization
    from scipy.spatial.transform import Rotation

    if len(g) == 0 or cfg.refine_iters == 0 or not mask.any():
        return g
    dev = torch.device("cuda")
    H, W = mask.shape
    ys, xs = np.nonzero(mask)
    m = 8
    x0, y0 = max(int(xs.min()) - m, 0), max(int(ys.min()) - m, 0)
    x1, y1 = min(int(xs.max()) + m + 1, W), min(int(ys.max()) + m + 1, H)
    K = frame.intrinsics.cropped(x0, y0, x1, y1)
    crop = (slice(y0, y1), slice(x0, x1))
    t_rgb = torch.tensor(frame.rgb[crop] / 255.0, dtype=torch.float32, device=dev)
    t_depth = torch.tensor(np.nan_to_num(frame.depth[crop]), dtype=torch.float32, device=dev)
    t_mask = torch.tensor(mask[crop], dtype=torch.bool, device=dev)

    vals, vecs = np.linalg.eigh(g.covariances.astype(np.float64))
    vecs[np.linalg.det(vecs) < 0, :, 0] *= -1.0  # proper rotations
    quat_xyzw = Rotation.from_matrix(vecs).as_quat()

    def param(x: np.ndarray) -> torch.Tensor:
        return torch.tensor(np.asarray(x, np.float32), device=dev, requires_grad=True)

    eps = 1e-4
    means = param(g.means)
    log_scales = param(0.5 * np.log(np.maximum(vals, 1e-12)))
    quats = param(quat_xyzw[:, [3, 0, 1, 2]])
    op = np.clip(g.opacities, eps, 1 - eps)
    op_logit = param(np.log(op / (1 - op)))
    col = np.clip(g.colors, eps, 1 - eps)
    col_logit = param(np.log(col / (1 - col)))
    viewmat = torch.tensor(np.linalg.inv(frame.pose), dtype=torch.float32, device=dev)[None]
    Ks = torch.tensor(K.matrix(), dtype=torch.float32, device=dev)[None]
    opt = torch.optim.Adam([means, log_scales, quats, op_logit, col_logit], lr=cfg.refine_lr)
    valid = t_mask & (t_depth > 0)
    for _ in range(cfg.refine_iters):
        out, alphas, _meta = rasterization(
            means, quats, torch.exp(log_scales), torch.sigmoid(op_logit),
            torch.sigmoid(col_logit), viewmat, Ks, K.width, K.height, render_mode="RGB+ED",
            packed=False)
        rgb, depth, alpha = out[0, ..., :3], out[0, ..., 3], alphas[0, ..., 0]
        loss = (rgb - t_rgb).abs()[t_mask].mean()
        if valid.any():
            loss = loss + cfg.refine_depth_weight * (depth - t_depth).abs()[valid].mean()
        loss = loss + 0.1 * torch.nn.functional.binary_cross_entropy(
            alpha.clamp(eps, 1 - eps), t_mask.float())
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        q = torch.nn.functional.normalize(quats, dim=1).cpu().numpy().astype(np.float64)
        Rm = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
        s2 = np.exp(2.0 * log_scales.cpu().numpy().astype(np.float64))
        covs = np.einsum("nij,nj,nkj->nik", Rm, s2, Rm)
        return Gaussians(
            means.cpu().numpy().astype(np.float32),
            symmetrised(covs),
            np.clip(torch.sigmoid(op_logit).cpu().numpy(), 0.0, cfg.max_opacity).astype(
                np.float32),
            torch.sigmoid(col_logit).cpu().numpy().astype(np.float32),
            g.features,
        )
