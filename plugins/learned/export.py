"""ONNX export of PerceptionNet, its model card, and the serving session.

Why: the learned backends run in onnxruntime (several times faster than torch eager on
these CPUs, and no torch needed at run time), and a fresh clone must run the shipped
weights with no training. So the export is checked against torch before it replaces the
old file, the card records the file's sha256 beside the training recipe, and opening
the model fails in one line that says what to install or which file is missing. The
session itself comes from ``plugins/onnx_session.py`` like every other ONNX backend.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from physgraph_core.atomic import publish, write_json
from physgraph_core.errors import ConfigError
from physgraph_core.optional import require

from ..onnx_session import open_session
from .model import OUTPUTS, PerceptionNet

__all__ = ["INPUTS", "export_onnx", "load_session", "read_model_card", "sha256",
           "write_model_card"]

INPUTS = ("rgb", "depth")
CARD_FORMAT = "physgraph-learned-model/1"


def _sample_inputs(size: tuple[int, int], seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    w, h = size
    gen = torch.Generator().manual_seed(seed)
    rgb = torch.rand(1, 3, h, w, generator=gen)
    depth = 0.5 + 3.0 * torch.rand(1, 1, h, w, generator=gen)
    return rgb, depth


def export_onnx(model: PerceptionNet, path: str | Path, size: tuple[int, int] = (320, 240), *,
                opset: int = 17, check: bool = True, atol: float = 1e-3, rtol: float = 1e-3
                ) -> dict[str, Any]:
    """Export ``model`` at the fixed input ``size`` = (w, h) to ``path``; check it in onnxruntime.

    Inputs ``rgb`` (1, 3, h, w) in [0, 1] and ``depth`` (1, 1, h, w) in metres; outputs
    named as in ``OUTPUTS``. With ``check``, every output must match torch within
    ``atol + rtol * |torch|`` or ``ValueError`` is raised and ``path`` is left as it was.
    Returns the max absolute difference per output and the export's size.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    w, h = int(size[0]), int(size[1])
    was_training = model.training
    model.eval()
    rgb, depth = _sample_inputs((w, h))
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")
            torch.onnx.export(model, (rgb, depth), str(tmp), input_names=list(INPUTS),
                              output_names=list(OUTPUTS), opset_version=opset, dynamo=False)
            ref = model(rgb, depth)
        _fix_output_shapes(tmp, {k: tuple(v.shape) for k, v in ref.items()})
        diffs: dict[str, float] = {}
        if check:
            session = load_session(tmp, threads=1)
            got = session.run(list(OUTPUTS), {"rgb": rgb.numpy(), "depth": depth.numpy()})
            bad = []
            for name, arr in zip(OUTPUTS, got):
                want = ref[name].numpy()
                if arr.shape != want.shape:
                    bad.append(f"{name} shape {arr.shape} != {want.shape}")
                    continue
                diffs[name] = float(np.abs(arr - want).max())
                if not np.allclose(arr, want, atol=atol, rtol=rtol):
                    bad.append(f"{name} differs by up to {diffs[name]:.3g}")
            if bad:
                raise ValueError(f"ONNX export of {path.name} does not match torch: "
                                 + "; ".join(bad))
        publish(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
        model.train(was_training)
    return {"size": [w, h], "opset": opset, "max_abs_diff": diffs,
            "bytes": path.stat().st_size}


def _fix_output_shapes(path: Path, shapes: Mapping[str, tuple[int, ...]]) -> None:
    """Write the fixed output shapes into the graph (the tracer leaves sliced ones symbolic)."""
    try:
        import onnx
    except ImportError:  # the file still runs; only its declared shapes stay symbolic
        return
    proto = onnx.load(str(path))
    for out in proto.graph.output:
        if out.name in shapes:
            dims = out.type.tensor_type.shape.dim
            for d, n in zip(dims, shapes[out.name]):
                d.Clear()
                d.dim_value = int(n)
    onnx.save(proto, str(path))


def sha256(path: str | Path) -> str:
    """The hex sha256 of a file."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _io_spec(path: Path) -> dict[str, list[dict[str, Any]]]:
    try:
        import onnx
    except ImportError:
        return {}
    graph = onnx.load(str(path), load_external_data=False).graph
    init = {i.name for i in graph.initializer}

    def spec(values: Sequence[Any]) -> list[dict[str, Any]]:
        return [{"name": v.name,
                 "shape": [d.dim_value or d.dim_param for d in v.type.tensor_type.shape.dim]}
                for v in values if v.name not in init]

    return {"inputs": spec(graph.input), "outputs": spec(graph.output)}


def write_model_card(path: str | Path, info: Mapping[str, Any]) -> Path:
    """Write the card of the ONNX file ``path`` beside it (``model.onnx`` -> ``model.json``).

    The card holds ``info`` (data recipe, seeds, steps, wall time, metrics) plus the
    file's name, size, sha256 and tensor names/shapes; returns the card's path.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"model card: the ONNX file {path} does not exist")
    card: dict[str, Any] = {"format": CARD_FORMAT, "file": path.name,
                            "sha256": sha256(path), "bytes": path.stat().st_size}
    card.update(_io_spec(path))
    card.update(dict(info))
    card_path = path.with_suffix(".json")
    write_json(card_path, json.loads(json.dumps(card, default=_jsonable)))
    return card_path


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, (np.integer, np.floating)):
        return obj.item()
    if isinstance(obj, (tuple, set, np.ndarray)):
        return list(obj)
    raise TypeError(f"model card: {type(obj).__name__} is not JSON-serialisable")


def read_model_card(path: str | Path, *, verify: bool = True) -> dict[str, Any]:
    """The card beside the ONNX file ``path``; with ``verify``, its sha256 must match."""
    path = Path(path)
    card_path = path.with_suffix(".json")
    if not card_path.is_file():
        raise ConfigError(f"the model card {card_path} does not exist")
    card = json.loads(card_path.read_text())
    if verify and path.is_file() and card.get("sha256") != sha256(path):
        raise ConfigError(f"{path} does not match its model card {card_path.name} (sha256); "
                          f"re-export the model or restore the shipped file")
    return card


def load_session(path: str | Path, *, threads: int = 1, providers: Sequence[str] = (),
                 key: str = "model") -> Any:
    """An onnxruntime session on the learned model ``path``, or a one-line ``ConfigError``.

    Missing onnxruntime names ``pip install 'physgraph[learned]'``; a missing file names
    the file (``key`` is the config key that holds the path).
    """
    require("onnxruntime", "a learned backend", extra="learned")
    return open_session(str(path), key, "learned perception", providers=list(providers),
                        threads=threads, prefix=key.rsplit(".", 1)[0])
