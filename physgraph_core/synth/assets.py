"""Procedural furniture for the synthetic demo scene.

Every asset is built from watertight boxes and cylinders in its own local frame (metres,
z up, front facing -y), so part volumes, hence ground-truth masses, are exact. Each part
carries its label, meshes with base colours, a material name and, for moving parts, a
joint in the asset frame; ``scene.py`` places assets in the world and transforms joints.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from ..types import JointType, Material

RGB = tuple[float, float, float]

# Colours (linear-ish RGB in [0, 1]).
WOOD: RGB = (0.62, 0.44, 0.27)
STEEL_GREY: RGB = (0.72, 0.73, 0.76)
TABLE_WOOD: RGB = (0.45, 0.30, 0.18)
MUG_RED: RGB = (0.85, 0.12, 0.10)
BOX_BLUE: RGB = (0.15, 0.35, 0.80)

# --- materials ----------------------------------------------------------------------------

_CSV_REL = Path("materials_freecad") / "freecad_cards_subset.csv"

# Short material name -> row name in the FreeCAD subset CSV.
_FREECAD_ROWS: dict[str, str] = {
    "wood": "Wood (construction)",
    "steel": "Steel-Generic",
    "plastic": "ABS",
}

# Fallback copies of the same CSV rows (used only when the data folder is absent), so the
# demo still runs on a machine without ../shared/data. Values: density, E (MPa), nu, path.
_CARDS = "src/Mod/Material/Resources/Materials/Standard/"
_FREECAD_FALLBACK: dict[str, tuple[float, float, float, str, str]] = {
    "Wood (construction)": (700.0, 12000.0, 0.05, _CARDS + "Wood/Wood-Generic.FCMat",
                            "84a169ef373da7476cedf278e057f035ade7569b"),
    "Steel-Generic": (7900.0, 200000.0, 0.3, _CARDS + "Metal/Steel/Steel-Generic.FCMat",
                      "22307ae705934af605158752b6a19e1db8eb5a51"),
    "ABS": (1060.0, 2300.0, 0.37, _CARDS + "Thermoplast/ABS-Generic.FCMat",
            "1da9723cbbfed4b62509c20a8eff9d8e9152ce71"),
}

# FreeCAD has no ceramic card: porcelain values with their own citation.
CERAMIC = Material(
    name="ceramic",
    youngs_modulus_pa=67e9,
    poisson_ratio=0.17,
    density_kg_m3=2400.0,
    source=(
        "Porcelain. Density 2400 kg/m3: material-properties.org, 'Porcelain - Material Table' "
        "(https://material-properties.org/porcelain-properties-application-price); "
        "E 67 GPa (low end of 67-150 GPa) and Poisson's ratio 0.17: MakeItFrom.com, "
        "'Engineering Porcelain' (https://www.makeitfrom.com/compare/Engineering-Porcelain/"
        "Optical-Silicon-Si)"
    ),
)


def data_dir() -> Path:
    """The shared data folder: $PHYSGRAPH_DATA, else ../shared/data from the repo root."""
    env = os.environ.get("PHYSGRAPH_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2].parent / "shared" / "data"


def _freecad_material(short: str, row: dict[str, str] | None, card: str) -> Material:
    """One FreeCAD card row -> Material with the card path and commit as its source."""
    if row is not None:
        rho, e_mpa, nu = float(row["density_kg_m3"]), float(row["youngs_modulus_MPa"]), float(
            row["poisson_ratio"])
        path, commit, where = row["path"], row["commit"], "freecad_cards_subset.csv"
    else:
        rho, e_mpa, nu, path, commit = _FREECAD_FALLBACK[card]
        where = "embedded copy of freecad_cards_subset.csv"
    return Material(
        name=short,
        youngs_modulus_pa=e_mpa * 1e6,
        poisson_ratio=nu,
        density_kg_m3=rho,
        source=f"FreeCAD material card '{card}' (FreeCAD/FreeCAD {path} @ {commit[:10]}; {where})",
    )


def load_materials(root: Path | None = None) -> dict[str, Material]:
    """Materials by short name ("wood", "steel", "plastic", "ceramic").

    Constants are read from the FreeCAD subset CSV in the shared data folder so the ground
    truth uses the same numbers as the material library; ceramic carries its own citation.
    """
    csv_path = (root or data_dir()) / _CSV_REL
    rows: dict[str, dict[str, str]] = {}
    if csv_path.is_file():
        with csv_path.open(newline="", encoding="utf-8") as fh:
            rows = {r["name"]: r for r in csv.DictReader(fh)}
    out = {short: _freecad_material(short, rows.get(card), card)
           for short, card in _FREECAD_ROWS.items()}
    out["ceramic"] = CERAMIC
    return out


# --- asset data ---------------------------------------------------------------------------


@dataclass(frozen=True)
class JointSpec:
    """A 1-DoF joint in the asset (or world) frame; limits in radians or metres."""

    type: JointType
    axis: np.ndarray
    origin: np.ndarray
    limits: tuple[float, float]

    def transformed(self, transform: np.ndarray) -> "JointSpec":
        """The same joint after a rigid transform (asset -> world)."""
        rot, trans = transform[:3, :3], transform[:3, 3]
        axis = rot @ self.axis
        return JointSpec(self.type, axis / np.linalg.norm(axis), rot @ self.origin + trans,
                         self.limits)


@dataclass
class PartSpec:
    """One functional part: meshes with a base colour each, a material, optional joint.

    ``attached_to`` is the index of the part this one rides on (a handle on its door), so a
    caller that animates joints can move both.
    """

    label: str
    meshes: list[trimesh.Trimesh]
    colors: list[RGB]
    material: str
    joint: JointSpec | None = None
    attached_to: int | None = None

    @property
    def volume(self) -> float:
        return float(sum(m.volume for m in self.meshes))

    def mass(self, materials: dict[str, Material]) -> float:
        """Mass = exact mesh volume x material density."""
        return self.volume * materials[self.material].density_kg_m3


@dataclass
class AssetSpec:
    """An object made of parts, in its local frame."""

    label: str
    parts: list[PartSpec] = field(default_factory=list)

    def mass(self, materials: dict[str, Material]) -> float:
        return float(sum(p.mass(materials) for p in self.parts))

    def bounds(self) -> np.ndarray:
        """(2, 3) local-frame bounds of all part meshes."""
        allb = np.array([m.bounds for p in self.parts for m in p.meshes])
        return np.stack([allb[:, 0].min(axis=0), allb[:, 1].max(axis=0)])


def box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> trimesh.Trimesh:
    """Watertight axis-aligned box spanning lo..hi."""
    lo_a, hi_a = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(extents=hi_a - lo_a,
                                transform=trimesh.transformations.translation_matrix(
                                    (lo_a + hi_a) / 2))


def _shade(color: RGB, rng: np.random.Generator | None, amount: float = 0.03) -> RGB:
    """A slight seeded colour variation so panels are not all the exact same value."""
    if rng is None:
        return color
    c = np.clip(np.asarray(color) + rng.uniform(-amount, amount, 3), 0.0, 1.0)
    return (float(c[0]), float(c[1]), float(c[2]))


# --- cabinet ------------------------------------------------------------------------------


@dataclass(frozen=True)
class CabinetDims:
    """Cabinet dimensions (m): the fronts sit in the openings with ``gap`` all round and
    stand ``proud`` in front of the body's front face so depth edges separate them."""

    width: float = 0.80
    depth: float = 0.45
    height: float = 0.90
    panel: float = 0.018
    drawer_opening: float = 0.24
    gap: float = 0.009
    proud: float = 0.015
    front_thickness: float = 0.020


