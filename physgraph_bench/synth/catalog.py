"""What the scene composer can place: procedural furniture and asset files (URDF, MJCF).

Asset files are loaded once per process (``functools.lru_cache``) and normalised to the
project's asset frame by their loaders; a file asset goes against a wall when it is taller
than ``SMALL_MAX_HEIGHT``, else on a surface. Meta-World's object files are scaled,
labelled and placed by their row of ``metaworld.METAWORLD_TABLE``, as PartNet-Mobility
objects are scaled to their category's height. Entry names are file names ("fridge.urdf";
with the folder for PartNet-Mobility's generic ``mobility.urdf``), apart from the
procedural categories' names ("fridge"), so a suite can require either.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from physgraph_core.errors import InputError
from .assets import AssetSpec
from .compose import AssetEntry

SMALL_MAX_HEIGHT = 0.5  # m
# PartNet-Mobility objects are normalised to unit size: scale them to a typical height
# for their category (meta.json "model_cat"); metres.
PARTNET_HEIGHTS: dict[str, float] = {"Bottle": 0.26, "Mug": 0.10, "Kettle": 0.25,
                                     "StorageFurniture": 0.9, "Microwave": 0.3}
PARTNET_DEFAULT_HEIGHT = 0.3
URDF_SUFFIXES = (".urdf",)
MJCF_SUFFIXES = (".xml", ".mjcf")


def procedural_entries() -> list[AssetEntry]:
    """One entry per category of the procedural furniture catalogue."""
    from . import furniture

    return [AssetEntry(name=name, build=builder, placement=furniture.placement(name),
                       interiors=furniture.interiors)
            for name, builder in furniture.PROCEDURAL_ASSETS.items()]


def expand_asset_paths(paths: Sequence[Path]) -> list[Path]:
    """Files as given; folders searched recursively for URDF and MJCF files (sorted)."""
    out: list[Path] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            found = sorted(q for q in p.rglob("*") if q.suffix.lower() in
                           URDF_SUFFIXES + MJCF_SUFFIXES)
            if not found:
                raise InputError("no URDF or MJCF files in the asset folder", path=p)
            out.extend(found)
        elif p.is_file():
            out.append(p)
        else:
            raise InputError("asset file not found", path=p)
    return out


def entry_name(path: Path) -> str:
    """The file name ("fridge.urdf"), with its folder for PartNet-Mobility's generic
    "mobility.urdf"; the suffix keeps file entries apart from procedural categories
    ("fridge" is the procedural fridge)."""
    return f"{path.parent.name}/{path.name}" if path.stem == "mobility" else path.name


def _partnet_scale(urdf: Path) -> float:
    """Scale factor for a PartNet-Mobility URDF (1 for any other URDF)."""
    import json

    meta = urdf.parent / "meta.json"
    if urdf.name != "mobility.urdf" or not meta.is_file():
        return 1.0
    from .urdf_asset import load_urdf_asset

    cat = json.loads(meta.read_text(encoding="utf-8")).get("model_cat", "")
    lo, hi = load_urdf_asset(urdf).bounds()
    return PARTNET_HEIGHTS.get(cat, PARTNET_DEFAULT_HEIGHT) / float(hi[2] - lo[2])


@functools.lru_cache(maxsize=64)
def _load(path: str) -> AssetSpec:
    p = Path(path)
    if p.suffix.lower() in URDF_SUFFIXES:
        from .urdf_asset import load_urdf_asset

        return load_urdf_asset(p, scale=_partnet_scale(p))
    if p.suffix.lower() in MJCF_SUFFIXES:
        from .metaworld import is_metaworld_file, metaworld_asset
        from .mjcf_asset import load_mjcf_asset

        if is_metaworld_file(p):
            return metaworld_asset(p)
        return load_mjcf_asset(p)
    raise InputError(f"unknown asset format {p.suffix!r}: expected .urdf or an MJCF .xml",
                     path=p)


def file_entry(path: Path) -> AssetEntry:
    """An entry for one asset file (loaded now, so a bad file fails before rendering)."""
    from .metaworld import metaworld_placement

    asset = _load(str(Path(path).resolve()))
    lo, hi = asset.bounds()
    placement = metaworld_placement(Path(path).resolve()) or (
        "wall" if hi[2] - lo[2] > SMALL_MAX_HEIGHT else "surface")

    def build(rng: np.random.Generator, _asset: AssetSpec = asset) -> AssetSpec:
        return _asset

    return AssetEntry(name=entry_name(Path(path)), build=build, placement=placement)


def asset_entries(paths: Sequence[Path], procedural: bool = True
                  ) -> tuple[list[AssetEntry], list[str]]:
    """(entries, names of the file entries): procedural ones plus one per asset file."""
    files = [file_entry(p) for p in expand_asset_paths(paths)]
    entries = (procedural_entries() if procedural else []) + files
    if not entries:
        raise InputError("no assets to compose a scene from: give --assets or allow "
                         "procedural furniture")
    return entries, [e.name for e in files]


__all__ = ["asset_entries", "entry_name", "expand_asset_paths", "file_entry",
           "procedural_entries"]
