"""Ground-truth material constants: the FreeCAD card subset in the shared data folder.

The benchmark's ground truth must not depend on the pipeline it measures, so these
constants are read here from ``materials_freecad/freecad_cards_subset.csv`` (one row per
FreeCAD material card, with its path and commit), not from the rule reasoner's knowledge
base. An embedded copy of the same rows keeps the generator working without the data
folder. FreeCAD has no card for ceramics; porcelain carries its own citation.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

from physgraph_core.types import Material

_CSV_REL = Path("materials_freecad") / "freecad_cards_subset.csv"
_CARDS = "src/Mod/Material/Resources/Materials/Standard/"

# Short material name -> row name in the FreeCAD subset CSV.
FREECAD_ROWS: dict[str, str] = {
    "glass": "Glass (soda-lime)",
    "wood": "Wood (construction)",
    "plastic": "ABS",
    "polypropylene": "Polypropylene",
    "pet": "PET",
    "pvc": "PVC",
    "polycarbonate": "PC-Molded",
    "steel": "Steel-Generic",
    "aluminum": "Aluminum Generic",
    "concrete": "Concrete (C-25)",
}

# Embedded copies of the CSV rows (used only when the data folder is absent):
# density kg/m3, E MPa, nu, card path, commit.
_FALLBACK: dict[str, tuple[float, float, float, str, str]] = {
    "Glass (soda-lime)": (2520.0, 72000.0, 0.22, _CARDS + "Glass/Glass-Generic.FCMat",
                          "7172d2a164c3a6cae650bb1b30dc569b8d1fde68"),
    "Wood (construction)": (700.0, 12000.0, 0.05, _CARDS + "Wood/Wood-Generic.FCMat",
                            "84a169ef373da7476cedf278e057f035ade7569b"),
    "ABS": (1060.0, 2300.0, 0.37, _CARDS + "Thermoplast/ABS-Generic.FCMat",
            "1da9723cbbfed4b62509c20a8eff9d8e9152ce71"),
    "Polypropylene": (916.0, 1470.0, 0.44, _CARDS + "Thermoplast/PP-Generic.FCMat",
                      "f6184a079521054932626b394a841219fda310d6"),
    "PET": (1380.0, 3150.0, 0.36, _CARDS + "Thermoplast/PET-Generic.FCMat",
            "db8be091c8eeb8b024ad080822b98f4168564807"),
    "PVC": (1380.0, 2800.0, 0.38, _CARDS + "Thermoplast/PVC-Generic.FCMat",
            "22307ae705934af605158752b6a19e1db8eb5a51"),
    "PC-Molded": (1200.0, 2200.0, 0.37, _CARDS + "Thermoplast/PC-Molded.FCMat",
                  "5b0245054eb016af7aba99409ebfe7a8e9245d50"),
    "Steel-Generic": (7900.0, 200000.0, 0.3, _CARDS + "Metal/Steel/Steel-Generic.FCMat",
                      "22307ae705934af605158752b6a19e1db8eb5a51"),
    "Aluminum Generic": (2700.0, 70000.0, 0.35,
                         _CARDS + "Metal/Aluminum/Aluminum-Generic.FCMat",
                         "52e6626f5776668f5f3087eb3f4599528da6951d"),
    "Concrete (C-25)": (2400.0, 32000.0, 0.17, _CARDS + "Aggregate/Concrete-Generic.FCMat",
                        "57eb78a092d677899f9ed3027864a9f7a93740b2"),
}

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
        rho, e_mpa, nu, path, commit = _FALLBACK[card]
        where = "embedded copy of freecad_cards_subset.csv"
    return Material(
        name=short,
        youngs_modulus_pa=e_mpa * 1e6,
        poisson_ratio=nu,
        density_kg_m3=rho,
        source=f"FreeCAD material card '{card}' (FreeCAD/FreeCAD {path} @ {commit[:10]}; {where})",
    )


def load_materials(root: Path | None = None) -> dict[str, Material]:
    """Materials by short name (``FREECAD_ROWS`` keys plus "ceramic")."""
    csv_path = (root or data_dir()) / _CSV_REL
    rows: dict[str, dict[str, str]] = {}
    if csv_path.is_file():
        with csv_path.open(newline="", encoding="utf-8") as fh:
            rows = {r["name"]: r for r in csv.DictReader(fh)}
    out = {short: _freecad_material(short, rows.get(card), card)
           for short, card in FREECAD_ROWS.items()}
    out["ceramic"] = CERAMIC
    return out


__all__ = ["CERAMIC", "FREECAD_ROWS", "data_dir", "load_materials"]
