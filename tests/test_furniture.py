"""Tests of the procedural furniture library and its catalogue.

Overlap is tested with sampled points: points on each mesh's surface, pushed 0.1 mm into
that mesh, must lie outside every other mesh (a generalised winding number decides, as the
venv has no ray-casting backend for ``trimesh.contains``). If two solids overlap, some
boundary point of one lies inside the other, so this catches interpenetration as well as
one part swallowed by another.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import replace

import numpy as np
import pytest
import trimesh

from physgraph_bench.synth import furniture as F
from physgraph_bench.synth.assets import AssetSpec, JointSpec, PartSpec, box
from physgraph_bench.synth.materials import load_materials

SEEDS = (0, 1, 2, 3)
CATEGORIES = sorted(F.PROCEDURAL_ASSETS)
LABELS = {"body", "drawer", "door", "handle", "knob", "shelf", "top", "leg", "lid", "cap",
          "button"}
PUSH = 1e-4  # m: how far surface samples are pushed into their own mesh
N_SAMPLES = 48  # per mesh
MATERIALS = load_materials()


# --- geometry helpers ---------------------------------------------------------------------


def _winding(mesh: trimesh.Trimesh, pts: np.ndarray) -> np.ndarray:
    """Generalised winding number of ``mesh`` at ``pts`` (1 inside, 0 outside)."""
    tri = mesh.triangles
    out = np.zeros(len(pts))
    for s in range(0, len(pts), 256):
        p = pts[s:s + 256, None, :]
        a, b, c = tri[None, :, 0] - p, tri[None, :, 1] - p, tri[None, :, 2] - p
        la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
        det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("pfi,pfi->pf", a, b) * lc
               + np.einsum("pfi,pfi->pf", a, c) * lb + np.einsum("pfi,pfi->pf", b, c) * la)
        out[s:s + 256] = 2.0 * np.arctan2(det, den).sum(axis=1) / (4.0 * math.pi)
    return out


def _inside(mesh: trimesh.Trimesh, pts: np.ndarray) -> np.ndarray:
    lo, hi = mesh.bounds
    sel = np.all((pts > lo - 1e-9) & (pts < hi + 1e-9), axis=1)
    out = np.zeros(len(pts), dtype=bool)
    if sel.any():
        out[sel] = _winding(mesh, pts[sel]) > 0.5
    return out


def _apply(tf: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ tf[:3, :3].T + tf[:3, 3]


def _posed_bounds(mesh: trimesh.Trimesh, tf: np.ndarray) -> np.ndarray:
    lo, hi = mesh.bounds
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    w = _apply(tf, corners)
    return np.stack([w.min(axis=0), w.max(axis=0)])


class Sampled:
    """An asset with surface samples of every mesh, drawn once at the zero configuration."""

    def __init__(self, asset: AssetSpec) -> None:
        self.asset = asset
        self.items = []  # (part index, mesh, samples)
        for k, part in enumerate(asset.parts):
            for j, mesh in enumerate(part.meshes):
                pts, idx = trimesh.sample.sample_surface(mesh, N_SAMPLES, seed=97 * k + j)
                self.items.append((k, mesh, pts - PUSH * mesh.face_normals[idx]))

    def collisions(self, states: dict[int, float] | None = None,
                   movers: set[int] | None = None) -> list[tuple[str, str]]:
        """(part a, part b) label pairs where a sample of a lies inside a mesh of b, with
        the parts posed at ``states``; only pairs involving ``movers`` if given."""
        motions = self.asset.part_motions(states)
        inv = [np.linalg.inv(m) for m in motions]
        boxes = [_posed_bounds(mesh, motions[k]) for k, mesh, _ in self.items]
        hits = []
        for ia, (ka, _, pts) in enumerate(self.items):
            world = None
            for ib, (kb, mesh_b, _) in enumerate(self.items):
                if ia == ib or (movers is not None and ka not in movers and kb not in movers):
                    continue
                ba, bb = boxes[ia], boxes[ib]
                if not (np.all(ba[0] < bb[1] - 1e-7) and np.all(bb[0] < ba[1] - 1e-7)):
                    continue
                world = _apply(motions[ka], pts) if world is None else world
                if _inside(mesh_b, _apply(inv[kb], world)).any():
                    hits.append((f"{ka}:{self.asset.parts[ka].label}",
                                 f"{kb}:{self.asset.parts[kb].label}"))
        return hits


def _centroid(asset: AssetSpec, k: int, tf: np.ndarray) -> np.ndarray:
    meshes = asset.parts[k].meshes
    vols = np.array([m.volume for m in meshes])
    cents = np.array([_apply(tf, m.center_mass[None])[0] for m in meshes])
    return (vols[:, None] * cents).sum(axis=0) / vols.sum()


def _subtree(asset: AssetSpec, k: int) -> set[int]:
    """Part ``k`` and every part riding on it."""
    out = {k}
    changed = True
    while changed:
        changed = False
        for i, p in enumerate(asset.parts):
            if p.attached_to in out and i not in out:
                out.add(i)
                changed = True
    return out


# --- fixtures -----------------------------------------------------------------------------


_CACHE: dict[tuple[str, int], Sampled] = {}


def sampled(category: str, seed: int) -> Sampled:
    key = (category, seed)
    if key not in _CACHE:
        _CACHE[key] = Sampled(F.PROCEDURAL_ASSETS[category](np.random.default_rng(seed)))
    return _CACHE[key]


CASES = [(c, s) for c in CATEGORIES for s in SEEDS]


# --- the catalogue ------------------------------------------------------------------------


def test_catalogue_entries() -> None:
    assert set(F.PROCEDURAL_ASSETS) == set(F.CATEGORIES)
    assert {"cabinet", "drawer_cabinet", "sliding_cabinet", "shelf", "table", "mug", "bottle",
            "box", "microwave", "oven", "fridge"} <= set(F.PROCEDURAL_ASSETS)
    for name in F.PROCEDURAL_ASSETS:
        assert F.placement(name) in ("wall", "floor", "surface")
        assert isinstance(F.can_hold(name), bool)
    assert F.placement("table") == "floor" and F.placement("mug") == "surface"
    assert F.placement("shelf") == "wall" and F.can_hold("shelf") and not F.can_hold("mug")


@pytest.mark.parametrize("category,seed", CASES)
def test_asset_is_well_formed(category: str, seed: int) -> None:
    asset = sampled(category, seed).asset
    assert asset.label == category
    lo, hi = asset.bounds()
    assert abs(lo[2]) < 1e-9, "bottom at z = 0"
    body_lo, body_hi = np.min([m.bounds[0] for m in asset.parts[0].meshes], axis=0), np.max(
        [m.bounds[1] for m in asset.parts[0].meshes], axis=0)
    assert np.allclose((body_lo + body_hi)[:2], 0.0, atol=1e-6), "body centred in x/y"
    for k, part in enumerate(asset.parts):
        assert part.label in LABELS, part.label
        assert part.material in MATERIALS
        assert len(part.meshes) == len(part.colors) > 0
        assert all(0.0 <= c <= 1.0 for rgb in part.colors for c in rgb)
        for m in part.meshes:
            assert m.is_watertight and m.volume > 0, (k, part.label)
        if part.attached_to is not None:
            assert 0 <= part.attached_to < len(asset.parts) and part.attached_to != k
        if part.label in ("handle", "knob", "cap"):
            assert part.attached_to is not None, f"{part.label} rides on nothing"
        if part.joint is not None:
            j = part.joint
            assert np.isclose(np.linalg.norm(j.axis), 1.0)
            assert j.limits[0] <= 0.0 < j.limits[1]
            assert part.label in ("drawer", "door", "lid", "knob", "cap", "button")
    asset.part_motions()  # no attached_to cycles
    mass = asset.mass(MATERIALS)
    m_lo, m_hi = F.CATEGORIES[category].mass_kg
    assert m_lo <= mass <= m_hi, f"{category} seed {seed}: {mass:.2f} kg"


@pytest.mark.parametrize("category,seed", CASES)
def test_parts_do_not_overlap_closed_or_open(category: str, seed: int) -> None:
    s = sampled(category, seed)
    assert s.collisions() == []
    opened = {k: s.asset.parts[k].joint.limits[1] for k in s.asset.articulated()}
    assert s.collisions(opened) == [], "all joints at their upper limits"


@pytest.mark.parametrize("category,seed", CASES)
def test_opening_each_joint(category: str, seed: int) -> None:
    s = sampled(category, seed)
    asset = s.asset
    width = float(np.ptp(asset.bounds()[:, 0]))
    for k in asset.articulated():
        part = asset.parts[k]
        joint = part.joint
        states = {k: joint.limits[1]}
        motions = asset.part_motions(states)
        move = _centroid(asset, k, motions[k]) - _centroid(asset, k, np.eye(4))
        label = part.label
        if label == "drawer":
            assert np.allclose(joint.axis, (0.0, -1.0, 0.0))
            assert move[1] < -0.5 * joint.limits[1] + 1e-9 and joint.limits[1] > 0.1
        elif label == "door" and joint.type == "prismatic":  # sliding door: along x
            assert abs(move[1]) < 1e-9 and abs(move[2]) < 1e-9 and abs(move[0]) > 0.2 * width
        elif label == "door" and abs(joint.axis[2]) > 0.99:  # side hinge
            assert move[1] < -0.05 and abs(move[2]) < 1e-9
        elif label == "door":  # bottom hinge (oven): down and out
            assert abs(joint.axis[0]) > 0.99 and move[1] < -0.05 and move[2] < -0.05
        elif label == "lid":
            assert move[2] > 0.01
        elif label in ("knob", "cap"):
            assert np.linalg.norm(move) < 2e-3, "turns in place"
        else:
            pytest.fail(f"unexpected moving part {label}")
        # The moving subtree hits nothing at the upper limit; riders follow their parent.
        movers = _subtree(asset, k)
        assert s.collisions(states, movers) == [], (k, label)
        for i in movers - {k}:
            own = asset.parts[i].joint
            expect = motions[asset.parts[i].attached_to] @ (
                np.eye(4) if own is None else own.motion(0.0))
            assert np.allclose(motions[i], expect)
            if asset.parts[i].label == "handle":
                assert np.allclose(motions[i], motions[k])


@pytest.mark.parametrize("category,seed", CASES)
def test_cavities_are_free_and_supported(category: str, seed: int) -> None:
    asset = sampled(category, seed).asset
    cavs = F.cavities(asset)
    assert F.can_hold(category) == any(c.relation == "in" for c in cavs)
    lo_a, hi_a = asset.bounds()
    grid = np.stack(np.meshgrid(*[np.linspace(0.02, 0.98, 5)] * 3, indexing="ij"),
                    axis=-1).reshape(-1, 3)
    for cav in cavs:
        lo, hi = np.array(cav.lo), np.array(cav.hi)
        assert np.all(hi - lo > 0.02) and cav.relation in ("in", "on")
        assert 0 <= cav.support < len(asset.parts)
        assert all(asset.parts[k].joint is not None for k in cav.closed_by)
        if cav.relation == "in":
            assert np.all(lo >= lo_a - 1e-9) and np.all(hi <= hi_a + 1e-9)
        pts = lo + grid * (hi - lo)
        for part in asset.parts:
            for m in part.meshes:
                assert not _inside(m, pts).any(), f"cavity {cav} holds part {part.label}"
        below = np.array([[0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2] - 1e-4]])
        assert any(_inside(m, below)[0] for m in asset.parts[cav.support].meshes), \
            "cavity floor is the top of its support part"
    boxes = F.interiors(asset)
    assert len(boxes) == sum(c.relation == "in" and asset.parts[c.support].joint is None
                             for c in cavs)
    assert all(isinstance(b, np.ndarray) and b.shape == (3,) for pair in boxes for b in pair)


@pytest.mark.parametrize("category", CATEGORIES)
def test_same_seed_same_asset(category: str) -> None:
    build = F.PROCEDURAL_ASSETS[category]
    a, b = build(np.random.default_rng(5)), build(np.random.default_rng(5))
    assert _digest(a) == _digest(b) and F.cavities(a) == F.cavities(b)
    others = {_digest(build(np.random.default_rng(s))) for s in range(6, 10)}
    assert len(others) > 1, "seeds vary the asset"


# --- specific builders --------------------------------------------------------------------


def test_front_cabinet_layouts() -> None:
    rows = [F.FrontRow("drawer", 0.15, columns=2), F.FrontRow("drawer", 0.15),
            F.FrontRow("door", None, columns=2)]
    cab = F.make_front_cabinet(rows=rows, width=0.9, depth=0.5, height=1.0)
    labels = [p.label for p in cab.parts]
    assert labels.count("drawer") == 3 and labels.count("door") == 2
    assert labels.count("handle") == 5 and labels.count("shelf") == 1
    doors = [p for p in cab.parts if p.label == "door"]
    assert {float(np.sign(d.joint.axis[2])) for d in doors} == {-1.0, 1.0}, "opposite hinges"
    assert doors[0].joint.origin[0] < 0 < doors[1].joint.origin[0]
    s = Sampled(cab)
    assert s.collisions() == []
    assert s.collisions({k: cab.parts[k].joint.limits[1] for k in cab.articulated()}) == []
    with pytest.raises(ValueError):
        F.make_front_cabinet(rows=[F.FrontRow("drawer", 0.6), F.FrontRow("door", 0.6)],
                             height=0.9)
    chest = F.make_drawer_cabinet(np.random.default_rng(0))
    assert {p.label for p in chest.parts} == {"body", "drawer", "handle"}
    assert F.interiors(chest) == []  # drawer insides move with their drawers
    assert any(c.support != 0 and c.closed_by == (c.support,) for c in F.cavities(chest))


def test_sliding_doors_use_two_tracks() -> None:
    cab = F.make_sliding_cabinet(np.random.default_rng(1))
    doors = [cab.parts[k] for k in cab.articulated()]
    assert [d.label for d in doors] == ["door", "door"]
    assert doors[0].joint.axis[0] == -doors[1].joint.axis[0]
    y = [(d.meshes[0].bounds[0, 1], d.meshes[0].bounds[1, 1]) for d in doors]
    assert y[0][0] >= y[1][1] or y[1][0] >= y[0][1], "separate tracks"
    travel = doors[0].joint.limits[1]
    s = Sampled(cab)
    for a in (0.0, 0.5, 1.0):
        for b in (0.0, 0.5, 1.0):
            assert s.collisions({1: a * travel, 3: b * travel}) == []


def test_small_objects() -> None:
    mug = F.make_random_mug(np.random.default_rng(0))
    assert [p.label for p in mug.parts] == ["body", "handle"]
    assert mug.parts[1].attached_to == 0 and mug.parts[1].joint is None
    bottle = F.make_bottle(np.random.default_rng(0), kind="glass")
    pet = F.make_bottle(np.random.default_rng(0), kind="pet")
    assert bottle.parts[1].label == "cap" and np.allclose(bottle.parts[1].joint.axis, (0, 0, 1))
    assert np.isclose(bottle.parts[1].joint.limits[1], 2 * math.pi)
    assert 0.25 < bottle.mass(MATERIALS) < 1.0 and 0.01 < pet.mass(MATERIALS) < 0.08
    lidded = F.make_box(lid=True)
    assert [p.label for p in lidded.parts] == ["body", "lid", "handle"]
    closed = F.make_box()
    assert np.isclose(lidded.mass(MATERIALS) - lidded.parts[2].mass(MATERIALS),
                      closed.mass(MATERIALS))


def test_appliances() -> None:
    oven = F.make_oven(np.random.default_rng(0), n_knobs=3)
    assert [p.label for p in oven.parts] == ["body", "door", "handle", "knob", "knob", "knob"]
    assert oven.parts[1].material == "glass"
    knob = oven.parts[3]
    assert np.allclose(knob.joint.axis, (0, -1, 0)) and knob.attached_to == 0
    mw = F.make_microwave(np.random.default_rng(0))
    assert [p.label for p in mw.parts] == ["body", "door", "handle", "knob", "knob"]
    fridge = F.make_fridge(np.random.default_rng(0))
    doors = [p for p in fridge.parts if p.label == "door"]
    assert len(doors) == 2 and doors[0].meshes[0].bounds[0, 2] > doors[1].meshes[0].bounds[1, 2]
    assert len(F.interiors(fridge)) >= 3


# --- the original four builders are unchanged ---------------------------------------------


def _r(a: object) -> bytes:
    return (np.round(np.asarray(a, dtype=np.float64), 9) + 0.0).tobytes()


def _digest(a: AssetSpec) -> str:
    """Hash of everything an asset carries (floats rounded to 1e-9 m: platform-stable)."""
    h = hashlib.sha256()
    h.update(repr((type(a).__name__, a.label, a.source)).encode())
    for p in a.parts:
        h.update(repr((p.label, p.material, p.attached_to, p.mass_kg)).encode())
        h.update(_r(p.colors))
        if p.joint is not None:
            j = p.joint
            h.update(j.type.encode())
            for v in (j.limits, j.axis, j.origin):
                h.update(_r(v))
        for m in p.meshes:
            h.update(_r(m.vertices))
            h.update(np.ascontiguousarray(m.faces, dtype=np.int64).tobytes())
    return h.hexdigest()


def _builder_digest(fn) -> str:  # type: ignore[no-untyped-def]
    """Default build, seeded builds and the rng state each leaves (the demo scene shares
    one rng across builders, so the number of draws matters too)."""
    out = [_digest(fn())]
    for s in (0, 1, 7):
        rng = np.random.default_rng(s)
        out.append(_digest(fn(rng)))
        out.append(repr(rng.random()))
    return hashlib.sha256("|".join(out).encode()).hexdigest()[:20]


# Computed from furniture.py before the procedural library was added.
REFERENCE = {"make_cabinet": "9d350e5951d807bfc9ea", "make_table": "95f3ae4e324fe3c518b7",
             "make_mug": "2b915ca18e539c61f26f", "make_box": "228893c7397f1e7facfe"}


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_original_builders_unchanged(name: str) -> None:
    assert _builder_digest(getattr(F, name)) == REFERENCE[name]
    built = getattr(F, name)()
    assert type(built) is AssetSpec


def test_winding_helper_sanity() -> None:
    cube = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    assert _inside(cube, np.array([[0.0, 0.0, 0.0], [0.49, 0.0, 0.0]])).all()
    assert not _inside(cube, np.array([[0.51, 0.0, 0.0], [2.0, 2.0, 2.0]])).any()
    s = sampled("bottle", 0)
    for _, mesh, pts in s.items:
        assert _inside(mesh, pts).mean() > 0.99
    # The overlap test sees a part swallowed by another and a door hinged the wrong way.
    cab = F.make_front_cabinet(np.random.default_rng(0))
    cab.parts.append(PartSpec("shelf", [box((-0.1, -0.1, 0.0), (0.1, 0.1, 0.3))],
                              [(1.0, 1.0, 1.0)], "wood"))
    assert ("0:body", f"{len(cab.parts) - 1}:shelf") in Sampled(cab).collisions()
    cab = F.make_front_cabinet(np.random.default_rng(0))
    k = next(i for i, p in enumerate(cab.parts) if p.label == "door")
    j = cab.parts[k].joint
    cab.parts[k] = replace(cab.parts[k], joint=JointSpec(j.type, -j.axis, j.origin, j.limits))
    assert Sampled(cab).collisions({k: j.limits[1]}, _subtree(cab, k))
