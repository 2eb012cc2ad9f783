"""Benchmark scene composition: a room, furniture against walls, tables, small objects.

``compose_scene(seed, ...)`` is a pure function of its arguments: the same seed and
assets give the same scene (and, through ``write_scene``, the same bytes). Layout:

- a rectangular room (floor and four walls; structure, instance id 0) of seeded size;
- "wall" assets stand with their back against a wall, front into the room, with a free
  clearance in front so a half-open door or drawer hits nothing;
- "floor" assets (tables) stand free in the room's interior;
- "surface" assets (mugs, bottles, boxes) stand on top of a support (relation "on"), found
  by casting rays down onto the support's meshes, or inside an interior cavity the
  support declares (relation "in");
- every joint is closed or half-open (seeded), colours and lighting are jittered;
- the camera does a room orbit or a walk-through past every large object, and objects the
  camera never sees are dropped so the ground truth lists only what can be perceived.

With ``ComposeOptions.randomize`` (off for the fixed suites, whose files stay
byte-identical) the scene is drawn wider for learning and for a held-out domain: textures
and colours per mesh and 1-3 coloured lights (``appearance.py``), camera height and
distance, joint states anywhere from closed to fully open, primitive clutter on top
surfaces; the renderer and the depth-sensor model are chosen there too.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
import open3d as o3d
import trimesh

from physgraph_core.errors import InputError
from .appearance import AppearanceOptions, draw_appearance
from .assets import AssetSpec, PartSpec, box
from .camera import Trajectory, look_at, orbit_path, walk_path
from .materials import data_dir, load_materials
from .sensor import SensorModel
from .scene import (
    Lighting,
    PlacedObject,
    SceneGeometry,
    SceneSpec,
    StructureMesh,
    default_intrinsics,
)

Placement = str  # "wall" | "floor" | "surface"
WALL_HEIGHT = 2.6
WALL_T = 0.1
FRONT_CLEARANCE = 0.7  # m kept free in front of wall furniture (open doors, the camera)
GAP = 0.05  # m between footprints


@dataclass(frozen=True)
class AssetEntry:
    """Something the composer can place: a seeded builder and where it goes.

    ``interiors`` gives, for a built asset, local-frame (lo, hi) boxes of cavities that
    can hold small objects (shelves, cabinet compartments)."""

    name: str
    build: Callable[[np.random.Generator], AssetSpec]
    placement: Placement
    interiors: Callable[[AssetSpec], list[tuple[np.ndarray, np.ndarray]]] | None = None


@dataclass(frozen=True)
class RandomizeOptions:
    """The randomiser's ranges (``ComposeOptions.randomize``)."""

    appearance: AppearanceOptions = AppearanceOptions()
    # image textures the scene may use (names as ``textures.TextureLibrary`` takes them;
    # None: procedural textures only); the suites give train and held-out disjoint sets
    texture_images: tuple[str, ...] | None = None
    camera_height: tuple[float, float] = (1.0, 1.9)  # m, eye height of the walk and orbit
    camera_distance: tuple[float, float] = (1.1, 2.6)  # m from the object on a walk
    p_closed: float = 0.3  # share of joints left closed; the rest uniform up to fully open
    max_open_rad: float = math.pi / 2  # revolute fronts open at most this far
    clutter: tuple[int, int] = (0, 4)  # primitive objects on top surfaces (inclusive)


@dataclass(frozen=True)
class ComposeOptions:
    """What a scene contains and how it is filmed (``physgraph make-scene`` flags)."""

    frames: int = 300
    width: int = 640
    height: int = 480
    trajectory: str = "auto"  # "orbit", "walk" or "auto" (seeded choice)
    n_wall: tuple[int, int] = (2, 4)  # inclusive range of wall-furniture count
    n_floor: tuple[int, int] = (1, 2)
    n_small: tuple[int, int] = (2, 5)
    half_open_probability: float = 0.4
    room_half_x: tuple[float, float] = (2.2, 3.0)  # half extents of the room (m), seeded
    room_half_y: tuple[float, float] = (1.9, 2.6)
    min_visible_frames: int = 3  # objects seen in fewer sampled frames are dropped
    visibility_samples: int = 24  # frames rendered at 160x120 to decide what is seen
    renderer: str = "open3d"  # "open3d" or "mujoco"
    randomize: RandomizeOptions | None = None
    sensor: SensorModel | None = None  # depth-sensor model for the written depth