def _cabinet_body(d: CabinetDims, color: RGB) -> PartSpec:
    """Sides, top, bottom, back and a middle divider, non-overlapping."""
    w2, d2, t, h = d.width / 2, d.depth / 2, d.panel, d.height
    zdiv = h - t - d.drawer_opening - t
    meshes = [
        box((-w2, -d2, 0.0), (-w2 + t, d2, h)),  # left side
        box((w2 - t, -d2, 0.0), (w2, d2, h)),  # right side
        box((-w2 + t, -d2, 0.0), (w2 - t, d2, t)),  # bottom
        box((-w2 + t, -d2, h - t), (w2 - t, d2, h)),  # top
        box((-w2 + t, d2 - t, t), (w2 - t, d2, h - t)),  # back
        box((-w2 + t, -d2, zdiv), (w2 - t, d2 - t, zdiv + t)),  # divider shelf
    ]
    return PartSpec("body", meshes, [color] * len(meshes), "wood")


def _front_y(d: CabinetDims) -> tuple[float, float]:
    """y of the fronts' outer face and inner face (front faces -y)."""
    outer = -d.depth / 2 - d.proud
    return outer, outer + d.front_thickness


def _handle_meshes(center_x: float, center_z: float, y_face: float, length: float,
                   vertical: bool) -> list[trimesh.Trimesh]:
    """A bar handle on two posts standing 3 cm off a front face at ``y_face``."""
    bar_t, post, stand = 0.014, 0.012, 0.03
    half = length / 2
    if vertical:
        bar = box((center_x - bar_t / 2, y_face - stand, center_z - half),
                  (center_x + bar_t / 2, y_face - stand + bar_t, center_z + half))
        posts = [box((center_x - post / 2, y_face - stand + bar_t, z - post / 2),
                     (center_x + post / 2, y_face, z + post / 2))
                 for z in (center_z - half + post, center_z + half - post)]
    else:
        bar = box((center_x - half, y_face - stand, center_z - bar_t / 2),
                  (center_x + half, y_face - stand + bar_t, center_z + bar_t / 2))
        posts = [box((x - post / 2, y_face - stand + bar_t, center_z - post / 2),
                     (x + post / 2, y_face, center_z + post / 2))
                 for x in (center_x - half + post, center_x + half - post)]
    return [bar, *posts]


