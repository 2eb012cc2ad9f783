"""The structured-light depth-sensor model: holes, noise, quantisation, reproducibility."""

from __future__ import annotations

import json

import numpy as np
import pytest

from physgraph_bench.synth.sensor import SensorModel

FX = 525.0
H, W = 60, 80


def _grey(value: float = 0.5) -> np.ndarray:
    return np.full((H, W, 3), int(value * 255), dtype=np.uint8)


def _step() -> np.ndarray:
    """A flat plane at 1.0 m on the left half, 2.0 m on the right (step at column 40)."""
    d = np.full((H, W), 1.0)
    d[:, W // 2:] = 2.0
    return d


def test_drops_at_depth_edge_keeps_flat_interior() -> None:
    m = SensorModel()
    out = m.apply(_step(), _grey(), FX, np.random.default_rng(0))
    band = out[:, W // 2 - 2: W // 2 + 2]
    assert (band == 0).mean() > 0.6
    interior = np.concatenate([out[:, 5:W // 2 - 4], out[:, W // 2 + 4:-5]], axis=1)
    assert (interior > 0).all()
    assert (out[:, : W // 2 - 2][out[:, : W // 2 - 2] > 0] < 1.1).all()
    # No edge on a plane, even a tilted one with a small slope per pixel.
    ramp = np.tile(np.linspace(1.0, 1.5, W), (H, 1))
    assert (m.edge_band(ramp) == 0).all()


def test_dark_drops_more_than_bright() -> None:
    m = SensorModel(edge_dropout=0.0)
    d = np.full((H, W), 1.5)
    dark = m.apply(d, _grey(0.03), FX, np.random.default_rng(1))
    dim = m.apply(d, _grey(0.10), FX, np.random.default_rng(1))
    bright = m.apply(d, _grey(0.6), FX, np.random.default_rng(1))
    assert (dark == 0).mean() > (dim == 0).mean() > (bright == 0).mean()
    assert (bright == 0).mean() == 0.0
    white = m.apply(d, _grey(1.0), FX, np.random.default_rng(1))
    assert (white == 0).mean() > 0.5, "saturated highlights lose depth"


def test_noise_grows_with_distance() -> None:
    m = SensorModel(disparity_step_px=0.0, edge_dropout=0.0)
    stds = []
    for z in (0.8, 2.0, 3.5):
        out = m.apply(np.full((H, W), z), _grey(), FX, np.random.default_rng(2))
        stds.append(out.std())
        assert abs(out.std() - m.sigma(z)) < 0.2 * m.sigma(z)
        assert abs(out.mean() - z) < 0.01
    assert stds[0] < stds[1] < stds[2]


def test_quantisation_steps_grow_with_depth() -> None:
    m = SensorModel(noise_a_m=0.0, noise_b_per_m=0.0, edge_dropout=0.0)
    steps = []
    for z0 in (1.0, 3.0):
        d = np.tile(np.linspace(z0, z0 + 0.15, W), (H, 1))
        levels = np.unique(m.apply(d, _grey(), FX, np.random.default_rng(0)))
        levels = levels[levels > 0]
        gap = np.median(np.diff(levels))
        steps.append(gap)
        assert gap == pytest.approx(float(m.depth_step(z0 + 0.075, FX)), rel=0.15)
    assert steps[1] > 5 * steps[0]


def test_range_holes_and_invalid_input() -> None:
    m = SensorModel()
    d = np.full((H, W), 2.0)
    d[:10] = 0.2
    d[10:20] = 8.0
    d[20:25] = np.nan
    d[25:30] = -1.0
    d_in = d.copy()
    rgb = _grey()
    out = m.apply(d, rgb, FX, np.random.default_rng(0))
    assert out.dtype == np.float32 and out.shape == (H, W)
    assert np.isfinite(out).all()
    assert (out[:30] == 0).all()
    np.testing.assert_array_equal(d, d_in)
    np.testing.assert_array_equal(rgb, _grey())


def test_same_seed_same_output() -> None:
    m = SensorModel()
    rng = np.random.default_rng(5)
    d = _step() + 0.1 * rng.random((H, W))
    rgb = (rng.random((H, W, 3)) * 255).astype(np.uint8)
    a = m.apply(d, rgb, FX, np.random.default_rng(9))
    b = m.apply(d, rgb, FX, np.random.default_rng(9))
    c = m.apply(d, rgb, FX, np.random.default_rng(10))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_json_round_trip_and_validation() -> None:
    m = SensorModel(baseline_m=0.05, max_depth=6.0, edge_band_px=1)
    data = json.loads(json.dumps(m.to_json()))
    assert SensorModel.from_json(data) == m
    assert SensorModel.from_json({}) == SensorModel()
    with pytest.raises(ValueError):
        SensorModel.from_json({"bogus": 1})
    with pytest.raises(ValueError):
        SensorModel(min_depth=3.0, max_depth=2.0)
    with pytest.raises(ValueError):
        SensorModel(edge_dropout=1.5)