@dataclass
class _Room:
    half: np.ndarray  # (2,) half extents in x, y; centred on the origin

    def structure(self, rng: np.random.Generator) -> list[StructureMesh]:
        hx, hy, t, h = float(self.half[0]), float(self.half[1]), WALL_T, WALL_HEIGHT
        floor_c = tuple(float(x) for x in np.clip(
            np.array([0.55, 0.53, 0.50]) + rng.uniform(-0.08, 0.08, 3), 0, 1))
        wall_c = tuple(float(x) for x in np.clip(
            np.array([0.86, 0.85, 0.80]) + rng.uniform(-0.06, 0.06, 3), 0, 1))
        return [
            StructureMesh("floor", box((-hx - t, -hy - t, -0.02), (hx + t, hy + t, 0.0)),
                          floor_c),
            StructureMesh("wall", box((-hx, hy, 0.0), (hx, hy + t, h)), wall_c),
            StructureMesh("wall", box((-hx, -hy - t, 0.0), (hx, -hy, h)), wall_c),
            StructureMesh("wall", box((-hx - t, -hy - t, 0.0), (-hx, hy + t, h)), wall_c),
            StructureMesh("wall", box((hx, -hy - t, 0.0), (hx + t, hy + t, h)), wall_c),
        ]


def _yaw_matrix(yaw: float, xyz: Sequence[float]) -> np.ndarray:
    t = trimesh.transformations.rotation_matrix(yaw, (0.0, 0.0, 1.0))
    t[:3, 3] = xyz
    return t


