"""Meta-World's MuJoCo object models as articulated scene assets, scaled to real sizes.

Meta-World's objects (``$PHYSGRAPH_DATA/metaworld_objects/objects/NAME.xml``) are
modelled at tabletop scale for a robot arm (a drawer case is about 0.2 m wide), inside a
scene of their own (each file includes ``../scene/basic_scene.xml``: a table, a
retaining wall and a floor). ``METAWORLD_TABLE`` has one row per file that makes a
plausible household object, with the scale that gives it a real size (a one-drawer
chest, a steel cabinet, a window, a laptop ...), its asset label (the rules reasoner's
category where one fits), its placement for ``compose.py``, part labels where the body
names say nothing ("laptoplid_link" is a lid) and materials.

Loading (``metaworld_asset``) leaves the scene's table and wall out, keeps only the
visible geom groups (collision boxes are group 4), tints textured geoms by their
texture, and scales lengths, joint origins and prismatic ranges by ``scale`` and the
MJCF body masses by its cube (revolute ranges, joint types and axes unchanged). Three
fixes of the files' conventions follow: every object faces the robot, at file -y, which
becomes the asset's front (the loader's front cue, the side parts open towards, is the
back for buttons, which push in, and the side for window_horiz's sash, whose handle
makes it look like a drawer); the laptop is modelled open (lid upright at zero), so it
is closed at its joint's upper limit; the box's lid is a free body in the file (a lift-off lid), which becomes a
vertical slide of ``free_lift`` file metres. No other joint is dropped or welded.
``LEFT_OUT`` says why the other files are not in the table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from physgraph_core.errors import InputError
from physgraph_core.types import JointType
from .assets import AssetSpec, JointSpec

FOLDER = "metaworld_objects/objects"  # relative to the shared data folder
SCENE_BODIES = ("tablelink", "RetainingWall")  # from ../scene/basic_scene.xml
VISIBLE_GROUPS = (0, 1, 2)  # MuJoCo's viewer default; Meta-World's collision geoms: 4
FILE_FRONT = np.array([0.0, -1.0, 0.0])  # the robot sits at -y, facing +y


@dataclass(frozen=True)
class MetaWorldRow:
    """One usable Meta-World file and how it becomes a scene asset.

    ``joints``: the articulated joint types the asset has (parents first), for checks;
    ``size``: the (width, depth, height) the scaled asset has, metres, rounded (for
    docs and tests); ``part_labels``: body or joint name -> part label;
    ``materials``: part label -> material; ``close_upper``: part labels whose joint is
    closed at its upper limit (the file models it open); ``free_lift``: range of the
    vertical slide a free joint becomes (file metres)."""

    name: str
    label: str
    scale: float
    placement: str  # "wall" | "floor" | "surface", as compose.py places them
    joints: tuple[JointType, ...]
    size: tuple[float, float, float]
    part_labels: tuple[tuple[str, str], ...] = ()
    materials: tuple[tuple[str, str], ...] = ()
    close_upper: tuple[str, ...] = ()
    free_lift: float | None = None
    note: str = ""

    @property
    def path(self) -> str:
        """The file, relative to the shared data folder."""
        return f"{FOLDER}/{self.name}.xml"


def _row(name: str, label: str, scale: float, placement: str, joints: tuple[JointType, ...],
         size: tuple[float, float, float], labels: dict[str, str] | None = None,
         materials: dict[str, str] | None = None, **kw: object) -> MetaWorldRow:
    return MetaWorldRow(name, label, scale, placement, joints, size,
                        tuple((labels or {}).items()), tuple((materials or {}).items()),
                        **kw)  # type: ignore[arg-type]


METAWORLD_TABLE: tuple[MetaWorldRow, ...] = (
    _row("drawer", "chest_of_drawers", 3.0, "wall", ("prismatic",), (0.71, 0.8, 0.5),
         materials={"body": "wood", "drawer": "wood"},
         note="one-drawer chest (a bedside chest); the U handle stands 0.27 m proud"),
    _row("doorlockB", "cabinet", 2.0, "wall", ("revolute",), (0.98, 0.7, 0.6),
         materials={"body": "steel", "door": "steel"},
         note="a one-door steel cabinet (Meta-World's safe for door-open)"),
    _row("doorlockA", "safe", 1.0, "surface", ("revolute",), (0.49, 0.35, 0.3),
         labels={"lock_link": "knob"}, materials={"body": "steel", "knob": "steel"},
         note="a small safe at file size: its door is welded in the file, only the lock "
              "turns (about the door's normal)"),
    _row("window", "window", 2.5, "wall", ("prismatic",), (0.97, 0.41, 1.2),
         labels={"window_slide": "door"}, materials={"body": "pvc", "door": "glass"},
         note="sash window on its sill: the lower sash (label 'door': the sliding panel "
              "closing the opening) slides up 0.5 m"),
    _row("window_horiz", "window", 2.5, "wall", ("prismatic",), (1.25, 0.41, 0.96),
         labels={"windowb_a": "door"}, materials={"body": "pvc", "door": "glass"},
         note="sliding window: one sash slides sideways 0.5 m, the other is fixed"),
    _row("laptop", "laptop", 0.85, "surface", ("revolute",), (0.34, 0.26, 0.04),
         labels={"laptoplid_link": "lid"},
         materials={"body": "aluminum", "lid": "aluminum"},
         close_upper=("lid",), note="the file's zero is the lid upright: closed at 90 deg"),
    _row("box", "box", 1.5, "surface", ("prismatic",), (0.34, 0.34, 0.25),
         labels={"top_link": "lid"}, materials={"body": "wood", "lid": "wood"},
         free_lift=0.1, note="storage box with a lift-off lid (a free body in the file): "
                             "a vertical slide of 0.15 m"),
    _row("coffeemachine", "coffee_machine", 1.0, "surface", ("prismatic",),
         (0.2, 0.32, 0.37), labels={"cmbutton": "button"},
         materials={"body": "plastic", "button": "plastic"},
         note="espresso-machine size already; the button pushes in 3 cm"),
    _row("buttonbox", "button_box", 0.5, "surface", ("prismatic",), (0.12, 0.15, 0.12),
         materials={"body": "plastic", "button": "plastic"},
         note="an emergency-stop box (the file's is 0.24 m): the button pushes in 3 cm"),
    _row("faucet", "faucet", 1.75, "surface", ("revolute",), (0.16, 0.41, 0.25),
         labels={"faucet_link2": "handle"}, materials={"body": "steel", "handle": "steel"},
         note="single-lever faucet: head and lever turn +-90 deg about the vertical"),
    _row("dial", "dial", 1.0, "surface", ("revolute",), (0.1, 0.1, 0.07),
         labels={"knob_Joint_1": "knob"}, materials={"knob": "aluminum"},
         note="a 10 cm rotary dial, one part: the whole dial turns (no fixed base)"),
    _row("lever", "lever", 1.0, "surface", ("revolute",), (0.2, 0.32, 0.33),
         labels={"LeverAxis": "handle"}, materials={"body": "steel", "handle": "steel"},
         note="a pull lever on its stand: 90 deg down"),
    _row("handle_press", "handle_press", 1.0, "surface", ("prismatic",), (0.23, 0.35, 0.22),
         labels={"handle_link": "handle"}, materials={"body": "steel", "handle": "steel"},
         note="a press whose handle slides 10 cm down (a slide in the file, not a hinge)"),
    _row("shelf", "shelf", 2.0, "wall", (), (0.48, 0.42, 1.32),
         materials={"body": "wood"}, note="fixed bookcase: no joint in the file"),
)

LEFT_OUT: dict[str, str] = {
    **{n: "a loose object (free joint), not articulated" for n in (
        "assembly_peg", "block", "block_cyl", "club", "hammer", "mug", "peg_block",
        "plug", "soccer_ball", "sphere", "stick")},
    **{n: "a rigid object or target without joints (task prop)" for n in (
        "basketball", "basketballhoop", "binA", "binB", "objA", "plug_wall", "puck_goal",
        "shelfb", "soccer_goal", "wall")},
    "puck": "its two slides are the task's planar position helpers, not an articulation",
    "thermos": "its two slides are the task's planar position helpers, not an articulation",
    "hammerblock": "a nail in a block (the slide is the nail driven in): no household part",
    "peg_insert": "a loose peg (free joint) drawn by collision geometry only",
    "table": "does not compile: its default class 'main' clashes with the scene's",
    "table_hole": "does not compile: its default class 'main' clashes with the scene's",
    "xyz_base": "the Sawyer robot, not an object",
}

METAWORLD_ASSETS: tuple[str, ...] = tuple(r.path for r in METAWORLD_TABLE)
_BY_NAME = {r.name: r for r in METAWORLD_TABLE}


def is_metaworld_file(path: str | Path) -> bool:
    """Whether ``path`` is a top-level file of Meta-World's object folder."""
    p = Path(path)
    return p.parent.name == "objects" and p.parent.parent.name == "metaworld_objects" \
        and p.suffix.lower() == ".xml"


