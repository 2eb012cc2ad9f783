"""The layering rules of ``docs/architecture.md``, checked on the source.

The core holds the method and never imports a plugin or the benchmark package: plugins are
found through the registry, subcommands through the ``physgraph_commands`` hook. Imports
inside functions count too.
"""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CORE = REPO / "physgraph_core"
OUTSIDE = ("physgraph_plugins", "physgraph_bench")



def _imports(path: Path, package: str | None = None) -> set[str]:
    """Every module an ``import`` or ``from ... import`` in the file names (any depth);
    relative ones resolved when the file's ``package`` is given."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
        elif isinstance(node, ast.ImportFrom) and node.level > 0 and package:
            base = package.split(".")[:len(package.split(".")) - (node.level - 1)]
            out.add(".".join(base + ([node.module] if node.module else [])))
    return out


def _package_of(path: Path) -> str:
    """The package a module file belongs to (``__init__.py``: its own folder's)."""
    return ".".join(path.relative_to(REPO).parent.parts)


def test_the_core_never_imports_a_plugin_or_the_benchmark() -> None:
    sites = {(str(p.relative_to(CORE)), m) for p in sorted(CORE.rglob("*.py"))
             for m in _imports(p) if m.split(".")[0] in OUTSIDE}
    assert sites == set(), "the core reaches plugins through the registry and hooks"


def test_the_pipeline_never_uses_the_plugin_toolkit() -> None:
    """``toolkit/`` serves plugins; the method's own stages do not depend on it."""
    for path in sorted((CORE / "pipeline").rglob("*.py")):
        used = {m for m in _imports(path, _package_of(path))
                if m.startswith("physgraph_core.toolkit")}
        assert not used, (str(path.relative_to(REPO)), used)


def test_the_import_scan_sees_imports_inside_functions(tmp_path: Path) -> None:
    src = tmp_path / "m.py"
    src.write_text("import os\n\ndef f():\n    from physgraph_plugins.x import y\n"
                   "    import physgraph_bench.z\n    from . import local\n")
    assert _imports(src) == {"os", "physgraph_plugins.x", "physgraph_bench.z"}
    assert _imports(src, "physgraph_core.pipeline") >= {"physgraph_core.pipeline"}


def _family_of(path: Path, node: ast.stmt) -> list[str]:
    """The plugin families a module-level import in ``plugins/<family>/...`` reaches
    (absolute ``physgraph_plugins.X`` or relative ``..X``)."""
    pkg = list(path.relative_to(REPO / "plugins").parent.parts)  # e.g. ["embedders"]
    if isinstance(node, ast.Import):
        return [a.name.split(".")[1] for a in node.names
                if a.name.startswith("physgraph_plugins.")]
    if not isinstance(node, ast.ImportFrom):
        return []
    if node.level == 0:
        parts = (node.module or "").split(".")
        return [parts[1]] if parts[0] == "physgraph_plugins" and len(parts) > 1 else []
    base = pkg[:len(pkg) - (node.level - 1)] if node.level - 1 <= len(pkg) else []
    target = base + (node.module.split(".") if node.module else [])
    if target:
        return [target[0]]
    return [a.name for a in node.names]  # "from .. import exporters"


# (family, family it imports at module level): the learned reasoner extends the rule
# reasoner; the SAM part segmenter reuses the SAM detector's ONNX session and prompts
KNOWN_FAMILY_LINKS = {("learned", "reasoners"), ("part_segmenters", "detectors")}


def test_plugin_families_do_not_import_each_other_at_module_level() -> None:
    """A detector module does not import an exporter module (and so on) when imported:
    a family's optional dependencies stay its own; shared helpers live in the core (or
    ``plugins/onnx_session.py``). The known links can only go."""
    families = {p.name for p in (REPO / "plugins").iterdir()
                if p.is_dir() and (p / "__init__.py").is_file()}
    links = set()
    for fam in sorted(families):
        for path in (REPO / "plugins" / fam).rglob("*.py"):
            tree = ast.parse(path.read_text(encoding="utf-8"))
            for node in tree.body:  # module level only
                links.update((fam, other) for other in _family_of(path, node)
                             if other in families and other != fam)
    assert links == KNOWN_FAMILY_LINKS
