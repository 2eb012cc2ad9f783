"""ONNX Runtime sessions for the model-backed plugins, with errors that name the config key.

Exports of one model family differ in their tensor names (``images`` vs ``input_image``,
``masks`` vs ``output_masks``), so the plugins read names from the session and match them
against a list of aliases; when nothing matches, the error lists what the model has.
``onnxruntime`` is imported here, lazily, so the registry loads without it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.optional import require

_ORT_TYPES: dict[str, type] = {
    "tensor(float)": np.float32,
    "tensor(float16)": np.float16,
    "tensor(double)": np.float64,
    "tensor(int64)": np.int64,
    "tensor(int32)": np.int32,
    "tensor(uint8)": np.uint8,
    "tensor(bool)": np.bool_,
}


def _onnxruntime() -> Any:
    return require("onnxruntime", "an ONNX backend",
                   note="or onnxruntime-gpu for CUDAExecutionProvider")


def open_session(path: str, key: str, what: str, *, providers: Sequence[str], threads: int,
                 prefix: str) -> Any:
    """An ``InferenceSession`` on ``path``; a missing or unreadable file names ``key``.

    ``prefix`` is the plugin's config node (``detector``), whose ``providers`` and
    ``threads`` keys the errors name.
    """
    if not path:
        raise ConfigError(f"{key} is not set: give the path to the {what} ONNX file "
                          f"({key}=/path/to/model.onnx)")
    file = Path(path).expanduser()
    if not file.is_file():
        raise ConfigError(f"{key}: the {what} ONNX file {file} does not exist")
    if threads < 0:
        raise ConfigError(f"{prefix}.threads must be >= 0 "
                          f"(0 = onnxruntime's default), got {threads}")
    ort = _onnxruntime()
    chosen = list(providers) or ["CPUExecutionProvider"]
    available = ort.get_available_providers()
    missing = [p for p in chosen if p not in available]
    if missing:
        raise ConfigError(f"{prefix}.providers: execution provider(s) {missing} are not available "
                          f"in this onnxruntime build; available: {available}")
    options = ort.SessionOptions()
    if threads:
        options.intra_op_num_threads = threads
    try:
        return ort.InferenceSession(str(file), sess_options=options, providers=chosen)
    except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own pybind types
        raise ConfigError(f"{key}: cannot load the {what} ONNX file {file}: {exc}") from exc


def pick_name(names: Sequence[str], aliases: Sequence[str], role: str, what: str, key: str,
              *, single_ok: bool = True) -> str:
    """The first of ``aliases`` the model has (case-insensitive); else its only tensor."""
    lower = {n.lower(): n for n in names}
    for alias in aliases:
        if alias.lower() in lower:
            return lower[alias.lower()]
    if single_ok and len(names) == 1:
        return names[0]
    raise ConfigError(f"{key}: the {what} model has no {role} tensor (looked for "
                      f"{list(aliases)}); the model has {list(names)}")


def find_name(names: Sequence[str], aliases: Sequence[str]) -> str | None:
    """The first of ``aliases`` among ``names`` (case-insensitive), or None."""
    lower = {n.lower(): n for n in names}
    return next((lower[a.lower()] for a in aliases if a.lower() in lower), None)


def numpy_type(ort_type: str) -> type:
    """The numpy dtype of an onnxruntime type string (``tensor(float16)`` -> float16)."""
    return _ORT_TYPES.get(ort_type, np.float32)


def static_dim(dim: object) -> int | None:
    """A tensor dimension as an int, or None where the export left it symbolic."""
    return int(dim) if isinstance(dim, (int, np.integer)) and int(dim) > 0 else None