def metaworld_row(path: str | Path) -> MetaWorldRow | None:
    """The table row of a Meta-World file; None for any other file.

    A Meta-World file left out of the table raises ``InputError`` with the reason."""
    if not is_metaworld_file(path):
        return None
    p = Path(path)
    row = _BY_NAME.get(p.stem)
    if row is None:
        why = LEFT_OUT.get(p.stem, "not in the table of usable Meta-World objects")
        raise InputError(f"Meta-World object {p.stem!r} is not usable as a scene asset: "
                         f"{why}", path=p)
    return row


def metaworld_scale(path: str | Path) -> float | None:
    """The scale factor of a Meta-World file (None for any other file)."""
    row = metaworld_row(path)
    return None if row is None else row.scale


def metaworld_placement(path: str | Path) -> str | None:
    """Where ``compose.py`` puts a Meta-World file's asset (None for any other file)."""
    row = metaworld_row(path)
    return None if row is None else row.placement


# --- fixes after loading ---------------------------------------------------------------


def _subtree(asset: AssetSpec, k: int) -> list[int]:
    out = [k]
    for i, p in enumerate(asset.parts):
        if i > k and p.attached_to in out:
            out.append(i)
    return out


def _close_at_upper(asset: AssetSpec, k: int) -> None:
    """Bake part ``k``'s joint at its upper limit: that becomes zero, opening positive."""
    j = asset.parts[k].joint
    if j is None:
        raise ValueError(f"part {k} has no joint")
    lo, hi = j.limits
    mot = j.motion(hi)
    for i in _subtree(asset, k):
        p = asset.parts[i]
        p.meshes = [m.copy().apply_transform(mot) for m in p.meshes]
        if i != k and p.joint is not None:
            p.joint = p.joint.transformed(mot)
    asset.parts[k].joint = JointSpec(j.type, -j.axis, j.origin, (0.0, hi - lo))


