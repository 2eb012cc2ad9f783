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
import re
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
# config keys that never change a result: left out of the resume digest
NOT_RESULTS = ("progress", "report")
_SECRET_KEY = re.compile(r"(api_?key|token|secret|password|passwd|credential)", re.I)
_URL_USER = re.compile(r"(?<=://)[^/@\s]+@")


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
        top = subprocess.run(["git", "-C", str(here), "rev-parse", "--show-toplevel"],
                             capture_output=True, text=True, timeout=10, check=True)
        if not (Path(top.stdout.strip()) / "physgraph_core").is_dir():
            return None  # an installed copy inside some other repository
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


def input_digest(root: Path, exclude: Path | None = None) -> dict[str, Any]:
    """One SHA-256 over every file under ``root`` (relative path and content hash, in
    sorted order), with the count and bytes; top-level files are listed one by one.
    ``exclude``: a folder inside ``root`` left out (a run written into its data folder).
    Costs one read of the data (about 1 GB/s)."""
    root = Path(root)
    skip = Path(exclude).resolve() if exclude is not None else None
    files = [root] if root.is_file() else sorted(
        p for p in root.rglob("*")
        if p.is_file() and (skip is None or skip not in p.resolve().parents))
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


def config_digest(config: Mapping[str, Any], *, drop: tuple[str, ...] = (),
                  **extra: Any) -> str:
    """A run's identity for resuming: the resolved config (without the keys that change
    no result, ``NOT_RESULTS``, nor ``drop``: dotted keys), the code revision and
    ``extra`` (a scene's name and input fingerprint), as canonical JSON, hashed. Equal
    digests mean the finished outputs can be kept."""
    import copy
    import json

    cfg = copy.deepcopy(dict(config))
    for key in (*NOT_RESULTS, *drop):
        node: Any = cfg
        *parents, leaf = key.split(".")
        for name in parents:
            node = node.get(name) if isinstance(node, Mapping) else None
        if isinstance(node, dict):
            node.pop(leaf, None)
    git = git_revision()
    ident = {"config": cfg, "code": git["revision"] if git else package_versions(("physgraph",)),
             **extra}
    text = json.dumps(ident, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def input_fingerprint(path: Path | str | None) -> str | None:
    """A cheap stand-in for the input hash in the resume digest: every file's relative
    path, size and modification time under ``path`` (regenerated data re-runs)."""
    if path is None or not Path(str(path)).exists():
        return None
    root = Path(str(path))
    files = [root] if root.is_file() else sorted(p for p in root.rglob("*") if p.is_file())
    h = hashlib.sha256()
    for p in files:
        st = p.stat()
        h.update(f"{p.relative_to(root) if p != root else p.name}\0{st.st_size}\0"
                 f"{st.st_mtime_ns}\n".encode())
    return h.hexdigest()[:16]


def redact(value: Any) -> Any:
    """The config as it may be saved: values of key-, token- or password-like keys
    replaced, and user:password@ removed from URLs (a resolved ``${oc.env:...}`` may hold
    a secret). Names of environment variables (``*_env``) are kept."""
    if isinstance(value, Mapping):
        return {k: ("<redacted>" if _SECRET_KEY.search(str(k)) and not str(k).endswith("_env")
                    and v not in (None, "") else redact(v)) for k, v in value.items()}
    if isinstance(value, list):
        return [redact(v) for v in value]
    if isinstance(value, str):
        return _URL_USER.sub("<redacted>@", value)
    return value


# ``key=value`` inside a string (Hydra's override lists and override_dirname)
_ASSIGNMENT = re.compile(r"(?P<key>[+~]*[\w.]+)=(?P<value>[^,\s]*)")


def _redact_assignments(text: str) -> str:
    def one(m: re.Match[str]) -> str:
        key = m.group("key")
        leaf = key.rsplit(".", 1)[-1]
        if _SECRET_KEY.search(leaf) and not leaf.endswith("_env") and m.group("value"):
            return f"{key}=<redacted>"
        return m.group(0)

    return _ASSIGNMENT.sub(one, text)


def _redact_snapshot(value: Any) -> Any:
    """``redact`` plus ``key=value`` strings (overrides): what a ``.hydra`` file may keep."""
    value = redact(value)
    if isinstance(value, Mapping):
        return {k: _redact_snapshot(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_redact_snapshot(v) for v in value]
    if isinstance(value, str):
        return _redact_assignments(value)
    return value


def redact_hydra_snapshot(folder: Path) -> list[Path]:
    """Rewrite Hydra's ``.hydra/*.yaml`` in ``folder`` without secrets (a key-like value or
    credentials in a URL given on the command line); returns the files changed."""
    import yaml

    from .atomic import write_text

    changed = []
    for name in ("config.yaml", "overrides.yaml", "hydra.yaml"):
        path = Path(folder) / name
        if not path.is_file():
            continue
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
        safe = _redact_snapshot(data)
        if safe != data:
            write_text(path, yaml.safe_dump(safe, sort_keys=False, allow_unicode=True))
            changed.append(path)
    return changed


def llm_cache_counts(usage: Mapping[str, Any] | None) -> dict[str, int] | None:
    """Cache hits and misses (answers fetched from the model) of a model-backed reasoner."""
    if not usage:
        return None
    return {"hits": int(usage.get("cache_hits", 0)), "misses": int(usage.get("calls", 0))}


def run_provenance(config: Mapping[str, Any], data_root: Path | None,
                   run_info: Mapping[str, Any], out_dir: Path | None = None,
                   digest: str | None = None) -> dict[str, Any]:
    """The ``provenance.json`` record of one run (``run_info``: the builder's timings,
    stage seconds and reasoner usage; ``digest``: the resume digest it ran under)."""
    from . import __version__

    return {
        "physgraph": __version__,
        "git": git_revision(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "packages": package_versions(),
        "config_digest": digest or config_digest(config),
        "seeds": seeds(config),
        "input": input_digest(data_root, out_dir) if data_root is not None else None,
        "llm_cache": llm_cache_counts(run_info.get("reasoner_usage")),
        **run_info,
        "config": redact(config),
    }
