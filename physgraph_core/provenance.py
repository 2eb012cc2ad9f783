"""What a run was made from: config, seeds, package versions, git revision, input hashes.

Why: a figure in a paper table is only worth what can be rerun. ``provenance.json`` in
every run folder holds this record; ``scene_graph.json`` holds only what the method
computed (no timings, no cache counts), so equal inputs give byte-identical graphs.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import platform
import random
import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

# the distributions whose versions change results (and the launchers that ran the sweep)
PACKAGES = ("physgraph", "numpy", "scipy", "open3d", "opencv-python-headless", "mujoco",
            "trimesh", "networkx", "hydra-core", "omegaconf", "pluggy", "torch",
            "onnxruntime", "transformers", "sentence-transformers", "ultralytics",
            "open_clip_torch", "litellm", "hydra-joblib-launcher", "hydra-ray-launcher",
            "ray", "hydra-submitit-launcher")
_CHUNK = 1 << 20


def seed_everything(seed: int) -> None:
    """Seed the global generators a backend might use (Python, NumPy, torch if loaded)."""
    random.seed(seed)
    np.random.seed(seed % (2 ** 32))
    import sys

    torch = sys.modules.get("torch")  # only if some backend imported it already
    if torch is not None:
        torch.manual_seed(seed)


def package_versions(names: tuple[str, ...] = PACKAGES) -> dict[str, str]:
    """Installed versions of ``names`` (those not installed are left out)."""
    out = {}
    for name in names:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return out


def git_revision(path: Path | None = None) -> dict[str, Any] | None:
    """HEAD of the checkout holding the PhysGraph sources and whether tracked files
    differ from it; None for an installed (non-checkout) copy."""
    here = Path(path) if path is not None else Path(__file__).resolve().parent.parent
    try:
        rev = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return {"revision": rev, "dirty": bool(dirty)}


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(_CHUNK), b""):
            h.update(block)
    return h.hexdigest()


def input_digest(root: Path) -> dict[str, Any]:
    """One SHA-256 over every file under ``root`` (relative path and content hash, in
    sorted order), with the count and bytes; top-level files are listed one by one."""
    root = Path(root)
    files = [root] if root.is_file() else sorted(p for p in root.rglob("*") if p.is_file())
    h = hashlib.sha256()
    top: dict[str, str] = {}
    size = 0
    for p in files:
        rel = p.name if p == root else p.relative_to(root).as_posix()
        digest = file_sha256(p)
        h.update(f"{rel}\0{digest}\n".encode())
        size += p.stat().st_size
        if "/" not in rel:
            top[rel] = digest
    return {"root": str(root), "sha256": h.hexdigest(), "n_files": len(files), "bytes": size,
            "files": top}


def seeds(config: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Every config value whose key is ``seed`` (``pipeline.seed``, ``detector.seed``...)."""
    out: dict[str, Any] = {}
    for key, value in config.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(seeds(value, path + "."))
        elif key == "seed":
            out[path] = value
    return out


def config_digest(config: Mapping[str, Any]) -> str:
    """A run's identity for resuming: the resolved config as canonical JSON, hashed."""
    import json

    text = json.dumps(config, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def llm_cache_counts(usage: Mapping[str, Any] | None) -> dict[str, int] | None:
    """Cache hits and misses (answers fetched from the model) of a model-backed reasoner."""
    if not usage:
        return None
    return {"hits": int(usage.get("cache_hits", 0)), "misses": int(usage.get("calls", 0))}


def run_provenance(config: Mapping[str, Any], data_root: Path | None,
                   run_info: Mapping[str, Any]) -> dict[str, Any]:
    """The ``provenance.json`` record of one run (``run_info``: the builder's timings,
    stage seconds and reasoner usage)."""
    from . import __version__

    return {
        "physgraph": __version__,
        "git": git_revision(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "packages": package_versions(),
        "config_digest": config_digest(config),
        "seeds": seeds(config),
        "input": input_digest(data_root) if data_root is not None else None,
        "llm_cache": llm_cache_counts(run_info.get("reasoner_usage")),
        **run_info,
        "config": dict(config),
    }