def _transform(asset: AssetSpec, tf: np.ndarray) -> None:
    """Move the whole asset (meshes, joints, file map) by the rigid 4x4 ``tf``."""
    for p in asset.parts:
        p.meshes = [m.copy().apply_transform(tf) for m in p.meshes]
        if p.joint is not None:
            p.joint = p.joint.transformed(tf)
    if asset.frame_from_file is not None:
        asset.frame_from_file = tf @ asset.frame_from_file


def _face_file_front(asset: AssetSpec) -> None:
    """Turn the asset about z so the file's front (-y) is its front, then re-centre."""
    if asset.frame_from_file is not None:
        d = asset.frame_from_file[:3, :3] @ FILE_FRONT
        yaw = -math.pi / 2 - math.atan2(float(d[1]), float(d[0]))
        quarter = round(yaw / (math.pi / 2))
        if abs(yaw - quarter * math.pi / 2) < 1e-6:  # axis-aligned: an exact turn
            c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][quarter % 4]
        else:
            c, s = math.cos(yaw), math.sin(yaw)
        if (c, s) != (1, 0):
            rot = np.eye(4)
            rot[:2, :2] = [[c, -s], [s, c]]
            _transform(asset, rot)
    lo, hi = asset.bounds()
    if np.abs([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]).max() > 1e-12:
        shift = np.eye(4)
        shift[:3, 3] = [-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]]
        _transform(asset, shift)


def metaworld_asset(path: str | Path) -> AssetSpec:
    """The scaled, labelled asset of a usable Meta-World file (see the module doc)."""
    from .mjcf_asset import load_mjcf_asset

    row = metaworld_row(path)
    if row is None:
        raise InputError("not a Meta-World object file "
                         "(metaworld_objects/objects/NAME.xml)", path=Path(path))
    asset = load_mjcf_asset(path, label=row.label, materials=dict(row.materials),
                            scale=row.scale, exclude_bodies=SCENE_BODIES,
                            geom_groups=VISIBLE_GROUPS, part_labels=dict(row.part_labels),
                            free_lift=row.free_lift, texture_colors=True)
    for lab in row.close_upper:
        for k, p in enumerate(asset.parts):
            if p.label == lab and p.joint is not None:
                _close_at_upper(asset, k)
    _face_file_front(asset)
    return asset


__all__ = ["FOLDER", "LEFT_OUT", "METAWORLD_ASSETS", "METAWORLD_TABLE", "MetaWorldRow",
           "SCENE_BODIES", "is_metaworld_file", "metaworld_asset", "metaworld_placement",
           "metaworld_row", "metaworld_scale"]
