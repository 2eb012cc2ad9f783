"""Is the method's output unchanged? Byte digests of the demo's graph and the ci suite's
metrics, recorded before a refactor and compared after it.

    python scripts/behaviour_check.py record BASE_DIR [--ci SUITE_DIR]
    python scripts/behaviour_check.py compare BASE_DIR [--ci SUITE_DIR]

``record`` runs ``physgraph demo`` (the demo scene, default pipeline) and ``physgraph run``
with the default pipeline on every scene of the ci suite (``physgraph bench-data --suite
ci``; written to a temporary folder when ``--ci`` is not given), and keeps in BASE_DIR the
demo's ``scene_graph.json``, each ci scene's ``metrics.json`` and ``digests.json`` (their
SHA-256). ``compare`` does the same into a temporary folder and exits 1 naming every file
whose bytes differ (with the first differing line). Nothing here is timed: the graph and
the metrics hold no times (those are in ``provenance.json``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

PHYSGRAPH = [sys.executable, "-m", "physgraph_core.cli.main"]
WORK = Path(tempfile.gettempdir()) / "physgraph_behaviour"


def _run(*args: str) -> None:
    env = {**os.environ, "TQDM_DISABLE": "1"}
    res = subprocess.run([*PHYSGRAPH, *args], capture_output=True, text=True, env=env)
    if res.returncode not in (0,):
        sys.exit(f"physgraph {' '.join(args)} failed ({res.returncode}):\n{res.stderr[-2000:]}")


def produce(out: Path, ci: Path | None) -> dict[str, str]:
    """The files to compare, written under ``out``; their digests by relative name."""
    out.mkdir(parents=True, exist_ok=True)
    tmp_dir = WORK  # one fixed folder: the graph's provenance names the scene's path
    shutil.rmtree(tmp_dir, ignore_errors=True)
    try:
        _run("demo", "--out", str(tmp_dir / "demo"), "exporter=[json]", "progress=false")
        files = {"demo_scene_graph.json": tmp_dir / "demo" / "run" / "scene_graph.json"}
        if ci is None:
            ci = tmp_dir / "ci"
            _run("bench-data", "--suite", "ci", "--out", str(ci))
        for scene in sorted(p for p in ci.iterdir() if (p / "gt").is_dir()):
            run = tmp_dir / "runs" / scene.name
            _run("run", f"dataset.path={scene}", f"hydra.run.dir={run}", "exporter=[json]",
                 "progress=false")
            files[f"ci_{scene.name}_metrics.json"] = run / "metrics.json"
        digests = {}
        for name, path in files.items():
            data = path.read_bytes()
            (out / name).write_bytes(data)
            digests[name] = hashlib.sha256(data).hexdigest()
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)
    (out / "digests.json").write_text(json.dumps(digests, indent=2) + "\n")
    return digests


def _first_difference(a: Path, b: Path) -> str:
    for k, (x, y) in enumerate(zip(a.read_text().splitlines(), b.read_text().splitlines()), 1):
        if x != y:
            return f"line {k}: {x.strip()[:80]!r} -> {y.strip()[:80]!r}"
    return "lengths differ"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("record", "compare"))
    ap.add_argument("base", type=Path, help="folder of the recorded files")
    ap.add_argument("--ci", type=Path, default=None, help="an existing ci suite folder")
    args = ap.parse_args()
    if args.mode == "record":
        digests = produce(args.base, args.ci)
        print(f"recorded {len(digests)} files in {args.base}")
        return
    base = json.loads((args.base / "digests.json").read_text())
    with tempfile.TemporaryDirectory(prefix="behaviour_now_") as tmp:
        now = produce(Path(tmp), args.ci)
        changed = sorted(n for n in base.keys() | now.keys() if base.get(n) != now.get(n))
        for name in changed:
            where = (_first_difference(args.base / name, Path(tmp) / name)
                     if name in base and name in now else "missing on one side")
            print(f"CHANGED {name}: {where}")
    if changed:
        sys.exit(1)
    print(f"identical: {len(base)} files")


if __name__ == "__main__":
    main()