def _footprint(asset: AssetSpec, transform: np.ndarray, front: float = 0.0) -> np.ndarray:
    """World xy box (lo_x, lo_y, hi_x, hi_y) of the asset's bounds, extended ``front`` m
    along its front (-y local) for the clearance region."""
    lo, hi = asset.bounds()
    lo = lo.copy()
    lo[1] -= front
    corners = np.array([[x, y, 0.0, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])
    w = (transform @ corners.T).T[:, :2]
    return np.concatenate([w.min(axis=0), w.max(axis=0)])


def _overlaps(a: np.ndarray, b: np.ndarray, gap: float = GAP) -> bool:
    return bool(a[0] < b[2] + gap and b[0] < a[2] + gap and a[1] < b[3] + gap
                and b[1] < a[3] + gap)


# Walls: (inward normal, yaw that turns the asset's front (-y) to face it).
_WALLS = (((0.0, -1.0), 0.0), ((0.0, 1.0), math.pi), ((-1.0, 0.0), -math.pi / 2),
          ((1.0, 0.0), math.pi / 2))


def _wall_pose(asset: AssetSpec, room: _Room, wall: int, along: float) -> np.ndarray:
    """Transform putting the asset's back against ``wall`` at ``along`` in [-1, 1]."""
    (nx, ny), yaw = _WALLS[wall]
    lo, hi = asset.bounds()
    back = float(hi[1])  # local +y is the back
    rot = _yaw_matrix(yaw, (0.0, 0.0, 0.0))
    if nx == 0.0:  # back or front wall: along x
        wall_pos = room.half[1] * (-ny)
        span = room.half[0] - (hi[0] - lo[0]) / 2 - 0.05
        x, y = along * max(span, 0.0), wall_pos - (-ny) * (back + 0.01)
    else:
        wall_pos = room.half[0] * (-nx)
        span = room.half[1] - (hi[0] - lo[0]) / 2 - 0.05
        x, y = wall_pos - (-nx) * (back + 0.01), along * max(span, 0.0)
    rot[:3, 3] = (x, y, -float(lo[2]))
    return rot


def joint_states(asset: AssetSpec, rng: np.random.Generator, p_half_open: float
                 ) -> dict[int, float]:
    """Closed (the limit value nearest 0) or half-open (halfway to the far limit)."""
    out: dict[int, float] = {}
    for k in asset.articulated():
        closed, span = _closed_and_span(asset, k, math.pi / 2)
        if asset.parts[k].label in ("door", "drawer", "lid") and rng.uniform() < p_half_open:
            out[k] = closed + 0.5 * span
        else:
            out[k] = closed
    return out


def _closed_and_span(asset: AssetSpec, k: int, max_rad: float) -> tuple[float, float]:
    """Part ``k``'s closed value (the limit nearest 0) and the signed way to its far
    limit, revolute joints at most ``max_rad``."""
    joint = asset.parts[k].joint
    assert joint is not None
    lo, hi = joint.limits
    closed = float(np.clip(0.0, lo, hi))
    far = hi if abs(hi - closed) >= abs(lo - closed) else lo
    span = far - closed
    if joint.type == "revolute":
        span = float(np.clip(span, -max_rad, max_rad))
    return closed, span


def open_joint_states(asset: AssetSpec, rng: np.random.Generator, p_closed: float,
                      max_open_rad: float) -> dict[int, float]:
    """Randomised states: each joint closed with ``p_closed``, else uniform from closed
    to its far limit (revolute ones at most ``max_open_rad`` from closed)."""
    out: dict[int, float] = {}
    for k in asset.articulated():
        closed, span = _closed_and_span(asset, k, max_open_rad)
        out[k] = closed if rng.uniform() < p_closed else closed + float(rng.uniform()) * span
    return out


CLUTTER_KINDS = (("box", "plastic"), ("box", "wood"), ("can", "aluminum"), ("jar", "glass"),
                 ("ball", "plastic"))


def clutter_asset(rng: np.random.Generator) -> AssetSpec:
    """A primitive small object (box, can, jar or ball) of seeded size and colour: clutter
    whose shapes the furniture catalogue never had."""
    label, material = CLUTTER_KINDS[int(rng.integers(len(CLUTTER_KINDS)))]
    color = tuple(float(c) for c in rng.uniform(0.05, 0.95, 3))
    if label == "box":
        ext = rng.uniform([0.06, 0.05, 0.03], [0.30, 0.22, 0.18])
        mesh = trimesh.creation.box(extents=ext)
        mesh.apply_translation((0.0, 0.0, ext[2] / 2))
    elif label == "ball":
        r = float(rng.uniform(0.03, 0.09))
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=r)
        mesh.apply_translation((0.0, 0.0, r))
    else:
        r, h = float(rng.uniform(0.025, 0.06)), float(rng.uniform(0.06, 0.22))
        mesh = trimesh.creation.cylinder(radius=r, height=h, sections=24)
        mesh.apply_translation((0.0, 0.0, h / 2))
    return AssetSpec(label, [PartSpec("body", [mesh], [color], material)],  # type: ignore[list-item]
                     source=f"clutter:{label}")


def _jitter_colors(asset: AssetSpec, rng: np.random.Generator, amount: float = 0.05
                   ) -> AssetSpec:
    parts = []
    for p in asset.parts:
        colors = [tuple(float(x) for x in np.clip(np.asarray(c) + rng.uniform(-amount, amount, 3),
                                                   0, 1)) for c in p.colors]
        parts.append(replace(p, colors=colors))
    return replace(asset, parts=parts)


