"""Seeded surface textures for domain randomisation, and the box projection both renderers
use to put them on meshes.

A detector trained on flat-shaded renders learns colours, not shapes; randomised wood,
plaster, tiles, stripes and the real texture images of the shared data (Meta-World's
texture PNGs, the base-colour images embedded in the habitat GLBs) break that shortcut.
Textures are plain arrays with a metric repeat length (``tile_m``): the open3d ray caster
samples them at hit points with ``planar_uv`` + ``sample``, the MuJoCo renderer turns
``planar_uv(...) / tile_m`` into mesh texcoords, so both texture a scene identically.
Procedural images wrap around seamlessly; a ``TextureLibrary`` restricted to named image
sources lets a held-out suite and a training suite use disjoint real images.
"""

from __future__ import annotations

import colorsys
import hashlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

PROCEDURAL_KINDS: tuple[str, ...] = ("wood", "noise", "tiles", "stripes")
SURFACES: tuple[str, ...] = ("furniture", "floor", "wall")
MAX_IMAGE_SIDE = 512

_METAWORLD_REL = Path("metaworld_objects") / "textures"
_HABITAT_REL = Path("habitat_articulated")
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")

# Procedural kind weights per surface (renormalised over the kinds a library allows).
_KIND_WEIGHTS: dict[str, dict[str, float]] = {
    "floor": {"tiles": 0.45, "wood": 0.4, "noise": 0.15, "stripes": 0.0},
    "wall": {"noise": 0.55, "stripes": 0.3, "tiles": 0.15, "wood": 0.0},
    "furniture": {"wood": 0.55, "noise": 0.3, "stripes": 0.1, "tiles": 0.05},
}
# Metres one image repeat spans, per surface (uniform draw).
_TILE_M: dict[str, tuple[float, float]] = {
    "floor": (0.5, 1.2), "wall": (0.6, 1.5), "furniture": (0.25, 0.8),
}
# Image-name keywords -> the surfaces such an image suits (no keyword: every surface).
_IMAGE_SURFACES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("brick", ("wall",)),
    ("plaster", ("wall",)),
    ("floor", ("floor",)),
    ("tile", ("floor", "wall")),
    ("wood", ("floor", "furniture")),
    ("metal", ("furniture",)),
)
# Known real-world repeat of a few shipped images (metres), overriding the surface range.
_IMAGE_TILE_M: dict[str, tuple[float, float]] = {
    "metaworld:brick1.png": (1.0, 1.6),  # about 19 brick courses per image
    "metaworld:floor2.png": (0.8, 1.4),  # 2 x 2 floor tiles per image
}


@dataclass(frozen=True, eq=False)
class Texture:
    """An RGB texture image and the metres one repeat of it spans on a surface.

    ``eq=False``: compared and hashed by identity (an array field has no value hash).
    """

    image: np.ndarray  # (H, W, 3) uint8 RGB, row 0 the top (texcoord t = 1)
    tile_m: float  # metres one image repeat spans
    name: str  # where it came from: "wood#123" (kind#seed) or "metaworld:wood1.png"


# --------------------------------------------------------------------------- procedural


def _smoothstep(t: np.ndarray) -> np.ndarray:
    return t * t * (3.0 - 2.0 * t)


def _value_noise(rng: np.random.Generator, size: int, cells: tuple[int, int]) -> np.ndarray:
    """(size, size) value noise in [0, 1] on a periodic (cy, cx) lattice: wraps around."""
    cy, cx = max(1, min(int(cells[0]), size)), max(1, min(int(cells[1]), size))
    lat = rng.random((cy, cx))
    axes = []
    for c in (cy, cx):
        t = np.arange(size) * (c / size)
        i0 = np.floor(t).astype(np.int64) % c
        axes.append((i0, (i0 + 1) % c, _smoothstep(t - np.floor(t))))
    (y0, y1, fy), (x0, x1, fx) = axes
    fx = fx[None, :]
    top = lat[np.ix_(y0, x0)] * (1 - fx) + lat[np.ix_(y0, x1)] * fx
    bot = lat[np.ix_(y1, x0)] * (1 - fx) + lat[np.ix_(y1, x1)] * fx
    return top * (1 - fy)[:, None] + bot * fy[:, None]


