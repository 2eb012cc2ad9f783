"""Seeded textures: procedural kinds, shipped images, box projection and lookup."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from physgraph_bench.synth.textures import (
    PROCEDURAL_KINDS, Texture, TextureLibrary, all_image_sources, glb_texture_images,
    image_texture_files, planar_uv, procedural_texture, sample,
)

DATA = Path(os.environ.get("PHYSGRAPH_DATA", ""))
needs_data = pytest.mark.skipif(
    not (DATA / "metaworld_objects").is_dir() or not (DATA / "habitat_articulated").is_dir(),
    reason=f"shared data folder absent (PHYSGRAPH_DATA={DATA})")

SIZE = 64


@pytest.mark.parametrize("kind", PROCEDURAL_KINDS)
def test_procedural_is_seeded(kind: str) -> None:
    a = procedural_texture(kind, np.random.default_rng(7), SIZE)
    b = procedural_texture(kind, np.random.default_rng(7), SIZE)
    c = procedural_texture(kind, np.random.default_rng(8), SIZE)
    assert a.shape == (SIZE, SIZE, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.std() > 2.0, "a texture, not a flat colour"


def test_procedural_kinds_differ() -> None:
    imgs = {k: procedural_texture(k, np.random.default_rng(0), SIZE).astype(float)
            for k in PROCEDURAL_KINDS}
    for i, a in enumerate(PROCEDURAL_KINDS):
        for b in PROCEDURAL_KINDS[i + 1:]:
            assert np.abs(imgs[a] - imgs[b]).mean() > 5.0, (a, b)
    # Stripes are constant along one image axis; plaster noise is not.
    s = imgs["stripes"]
    assert min(s.std(axis=0).mean(), s.std(axis=1).mean()) < s.std()
    n = imgs["noise"]
    assert min(n.std(axis=0).mean(), n.std(axis=1).mean()) > 0.3 * n.std()


def _seam_and_inner(img: np.ndarray, axis: int) -> tuple[float, np.ndarray]:
    """Mean jump across the wrap-around seam, and mean jumps between inner neighbours."""
    other = tuple(i for i in range(3) if i != axis)
    inner = np.abs(np.diff(img, axis=axis)).mean(axis=other)
    seam = np.abs(np.take(img, 0, axis=axis) - np.take(img, -1, axis=axis)).mean()
    return float(seam), inner


def test_textures_wrap_seamlessly() -> None:
    """The jump across the seam is like one between inner neighbours (a crop of the same
    texture, which does not wrap, fails this)."""
    noise = procedural_texture("noise", np.random.default_rng(3), 128).astype(float)
    for axis in (0, 1):
        seam, inner = _seam_and_inner(noise, axis)
        assert seam <= 3 * np.median(inner) + 1.0, (axis, seam, np.median(inner))
        seam, inner = _seam_and_inner(noise[:64, :64], axis)
        assert seam > 3 * np.median(inner) + 1.0, "the check must catch a non-wrapping image"
    for s in range(4):
        wood = procedural_texture("wood", np.random.default_rng(s), 128).astype(float)
        seam, inner = _seam_and_inner(wood, 1)  # along the grain
        assert seam <= 3 * np.median(inner) + 1.0
        seam, inner = _seam_and_inner(wood, 0)  # across: plank seams may fall on row 0
        assert seam <= inner.max() + 1.0


def test_unknown_kind_raises() -> None:
    with pytest.raises(ValueError):
        procedural_texture("marble", np.random.default_rng(0))


def test_planar_uv_picks_dominant_axis() -> None:
    p = np.array([[1.0, 2.0, 3.0]] * 6)
    n = np.array([[0.9, 0.3, 0.1], [-0.9, 0.1, 0.3], [0.2, 0.8, -0.1],
                  [0.1, -0.7, 0.2], [0.1, 0.2, 0.95], [0.0, 0.3, -0.9]])
    uv = planar_uv(p, n)
    expected = [[2, 3], [-2, 3], [-1, 3], [1, 3], [1, 2], [1, -2]]
    np.testing.assert_allclose(uv, expected)


def test_planar_uv_moves_with_the_face() -> None:
    """On a wall (normal -y), moving along x and z moves (u, v); moving along y does not."""
    n = np.tile([0.0, -1.0, 0.0], (3, 1))
    p = np.array([[0.0, 1.0, 0.0], [0.5, 1.0, 0.0], [0.0, 7.0, 0.25]])
    uv = planar_uv(p, n)
    np.testing.assert_allclose(uv[1] - uv[0], [0.5, 0.0])
    np.testing.assert_allclose(uv[2] - uv[0], [0.0, 0.25])
    with pytest.raises(ValueError):
        planar_uv(p, n[:2])


def test_sample_wraps_and_interpolates() -> None:
    img = np.zeros((4, 4, 3), dtype=np.uint8)
    img[1, 2] = (255, 0, 0)
    img[3, 0] = (0, 255, 0)
    tex = Texture(img, tile_m=2.0, name="test")
    # Texel (row 1, col 2) centre is at s = 2.5/4, t = 1 - 1.5/4 of a 2 m repeat.
    centre = np.array([[2.5 / 4 * 2.0, (1 - 1.5 / 4) * 2.0]])
    np.testing.assert_allclose(sample(tex, centre), [[1.0, 0.0, 0.0]], atol=1e-6)
    # Whole repeats away (either sign) give the same colour.
    shifted = centre + np.array([[2.0 * 3, -2.0 * 5]])
    np.testing.assert_allclose(sample(tex, shifted), sample(tex, centre), atol=1e-5)
    # t = 0 is half-way between the bottom row 3 and its wrap-around neighbour, row 0.
    between = np.array([[0.5 / 4 * 2.0, 0.0]])
    np.testing.assert_allclose(sample(tex, between), [[0.0, 0.5, 0.0]], atol=1e-6)
    # Half-way across the u seam: column 3 (black) and column 0 of row 3 (green).
    seam = np.array([[0.0, 0.5 / 4 * 2.0]])
    np.testing.assert_allclose(sample(tex, seam), [[0.0, 0.5, 0.0]], atol=1e-6)
    out = sample(tex, np.zeros((2, 5, 2)))
    assert out.shape == (2, 5, 3) and out.dtype == np.float32


def test_sample_image_stands_upright() -> None:
    """Image row 0 is the top: on a wall (v = z up) it is seen higher up than the last row."""
    img = np.zeros((4, 4, 3), dtype=np.uint8)
    img[:2] = (255, 0, 0)  # top half red
    img[2:] = (0, 0, 255)  # bottom half blue
    tex = Texture(img, tile_m=1.0, name="updown")
    wall = planar_uv(np.array([[0.5, 1.0, 0.75], [0.5, 1.0, 0.25]]), np.tile([0, -1.0, 0], (2, 1)))
    np.testing.assert_allclose(sample(tex, wall), [[1, 0, 0], [0, 0, 1]], atol=1e-6)


def test_library_without_data_is_procedural() -> None:
    lib = TextureLibrary(None)
    assert lib.sources == []
    for surface in ("floor", "wall", "furniture"):
        t1 = lib.draw(np.random.default_rng(1), surface)
        t2 = lib.draw(np.random.default_rng(1), surface)
        assert t1.name == t2.name and np.array_equal(t1.image, t2.image)
        assert t1.name.split("#")[0] in PROCEDURAL_KINDS
        assert 0.2 <= t1.tile_m <= 1.6
    with pytest.raises(ValueError):
        lib.draw(np.random.default_rng(0), "ceiling")


def test_library_surface_preferences() -> None:
    lib = TextureLibrary(None, size=16)
    rng = np.random.default_rng(0)
    floor = [lib.draw(rng, "floor").name.split("#")[0] for _ in range(40)]
    wall = [lib.draw(rng, "wall").name.split("#")[0] for _ in range(40)]
    assert "stripes" not in floor and "wood" not in wall
    assert floor.count("tiles") + floor.count("wood") > 20
    assert wall.count("noise") + wall.count("stripes") > 20


@needs_data
def test_metaworld_texture_files() -> None:
    files = image_texture_files(DATA)
    names = [f.name for f in files]
    assert names == sorted(names) and "wood1.png" in names and "brick1.png" in names
    lib = TextureLibrary(DATA, ["wood1.png", "metaworld:metal.png"])
    assert lib.sources == ["metaworld:metal.png", "metaworld:wood1.png"]
    for src in lib.sources:
        img = lib.image(src)
        assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
        assert max(img.shape[:2]) <= 512
        assert not img.flags.writeable, "cached images are shared: read-only"
    assert lib.image("metaworld:wood1.png") is lib.image("metaworld:wood1.png")


@needs_data
def test_glb_texture_images() -> None:
    imgs = glb_texture_images(DATA, ["fridge"])
    names = [n for n, _ in imgs]
    assert names == ["habitat:fridge/body.glb", "habitat:fridge/bottom_door.glb",
                     "habitat:fridge/top_door.glb"]
    for _, img in imgs:
        assert img.shape == (512, 512, 3) and img.dtype == np.uint8 and img.std() > 5
    with pytest.raises(FileNotFoundError):
        glb_texture_images(DATA, ["no_such_asset"])


@needs_data
def test_library_image_sources_are_restricted() -> None:
    train = TextureLibrary(DATA, ["wood2.png", "habitat:cabinet"], p_image=1.0)
    held = TextureLibrary(DATA, ["wood4.png", "plaster1.png"], p_image=1.0)
    assert train.sources == ["habitat:cabinet/cabinet.glb", "habitat:cabinet/door.glb",
                             "metaworld:wood2.png"]
    rng = np.random.default_rng(0)
    drawn = {train.draw(rng, "furniture").name for _ in range(30)}
    assert drawn <= set(train.sources) and len(drawn) >= 2
    assert {held.draw(rng, "wall").name for _ in range(10)} == {"metaworld:plaster1.png"}
    # No image suits a wall in the training set: procedural instead.
    assert train.draw(rng, "wall").name.split("#")[0] in PROCEDURAL_KINDS
    with pytest.raises(ValueError):
        TextureLibrary(DATA, ["nonexistent.png"])
    assert TextureLibrary(DATA).sources == [], "no images named: procedural only"
    everything = all_image_sources(DATA)
    assert len(everything) == len(image_texture_files(DATA)) + 15  # 15 habitat GLBs
    assert TextureLibrary(DATA, everything).sources == everything
    assert set(everything) >= set(train.sources) | set(held.sources)


@needs_data
def test_library_weighs_asset_folders_as_one() -> None:
    """A habitat asset's GLBs share one atlas: its five drawer/counter GLBs together are
    drawn about as often as one Meta-World image, not five times as often."""
    lib = TextureLibrary(DATA, ["habitat:kitchen_counter", "wood2.png"], p_image=1.0)
    assert len(lib.sources) == 6
    rng = np.random.default_rng(0)
    names = [lib.draw(rng, "furniture").name for _ in range(80)]
    share = names.count("metaworld:wood2.png") / len(names)
    assert 0.3 < share < 0.7, share