def _cabinet_drawer(d: CabinetDims, color: RGB, travel: float) -> tuple[PartSpec, PartSpec]:
    """Drawer (front panel + open box) sliding along -y, and its centred handle."""
    w2, d2, t, h, g = d.width / 2, d.depth / 2, d.panel, d.height, d.gap
    z0, z1 = h - t - d.drawer_opening, h - t  # opening
    y_out, y_in = _front_y(d)
    front = box((-w2 + t + g, y_out, z0 + g), (w2 - t - g, y_in, z1 - g))
    s, bx0, bx1 = 0.012, -w2 + t + 0.02, w2 - t - 0.02  # drawer box walls
    by1, bz0, bz1 = d2 - t - 0.02, z0 + 0.012, z1 - 0.03
    walls = [
        box((bx0, y_in, bz0), (bx1, by1, bz0 + s)),  # bottom
        box((bx0, y_in, bz0 + s), (bx0 + s, by1, bz1)),  # left
        box((bx1 - s, y_in, bz0 + s), (bx1, by1, bz1)),  # right
        box((bx0 + s, by1 - s, bz0 + s), (bx1 - s, by1, bz1)),  # back
    ]
    zc = (z0 + z1) / 2
    joint = JointSpec("prismatic", np.array([0.0, -1.0, 0.0]),
                      np.array([0.0, y_out, zc]), (0.0, travel))
    drawer = PartSpec("drawer", [front, *walls], [color] * 5, "wood", joint)
    handle = PartSpec("handle", _handle_meshes(0.0, zc, y_out, 0.14, vertical=False),
                      [STEEL_GREY] * 3, "steel")
    return drawer, handle


def _cabinet_door(d: CabinetDims, color: RGB, hinge_right: bool) -> tuple[PartSpec, PartSpec]:
    """Door hinged about a vertical axis at one side edge of its outer face, with a
    vertical handle near the opposite edge; axis sign makes positive angles open outward."""
    w2, t, g = d.width / 2, d.panel, d.gap
    z0, z1 = t, d.height - t - d.drawer_opening - t  # opening: bottom to divider
    y_out, y_in = _front_y(d)
    x0, x1 = -w2 + t + g, w2 - t - g
    panel = box((x0, y_out, z0 + g), (x1, y_in, z1 - g))
    zc = (z0 + z1) / 2
    # Right hinge: door extends to -x of the axis; rotating about +z swings it to -y (out).
    hinge_x, axis_z, handle_x = (x1, 1.0, x0 + 0.05) if hinge_right else (x0, -1.0, x1 - 0.05)
    joint = JointSpec("revolute", np.array([0.0, 0.0, axis_z]),
                      np.array([hinge_x, y_out, zc]), (0.0, 1.57))
    door = PartSpec("door", [panel], [color], "wood", joint)
    handle = PartSpec("handle", _handle_meshes(handle_x, z1 - 0.14, y_out, 0.16, vertical=True),
                      [STEEL_GREY] * 3, "steel")
    return door, handle