def _fbm(rng: np.random.Generator, size: int, cells: tuple[int, int], octaves: int,
         persistence: float = 0.5) -> np.ndarray:
    """Multi-octave periodic value noise in [0, 1] (cells double per octave)."""
    out = np.zeros((size, size))
    amp, total = 1.0, 0.0
    for o in range(octaves):
        out += amp * _value_noise(rng, size, (cells[0] * 2 ** o, cells[1] * 2 ** o))
        total += amp
        amp *= persistence
    return out / total


def _hsv(h: float, s: float, v: float) -> np.ndarray:
    return np.array(colorsys.hsv_to_rgb(h % 1.0, float(np.clip(s, 0, 1)),
                                        float(np.clip(v, 0, 1))))


def _wood(rng: np.random.Generator, size: int) -> np.ndarray:
    """Grain along x: warped growth rings (dark latewood bands), fibre streaks, and
    sometimes plank rows with their own tone."""
    light = _hsv(rng.uniform(0.04, 0.11), rng.uniform(0.35, 0.7), rng.uniform(0.55, 0.9))
    dark = light * rng.uniform(0.4, 0.7)
    rings = int(rng.integers(6, 25))
    warp = _fbm(rng, size, (int(rng.integers(2, 5)), int(rng.integers(1, 3))), 3)
    fibre = _fbm(rng, size, (max(4, size // 4), int(rng.integers(1, 4))), 3, 0.6)
    y = np.arange(size)[:, None] / size
    phase = rings * y + rng.uniform(0.3, 1.2) * warp + rng.uniform()
    ring = (phase - np.floor(phase)) ** rng.uniform(1.5, 4.0)
    t = np.clip(0.55 * ring + 0.9 * (fibre - 0.5) + 0.2, 0.0, 1.0)
    img = light * (1 - t[..., None]) + dark * t[..., None]
    if rng.uniform() < 0.5:  # plank rows, periodic: an integer count per image
        planks = int(rng.integers(2, 7))
        row = (np.arange(size) * planks) // size
        tone = rng.uniform(0.85, 1.15, planks)
        img = img * tone[row][:, None, None]
        seam = ((np.arange(size) * planks) % size) < max(1, size // 128) * planks
        img[seam] *= 0.55
    return img


def _noise(rng: np.random.Generator, size: int) -> np.ndarray:
    """Plaster: a pale, faintly tinted base modulated by multi-octave noise and grain."""
    base = _hsv(rng.uniform(0, 1), rng.uniform(0.0, 0.25), rng.uniform(0.6, 0.92))
    n = _fbm(rng, size, (4, 4), 5, persistence=0.55)
    fine = _fbm(rng, size, (max(4, size // 8),) * 2, 2)
    shade = 1 + rng.uniform(0.15, 0.45) * (n - 0.5) + 0.1 * (fine - 0.5)
    return base * shade[..., None]


def _tiles(rng: np.random.Generator, size: int) -> np.ndarray:
    """A grid of n x n tiles with grout lines: uniform, checker or mixed colours, some in
    running bond (every other row shifted by half a tile)."""
    scheme = ("uniform", "checker", "mixed")[int(rng.integers(0, 3))]
    n = int(rng.integers(2, 9))
    bond = rng.uniform() < 0.3
    if scheme == "checker" or bond:
        n += n % 2  # an even count keeps the checker and the bond periodic
    palette = [_hsv(rng.uniform(), rng.uniform(0.0, 0.6), rng.uniform(0.35, 0.95))
               for _ in range(3)]
    rows = np.arange(size) * n / size
    r = np.floor(rows).astype(np.int64)
    shift = np.where(bond & (r % 2 == 1), size / (2 * n), 0.0)
    cols = ((np.arange(size)[None, :] + shift[:, None]) % size) * n / size
    c = np.floor(cols).astype(np.int64) % n
    if scheme == "uniform":
        cid = np.zeros((n, n), dtype=np.int64)
    elif scheme == "checker":
        cid = (np.arange(n)[:, None] + np.arange(n)[None, :]) % 2
    else:
        cid = rng.integers(0, 3, (n, n))
    tone = rng.uniform(0.92, 1.08, (n, n))
    colors = np.stack(palette)[cid] * tone[..., None]  # (n, n, 3)
    img = colors[r[:, None], c]
    img = img * (1 + 0.12 * (_fbm(rng, size, (8, 8), 3) - 0.5))[..., None]
    g = rng.uniform(0.03, 0.08)
    grout = ((rows - r)[:, None] < g) | ((cols - np.floor(cols)) < g)
    grout_color = _hsv(rng.uniform(), rng.uniform(0, 0.15),
                       rng.uniform(0.2, 0.35) if rng.uniform() < 0.5 else rng.uniform(0.7, 0.9))
    img[grout] = grout_color
    return img


def _stripes(rng: np.random.Generator, size: int) -> np.ndarray:
    """Stripes of seeded widths (summing to one image) in 2-3 alternating colours."""
    m = int(rng.integers(3, 13))
    k = int(rng.integers(2, 4))
    palette = np.stack([_hsv(rng.uniform(), rng.uniform(0.1, 0.7), rng.uniform(0.35, 0.95))
                        for _ in range(k)])
    widths = rng.uniform(0.3, 1.0, m)
    edges = np.cumsum(widths) / widths.sum() * size
    idx = np.minimum(np.searchsorted(edges, np.arange(size) + 0.5), m - 1)
    colors = palette[np.arange(m) % k] * rng.uniform(0.95, 1.05, (m, 1))
    line = colors[idx]  # (size, 3)
    img = np.broadcast_to(line[None, :, :], (size, size, 3)).copy()
    if rng.uniform() < 0.5:
        img = img.transpose(1, 0, 2).copy()  # horizontal stripes
    img *= (1 + 0.08 * (_fbm(rng, size, (16, 16), 2) - 0.5))[..., None]
    return img


_GENERATORS = {"wood": _wood, "noise": _noise, "tiles": _tiles, "stripes": _stripes}


def procedural_texture(kind: str, rng: np.random.Generator, size: int = 256) -> np.ndarray:
    """A (size, size, 3) uint8 RGB texture of ``kind`` ("wood", "noise", "tiles",
    "stripes"), a pure function of the rng state; wraps around seamlessly."""
    gen = _GENERATORS.get(kind)
    if gen is None:
        raise ValueError(f"unknown texture kind {kind!r}; expected one of {PROCEDURAL_KINDS}")
    if size < 8:
        raise ValueError(f"texture size must be at least 8 px, got {size}")
    img = gen(rng, int(size))
    return (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


# --------------------------------------------------------------------------- images


def _downscale(img: np.ndarray, max_side: int) -> np.ndarray:
    h, w = img.shape[:2]
    s = max(h, w)
    if s > max_side:
        f = max_side / s
        img = cv2.resize(img, (max(1, round(w * f)), max(1, round(h * f))),
                         interpolation=cv2.INTER_AREA)
    return img


def _frozen_rgb(pil_image, max_side: int) -> np.ndarray:
    """A read-only (H, W, 3) uint8 array of a PIL image (alpha dropped), downscaled."""
    arr = np.ascontiguousarray(_downscale(np.asarray(pil_image.convert("RGB")), max_side))
    arr.setflags(write=False)
    return arr


@lru_cache(maxsize=64)
def _load_image(path: str, max_side: int = MAX_IMAGE_SIDE) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return _frozen_rgb(im, max_side)


@lru_cache(maxsize=64)
def _load_glb_images(path: str, max_side: int = MAX_IMAGE_SIDE) -> tuple[np.ndarray, ...]:
    """The distinct base-colour texture images of one GLB, in geometry-name order."""
    import trimesh

    scene = trimesh.load(path, force="scene")
    out: list[np.ndarray] = []
    seen: set[str] = set()
    for name in sorted(scene.geometry):
        material = getattr(getattr(scene.geometry[name], "visual", None), "material", None)
        tex = getattr(material, "baseColorTexture", None)
        if tex is None:
            tex = getattr(material, "image", None)  # SimpleMaterial
        if tex is None:
            continue
        arr = _frozen_rgb(tex, max_side)
        digest = hashlib.sha1(arr.tobytes()).hexdigest()
        if digest not in seen:
            seen.add(digest)
            out.append(arr)
    return tuple(out)


def image_texture_files(data_dir: Path | str) -> list[Path]:
    """The texture images shipped in ``data_dir/metaworld_objects/textures``, sorted
    ([] when the folder is absent)."""
    folder = Path(data_dir) / _METAWORLD_REL
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in _IMAGE_SUFFIXES)


def glb_files(data_dir: Path | str) -> list[Path]:
    """Every GLB mesh under ``data_dir/habitat_articulated``, sorted."""
    folder = Path(data_dir) / _HABITAT_REL
    return sorted(folder.rglob("*.glb")) if folder.is_dir() else []


def _resolve_glbs(data_dir: Path, assets: Sequence[str] | None) -> list[Path]:
    root = data_dir / _HABITAT_REL
    if assets is None:
        return glb_files(data_dir)
    out: list[Path] = []
    for a in assets:
        a = a.removeprefix("habitat:")
        p = root / a
        if p.is_dir():
            out.extend(sorted(p.rglob("*.glb")))
        elif p.is_file() and p.suffix.lower() == ".glb":
            out.append(p)
        else:
            raise FileNotFoundError(f"no habitat GLB or asset folder {a!r} under {root}")
    return sorted(set(out))


def glb_texture_images(data_dir: Path | str, assets: Sequence[str] | None = None,
                       max_side: int = MAX_IMAGE_SIDE) -> list[tuple[str, np.ndarray]]:
    """The embedded base-colour images of habitat GLBs as ``(name, image)`` pairs, sorted
    by GLB path; images read-only uint8 RGB, at most ``max_side`` px on a side.

    ``assets`` names GLBs (``"fridge/body.glb"``) or asset folders (``"fridge"``) relative
    to ``habitat_articulated``; None: all. ``name`` is ``"habitat:<rel path>"``, with
    ``"#i"`` appended only when one GLB holds several distinct images. These images are
    UV atlases of the whole asset, not tileable material swatches.
    """
    data_dir = Path(data_dir)
    root = data_dir / _HABITAT_REL
    out: list[tuple[str, np.ndarray]] = []
    for p in _resolve_glbs(data_dir, assets):
        images = _load_glb_images(str(p), max_side)
        rel = p.relative_to(root).as_posix()
        for i, img in enumerate(images):
            out.append((f"habitat:{rel}" + (f"#{i}" if len(images) > 1 else ""), img))
    return out


# --------------------------------------------------------------------------- library


def _image_surfaces(name: str) -> tuple[str, ...]:
    if name.startswith("habitat:"):
        return ("furniture",)
    base = name.split(":", 1)[-1].lower()
    for key, surfaces in _IMAGE_SURFACES:
        if key in base:
            return surfaces
    return SURFACES


class TextureLibrary:
    """Draws a seeded texture for a surface: procedural, or one of the allowed images.

    ``images`` names the image sources it may use: Meta-World files (``"wood1.png"`` or
    ``"metaworld:wood1.png"``) and habitat GLBs or asset folders (``"fridge/body.glb"``,
    ``"habitat:fridge"``); None or ``[]``: procedural only (``all_image_sources`` names
    every one). Without a data folder it is procedural only. Images load lazily.
    """

    def __init__(self, data_dir: Path | str | None = None,
                 images: Sequence[str] | None = None, *,
                 kinds: Sequence[str] = PROCEDURAL_KINDS, p_image: float = 0.4,
                 size: int = 256) -> None:
        bad = [k for k in kinds if k not in PROCEDURAL_KINDS]
        if bad or not kinds:
            raise ValueError(f"kinds must be a non-empty subset of {PROCEDURAL_KINDS}: {kinds}")
        if not 0.0 <= p_image <= 1.0:
            raise ValueError(f"p_image must be in [0, 1], got {p_image}")
        self.kinds = tuple(kinds)
        self.p_image = float(p_image)
        self.size = int(size)
        self.data_dir = None if data_dir is None else Path(data_dir)
        self._files: dict[str, Path] = {}  # source name -> metaworld image path
        self._glbs: dict[str, Path] = {}  # source name -> GLB path
        if self.data_dir is not None and self.data_dir.is_dir():
            self._select(images)

    def _select(self, images: Sequence[str] | None) -> None:
        assert self.data_dir is not None
        if not images:
            return
        files = {f"metaworld:{p.name}": p for p in image_texture_files(self.data_dir)}
        root = self.data_dir / _HABITAT_REL
        glbs = {f"habitat:{p.relative_to(root).as_posix()}": p
                for p in glb_files(self.data_dir)}
        for want in images:
            key = want if ":" in want else (
                f"habitat:{want}" if want.endswith(".glb") or (root / want).is_dir()
                else f"metaworld:{want}")
            if key in files:
                self._files[key] = files[key]
                continue
            folder = key.removeprefix("habitat:").rstrip("/") + "/"
            hits = {k: p for k, p in glbs.items()
                    if k == key or k.removeprefix("habitat:").startswith(folder)}
            if not key.startswith("habitat:") or not hits:
                raise ValueError(f"unknown texture image source {want!r}; available: "
                                 f"{sorted(files) + sorted(glbs)}")
            self._glbs.update(hits)

    @property
    def sources(self) -> list[str]:
        """The image sources this library may draw from, sorted."""
        return sorted([*self._files, *self._glbs])

    def _images_for(self, surface: str) -> list[str]:
        return [s for s in self.sources if surface in _image_surfaces(s)]

    def _families(self, surface: str) -> list[list[str]]:
        """The sources suiting ``surface``, grouped so each family is equally likely: one
        per Meta-World file, one per habitat asset folder (its GLBs share one atlas)."""
        groups: dict[str, list[str]] = {}
        for s in self._images_for(surface):
            key = s.rsplit("/", 1)[0] if s.startswith("habitat:") else s
            groups.setdefault(key, []).append(s)
        return [groups[k] for k in sorted(groups)]

    def image(self, source: str) -> np.ndarray:
        """The (read-only, cached) image of one allowed source; for a GLB with several
        distinct images, the first."""
        if source in self._files:
            return _load_image(str(self._files[source]))
        if source in self._glbs:
            imgs = _load_glb_images(str(self._glbs[source]))
            if imgs:
                return imgs[0]
            raise ValueError(f"{source} has no base-colour texture")
        raise KeyError(f"{source!r} is not one of this library's sources")

    def draw(self, rng: np.random.Generator, surface: str) -> Texture:
        """A texture for a "furniture", "floor" or "wall" surface: an allowed image with
        probability ``p_image`` (when one suits the surface; image families equally
        likely), else procedural, with a repeat length plausible for the surface."""
        if surface not in SURFACES:
            raise ValueError(f"unknown surface {surface!r}; expected one of {SURFACES}")
        families = self._families(surface)
        use_image = rng.uniform() < self.p_image
        if families and use_image:
            members = families[int(rng.integers(0, len(families)))]
            name = members[int(rng.integers(0, len(members)))]
            lo, hi = _IMAGE_TILE_M.get(name, _TILE_M[surface])
            return Texture(self.image(name), float(rng.uniform(lo, hi)), name)
        w = np.array([_KIND_WEIGHTS[surface][k] for k in self.kinds])
        if w.sum() <= 0:
            w = np.ones(len(self.kinds))
        kind = self.kinds[int(rng.choice(len(self.kinds), p=w / w.sum()))]
        seed = int(rng.integers(0, 2 ** 31))
        img = procedural_texture(kind, np.random.default_rng(seed), self.size)
        img.setflags(write=False)
        lo, hi = _TILE_M[surface]
        return Texture(img, float(rng.uniform(lo, hi)), f"{kind}#{seed}")


def all_image_sources(data_dir: Path | str | None) -> list[str]:
    """Every image source name in ``data_dir`` (Meta-World files, habitat GLBs), sorted."""
    if data_dir is None or not Path(data_dir).is_dir():
        return []
    root = Path(data_dir) / _HABITAT_REL
    return sorted([f"metaworld:{p.name}" for p in image_texture_files(data_dir)]
                  + [f"habitat:{p.relative_to(root).as_posix()}" for p in glb_files(data_dir)])


# --------------------------------------------------------------------------- mapping


def planar_uv(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Box (tri-planar) projection: (N, 2) texture coordinates in metres.

    Each point takes the two world coordinates across the dominant axis of its normal
    (z up), oriented so the texture is not mirrored seen from outside the face, with v
    up on vertical faces: +x: (y, z), -x: (-y, z), +y: (-x, z), -y: (x, z), +z: (x, y),
    -z: (x, -y). Ties pick the earlier axis (x before y before z).
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if p.shape != n.shape:
        raise ValueError(f"points {p.shape} and normals {n.shape} differ in shape")
    axis = np.argmax(np.abs(n), axis=1)
    pos = n[np.arange(len(n)), axis] >= 0
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    u = np.select([axis == 0, axis == 1], [np.where(pos, y, -y), np.where(pos, -x, x)], x)
    v = np.select([axis == 2], [np.where(pos, y, -y)], z)
    return np.stack([u, v], axis=1)


def sample(texture: Texture, uv_m: np.ndarray) -> np.ndarray:
    """Bilinear, wrap-around texture lookup: (..., 2) metres -> (..., 3) float32 RGB in
    [0, 1].

    Texcoords are ``(s, t) = uv_m / tile_m``; texel (row i, column j) has its centre at
    ``((j + 0.5) / W, 1 - (i + 0.5) / H)``: image row 0 is the top (t = 1), so an image
    stands upright on a wall (v up). That is OpenGL with the rows uploaded bottom-up
    (``image[::-1]``, as the MuJoCo renderer does).
    """
    uv = np.asarray(uv_m, dtype=np.float64)
    if uv.shape[-1] != 2:
        raise ValueError(f"uv_m must have a last axis of 2, got {uv.shape}")
    lead = uv.shape[:-1]
    uv = uv.reshape(-1, 2)
    img = texture.image
    h, w = img.shape[:2]
    x = uv[:, 0] / texture.tile_m * w - 0.5
    y = (1.0 - uv[:, 1] / texture.tile_m) * h - 0.5
    bad = ~(np.isfinite(x) & np.isfinite(y))
    x[bad], y[bad] = 0.0, 0.0
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.astype(np.int64) % w, y0.astype(np.int64) % h
    x1, y1 = (x0 + 1) % w, (y0 + 1) % h
    scale = 1.0 / 255.0 if img.dtype == np.uint8 else 1.0

    def px(yy: np.ndarray, xx: np.ndarray) -> np.ndarray:
        return img[yy, xx, :3].astype(np.float32) * np.float32(scale)

    fx, fy = fx.astype(np.float32), fy.astype(np.float32)
    out = ((px(y0, x0) * (1 - fx) + px(y0, x1) * fx) * (1 - fy)
           + (px(y1, x0) * (1 - fx) + px(y1, x1) * fx) * fy)
    return np.clip(out, 0.0, 1.0).reshape(*lead, 3)


__all__ = [
    "MAX_IMAGE_SIDE",
    "PROCEDURAL_KINDS",
    "SURFACES",
    "Texture",
    "TextureLibrary",
    "all_image_sources",
    "glb_files",
    "glb_texture_images",
    "image_texture_files",
    "planar_uv",
    "procedural_texture",
    "sample",
]