class _Supports:
    """Ray casting onto the placed supports, to stand small objects on their surfaces."""

    def __init__(self, objects: list[PlacedObject]) -> None:
        self.scene = o3d.t.geometry.RaycastingScene()
        self.owner: list[int] = []
        for obj in objects:
            for mesh, _, _ in obj.world_meshes():
                t = o3d.t.geometry.TriangleMesh()
                t.vertex.positions = o3d.core.Tensor(np.asarray(mesh.vertices, np.float32))
                t.triangle.indices = o3d.core.Tensor(np.asarray(mesh.faces, np.int32))
                self.scene.add_triangles(t)
                self.owner.append(obj.id)

    def drop(self, xy: np.ndarray, z_top: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(hit z, owner id, up-facing) of vertical rays down from ``z_top`` at ``xy``."""
        rays = np.zeros((len(xy), 6), np.float32)
        rays[:, :2], rays[:, 2], rays[:, 5] = xy, z_top, -1.0
        ans = self.scene.cast_rays(o3d.core.Tensor(rays))
        t = ans["t_hit"].numpy()
        gid = ans["geometry_ids"].numpy()
        hit = np.isfinite(t)
        owner = np.where(hit, np.array(self.owner + [-1])[np.where(hit, gid, len(self.owner))],
                         -1)
        up = np.abs(ans["primitive_normals"].numpy()[:, 2]) > 0.95
        return np.where(hit, z_top - t, -np.inf), owner, up


def _place_small(asset: AssetSpec, support: PlacedObject, supports: _Supports,
                 rng: np.random.Generator, taken: list[np.ndarray],
                 cavity: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray | None:
    """A transform standing ``asset`` flat on ``support`` (top, or a cavity floor)."""
    lo, hi = asset.bounds()
    radius = float(np.linalg.norm((hi - lo)[:2]) / 2)
    if cavity is None:
        region = support.aabb()
        r_lo, r_hi, z_top = region.min[:2], region.max[:2], float(region.max[2]) + 0.05
    else:
        c_lo = (support.transform @ np.append(cavity[0], 1.0))[:3]
        c_hi = (support.transform @ np.append(cavity[1], 1.0))[:3]
        r_lo, r_hi = np.minimum(c_lo, c_hi)[:2], np.maximum(c_lo, c_hi)[:2]
        z_top = float(max(c_lo[2], c_hi[2])) - 0.005
        if z_top - float(min(c_lo[2], c_hi[2])) < (hi[2] - lo[2]) + 0.01:
            return None  # does not fit under the cavity's ceiling
    if np.any(r_hi - r_lo < 2 * radius + 0.02):
        return None
    for _ in range(30):
        c = rng.uniform(r_lo + radius + 0.01, r_hi - radius - 0.01)
        yaw = rng.uniform(-math.pi, math.pi)
        ring = c + radius * np.array([[math.cos(a), math.sin(a)] for a in
                                      np.linspace(0, 2 * math.pi, 8, endpoint=False)])
        probe = np.vstack([c[None], ring])
        z, owner, up = supports.drop(probe, z_top)
        if not (np.all(owner == support.id) and np.all(up)) or np.ptp(z) > 0.004:
            continue
        fp = np.concatenate([c - radius, c + radius])
        if any(_overlaps(fp, t, 0.02) for t in taken):
            continue
        taken.append(fp)
        return _yaw_matrix(yaw, (c[0], c[1], float(z.max()) + 0.0005 - float(lo[2])))
    return None


def _choose(entries: list[AssetEntry], rng: np.random.Generator, k: int,
            required: list[AssetEntry]) -> list[AssetEntry]:
    """``required`` first, then seeded picks (without repeats while the pool lasts)."""
    out = list(required)
    pool = [e for e in entries if e not in out]
    while len(out) < k and (pool or entries):
        src = pool if pool else entries
        pick = src[int(rng.integers(len(src)))]
        out.append(pick)
        if pick in pool:
            pool.remove(pick)
    return out[: max(k, len(required))]


def _trajectory(objects: list[PlacedObject], room: _Room, rng: np.random.Generator,
                kind: str, seed: int, height: tuple[float, float] = (1.3, 1.6),
                distance: tuple[float, float] = (1.5, 2.1),
                orbit_height: float | None = None) -> Trajectory:
    if kind == "auto":
        kind = "orbit" if rng.uniform() < 0.5 else "walk"
    if kind == "orbit":
        if orbit_height is not None:
            return orbit_path(np.zeros(2), room.half, seed, height=orbit_height)
        return orbit_path(np.zeros(2), room.half, seed)
    if kind != "walk":
        raise ValueError(f"unknown trajectory {kind!r}: expected orbit, walk or auto")
    big = [o for o in objects if o.asset.bounds()[1, 2] - o.asset.bounds()[0, 2] > 0.3]
    views = []
    for obj in sorted(big, key=lambda o: math.atan2(o.transform[1, 3], o.transform[0, 3])):
        centre = obj.aabb().center
        front = -obj.transform[:3, 1]  # world direction of the asset's front (-y local)
        dist = rng.uniform(*distance)
        eye = centre + front * dist
        eye[:2] = np.clip(eye[:2], -room.half + 0.5, room.half - 0.5)
        eye[2] = rng.uniform(*height)
        views.append((eye, centre))
    if len(views) < 3:  # a spline loop needs a few waypoints: add room-centre views
        for a in np.linspace(0, 2 * math.pi, 4 - len(views), endpoint=False):
            d = np.array([math.cos(a), math.sin(a), 0.0])
            views.append((np.array([0.0, 0.0, 1.45]) - 0.3 * d * np.append(room.half, 0),
                          np.append(0.9 * room.half, 0.0) * d + [0, 0, 0.6]))
    return walk_path(views, seed)


def compose_scene(seed: int, entries: list[AssetEntry],
                  options: ComposeOptions = ComposeOptions(), required: Sequence[str] = ()
                  ) -> SceneSpec:
    """The benchmark scene for ``seed`` from the asset ``entries`` (see module doc).

    ``required`` names entries that must appear, placed and seen by the camera (the
    suites use it to cover every asset): the layout is redrawn (seeded attempts) until
    they all are, and an error names the ones that never were."""
    by_name = {e.name: e for e in entries}
    missing = [n for n in required if n not in by_name]
    if missing:
        raise InputError(f"unknown required assets {missing}; known: {sorted(by_name)}")
    absent: set[str] = set()
    for attempt in range(MAX_ATTEMPTS):
        spec = _compose_once(seed, attempt, entries, options, [by_name[n] for n in required])
        absent = set(required) - {o.asset.source for o in spec.objects}
        if not absent:
            return spec
    raise InputError(f"could not place required assets {sorted(absent)} where the camera "
                     f"sees them in {MAX_ATTEMPTS} layouts of seed {seed}")


MAX_ATTEMPTS = 12


def _compose_once(seed: int, attempt: int, entries: list[AssetEntry], options: ComposeOptions,
                  req: list[AssetEntry]) -> SceneSpec:
    """One seeded layout attempt (attempt 0 is the seed's own layout)."""
    rng = np.random.default_rng(seed if attempt == 0 else [seed, attempt])
    groups = {p: [e for e in entries if e.placement == p] for p in ("wall", "floor", "surface")}
    n = {p: int(rng.integers(lo, hi + 1)) for p, (lo, hi) in
         (("wall", options.n_wall), ("floor", options.n_floor), ("surface", options.n_small))}
    picks = {p: _choose(groups[p], rng, n[p], [e for e in req if e.placement == p])
             for p in groups}

    room = _Room(half=np.array([rng.uniform(*options.room_half_x),
                                rng.uniform(*options.room_half_y)]))
    objects: list[PlacedObject] = []
    footprints: list[np.ndarray] = []
    relations: list[tuple[int, int, str]] = []
    interiors: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
    next_id = 1

    rnd = options.randomize

    def add(entry: AssetEntry, asset: AssetSpec, tf: np.ndarray) -> PlacedObject:
        nonlocal next_id
        asset = replace(asset, source=entry.name)
        states = joint_states(asset, rng, options.half_open_probability) if rnd is None \
            else open_joint_states(asset, rng, rnd.p_closed, rnd.max_open_rad)
        obj = PlacedObject(next_id, asset, tf, states)
        next_id += 1
        objects.append(obj)
        if entry.interiors is not None:
            interiors[obj.id] = entry.interiors(asset)
        return obj

    for entry in picks["wall"]:
        asset = _jitter_colors(entry.build(rng), rng)
        for _ in range(40):
            tf = _wall_pose(asset, room, int(rng.integers(4)), float(rng.uniform(-1, 1)))
            fp = _footprint(asset, tf, FRONT_CLEARANCE)
            if not any(_overlaps(fp, f) for f in footprints):
                footprints.append(fp)
                add(entry, asset, tf)
                break
    for entry in picks["floor"]:
        asset = _jitter_colors(entry.build(rng), rng)
        for _ in range(60):
            xy = rng.uniform(-room.half + 0.9, room.half - 0.9)
            tf = _yaw_matrix(float(rng.uniform(-math.pi, math.pi)),
                             (xy[0], xy[1], -float(asset.bounds()[0, 2])))
            fp = _footprint(asset, tf)
            if not any(_overlaps(fp, f, 0.3) for f in footprints):
                footprints.append(fp)
                add(entry, asset, tf)
                break
    supports = _Supports(list(objects))
    hosts = [o for o in objects if o.aabb().max[2] < 1.3] or list(objects)
    taken: dict[int, list[np.ndarray]] = {}
    for entry in picks["surface"]:
        asset = _jitter_colors(entry.build(rng), rng)
        for _ in range(8):
            if not hosts:
                break
            host = hosts[int(rng.integers(len(hosts)))]
            cavs = interiors.get(host.id, [])
            use_cavity = bool(cavs) and rng.uniform() < 0.5
            cavity = cavs[int(rng.integers(len(cavs)))] if use_cavity else None
            tf = _place_small(asset, host, supports, rng, taken.setdefault(host.id, []), cavity)
            if tf is not None:
                obj = add(entry, asset, tf)
                relations.append((obj.id, host.id, "in" if cavity is not None else "on"))
                break

    if rnd is not None:
        _add_clutter(rnd, objects, supports, hosts, taken, relations, rng, add)
    lighting = _lighting(rng)
    geometry = SceneGeometry(objects, room.structure(rng), relations, load_materials(), lighting)
    obstacles = tuple((*_footprint(o.asset, o.transform).tolist(), float(o.aabb().max[2]))
                      for o in objects)
    if rnd is None:
        path = _trajectory(objects, room, rng, options.trajectory, seed)
    else:
        path = _trajectory(objects, room, rng, options.trajectory, seed, rnd.camera_height,
                           rnd.camera_distance, float(rng.uniform(*rnd.camera_height)))
    camera = ClearedPath(path, obstacles)
    spec = SceneSpec(seed=seed, geometry=geometry, camera=camera,
                     intrinsics=default_intrinsics(options.width, options.height),
                     n_frames=options.frames, renderer=options.renderer, sensor=options.sensor)
    spec = _drop_unseen(spec, options.min_visible_frames, options.visibility_samples)
    if rnd is not None:
        from .textures import TextureLibrary

        if rnd.texture_images and not data_dir().is_dir():
            raise InputError("image textures were asked for but the shared data folder is "
                             "absent (point PHYSGRAPH_DATA at it)", path=data_dir())
        library = TextureLibrary(data_dir(), images=rnd.texture_images)
        look = draw_appearance(spec.geometry, np.random.default_rng([seed, attempt, 15]),
                               library, rnd.appearance)
        spec = replace(spec, geometry=replace(spec.geometry, appearance=look), _poses=[])
    return spec


class _AddObject(Protocol):
    def __call__(self, entry: AssetEntry, asset: AssetSpec, tf: np.ndarray) -> PlacedObject: ...


def _add_clutter(rnd: RandomizeOptions, objects: list[PlacedObject], supports: "_Supports",
                 hosts: list[PlacedObject], taken: dict[int, list[np.ndarray]],
                 relations: list[tuple[int, int, str]], rng: np.random.Generator,
                 add: _AddObject) -> None:
    """Primitive clutter stood on the hosts' top surfaces (relation "on")."""
    n = int(rng.integers(rnd.clutter[0], rnd.clutter[1] + 1))
    for _ in range(n):
        asset = clutter_asset(rng)
        entry = AssetEntry(asset.source, lambda _rng, _a=asset: _a, "surface")
        for _ in range(6):
            if not hosts:
                return
            host = hosts[int(rng.integers(len(hosts)))]
            tf = _place_small(asset, host, supports, rng, taken.setdefault(host.id, []), None)
            if tf is not None:
                obj = add(entry, asset, tf)
                relations.append((obj.id, host.id, "on"))
                break


@dataclass(frozen=True)
class ClearedPath:
    """A trajectory whose eyes keep ``margin`` m away (in xy) from every obstacle
    footprint that reaches within ``headroom`` m below the eye, so a handheld camera
    never films from inside or right against furniture. Eyes inside an inflated
    footprint are pushed to its border, then the path is smoothed (circularly, as the
    loops are closed) and the look directions are kept."""

    base: Trajectory
    obstacles: tuple[tuple[float, float, float, float, float], ...]  # lo_x, lo_y, hi_x, hi_y, top_z
    margin: float = 0.8
    headroom: float = 0.9

    def poses(self, n_frames: int) -> list[np.ndarray]:
        from scipy.ndimage import gaussian_filter1d

        poses = self.base.poses(n_frames)
        if not poses or not self.obstacles:
            return poses
        eyes = np.array([p[:3, 3] for p in poses])
        fwd = np.array([p[:3, 2] for p in poses])
        obs = np.asarray(self.obstacles, dtype=np.float64)
        sigma = max(n_frames / 80.0, 0.5)
        for _ in range(4):
            for lo_x, lo_y, hi_x, hi_y, top in obs:
                near = eyes[:, 2] - top < self.headroom
                ex, ey = eyes[:, 0], eyes[:, 1]
                inside = near & (ex > lo_x - self.margin) & (ex < hi_x + self.margin) & (
                    ey > lo_y - self.margin) & (ey < hi_y + self.margin)
                if not inside.any():
                    continue
                push = np.stack([lo_x - self.margin - ex, hi_x + self.margin - ex,
                                 lo_y - self.margin - ey, hi_y + self.margin - ey], axis=1)
                k = np.argmin(np.abs(push), axis=1)
                dx = np.where(k == 0, push[:, 0], np.where(k == 1, push[:, 1], 0.0))
                dy = np.where(k == 2, push[:, 2], np.where(k == 3, push[:, 3], 0.0))
                eyes[inside, 0] += dx[inside]
                eyes[inside, 1] += dy[inside]
            if len(eyes) > 3:
                eyes = gaussian_filter1d(eyes, sigma, axis=0, mode="wrap")
        return [look_at(e, e + f) for e, f in zip(eyes, fwd)]


def _lighting(rng: np.random.Generator) -> Lighting:
    az, el = rng.uniform(-math.pi, math.pi), rng.uniform(math.radians(40), math.radians(75))
    d = (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))
    return Lighting(direction=d, ambient=float(rng.uniform(0.25, 0.42)),
                    key=float(rng.uniform(0.40, 0.60)), headlight=float(rng.uniform(0.10, 0.25)))


def visible_counts(spec: SceneSpec, samples: int = 24, min_pixels: int = 12) -> dict[int, int]:
    """In how many of ``samples`` low-resolution frames each object covers >= min_pixels
    (``min_pixels`` at 160x120, about 200 px at 640x480)."""
    from .render import render_frame_open3d

    low = spec.with_camera(n_frames=spec.n_frames, width=160, height=120)
    poses = low.poses
    idx = np.unique(np.linspace(0, len(poses) - 1, min(samples, len(poses))).round().astype(int))
    counts = {o.id: 0 for o in spec.objects}
    for i in idx:
        _, _, inst, _ = render_frame_open3d(low, poses[i], low.intrinsics)
        ids, n = np.unique(inst, return_counts=True)
        for oid, c in zip(ids.tolist(), n.tolist()):
            if oid in counts and c >= min_pixels:
                counts[oid] += 1
    return counts


def _drop_unseen(spec: SceneSpec, min_frames: int, samples: int) -> SceneSpec:
    """The scene without objects seen in fewer than ``min_frames`` of ``samples`` sampled
    frames (and without whatever stands on or in them)."""
    samples = min(samples, spec.n_frames)
    counts = visible_counts(spec, samples)
    need = min(min_frames, max(1, samples // 8))  # short clips: seen once is enough
    keep = {oid for oid, c in counts.items() if c >= need}
    changed = True
    while changed:  # an object on a dropped support goes too
        changed = False
        for s, t, _ in spec.geometry.relations:
            if s in keep and t not in keep:
                keep.discard(s)
                changed = True
    if keep == set(counts):
        return spec
    g = spec.geometry
    geometry = SceneGeometry([o for o in g.objects if o.id in keep], g.structure,
                             [r for r in g.relations if r[0] in keep and r[1] in keep],
                             g.materials, g.lighting, g.appearance)
    return replace(spec, geometry=geometry, _poses=[])


__all__ = ["AssetEntry", "ComposeOptions", "RandomizeOptions", "clutter_asset", "compose_scene",
           "joint_states", "open_joint_states", "visible_counts"]