def make_cabinet(rng: np.random.Generator | None = None, dims: CabinetDims = CabinetDims(),
                 hinge_right: bool = True, drawer_travel: float = 0.35) -> AssetSpec:
    """Cabinet: body, one drawer on top (prismatic), one hinged door below (revolute).

    Part order: body, drawer, drawer handle, door, door handle.
    """
    drawer, drawer_handle = _cabinet_drawer(dims, _shade(WOOD, rng), drawer_travel)
    door, door_handle = _cabinet_door(dims, _shade(WOOD, rng), hinge_right)
    drawer_handle.attached_to, door_handle.attached_to = 1, 3
    return AssetSpec("cabinet", [_cabinet_body(dims, _shade(WOOD, rng)), drawer, drawer_handle,
                                 door, door_handle])


# --- table, mug, box ----------------------------------------------------------------------


def make_table(rng: np.random.Generator | None = None, width: float = 1.0, depth: float = 0.6,
               height: float = 0.75) -> AssetSpec:
    """Table: one "top" part and four "leg" parts, all fixed, centred on the origin."""
    top_t, leg, inset = 0.03, 0.05, 0.04
    color = _shade(TABLE_WOOD, rng)
    w2, d2 = width / 2, depth / 2
    parts = [PartSpec("top", [box((-w2, -d2, height - top_t), (w2, d2, height))], [color],
                      "wood")]
    for sx in (-1, 1):
        for sy in (-1, 1):
            cx, cy = sx * (w2 - inset - leg / 2), sy * (d2 - inset - leg / 2)
            mesh = box((cx - leg / 2, cy - leg / 2, 0.0), (cx + leg / 2, cy + leg / 2,
                                                          height - top_t))
            parts.append(PartSpec("leg", [mesh], [color], "wood"))
    return AssetSpec("table", parts)


def make_mug(rng: np.random.Generator | None = None, radius: float = 0.04,
             height: float = 0.10, wall: float = 0.004, sections: int = 32) -> AssetSpec:
    """Mug: a hollow ceramic cylinder (wall + base), bottom at z = 0."""
    base_t = 0.005
    base = trimesh.creation.cylinder(radius=radius, height=base_t, sections=sections)
    base.apply_translation((0.0, 0.0, base_t / 2))
    wall_mesh = trimesh.creation.annulus(r_min=radius - wall, r_max=radius,
                                         height=height - base_t, sections=sections)
    wall_mesh.apply_translation((0.0, 0.0, base_t + (height - base_t) / 2))
    color = _shade(MUG_RED, rng)
    return AssetSpec("mug", [PartSpec("body", [base, wall_mesh], [color, color], "ceramic")])


def make_box(rng: np.random.Generator | None = None, size: tuple[float, float, float] = (
        0.22, 0.16, 0.10), wall: float = 0.003) -> AssetSpec:
    """A closed thin-walled plastic box, bottom at z = 0 (six non-overlapping panels)."""
    sx, sy, sz = size[0] / 2, size[1] / 2, size[2]
    w = wall
    meshes = [
        box((-sx, -sy, 0.0), (sx, sy, w)),
        box((-sx, -sy, sz - w), (sx, sy, sz)),
        box((-sx, -sy, w), (-sx + w, sy, sz - w)),
        box((sx - w, -sy, w), (sx, sy, sz - w)),
        box((-sx + w, -sy, w), (sx - w, -sy + w, sz - w)),
        box((-sx + w, sy - w, w), (sx - w, sy, sz - w)),
    ]
    color = _shade(BOX_BLUE, rng)
    return AssetSpec("box", [PartSpec("body", meshes, [color] * 6, "plastic")])
