"""Contract checks for PhysGraph backends: run them from any plugin's tests.

Each ``check_*`` function (one module per plugin kind, as ``plugins/``: ``detectors``,
``embedders``, ``maps``, ``part_segmenters``, ``reasoners``, ``exporters``, ``datasets``)
exercises one backend through the interface the pipeline uses
(``physgraph_core.interfaces``) and raises ``AssertionError`` naming the backend, the call
and what is wrong when the backend breaks the contract. They need no data: the inputs
default to the synthetic cabinet scene of ``physgraph_core.testing.synthetic``.

::

    from physgraph_core.registry import load_registry
    from physgraph_core.testing import check_plugin, parametrize_plugins

    @parametrize_plugins(package="my-physgraph-plugin")
    def test_conformance(kind, name, tmp_path):
        check_plugin(load_registry(), kind, name, tmp_dir=tmp_path)

The checks raise explicitly (never with ``assert``), so they also work under
``python -O``. A check returns what it computed (detections, features, ...) so a test can
go on to check behaviour.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from ..interfaces import SceneCollection
from .common import require
from .datasets import check_dataset
from .detectors import check_detector
from .embedders import check_embedder
from .exporters import check_exporter
from .maps import check_map_backend
from .part_segmenters import check_part_segmenter
from .reasoners import check_query_reasoner, check_reasoner

__all__ = ["check_plugin", "installed_plugins", "parametrize_plugins"]

def installed_plugins(kinds: str | Iterable[str] | None = None, *, package: str | None = None,
                      registry: Any = None) -> list[tuple[str, str]]:
    """``(kind, name)`` of every installed plugin, in ``physgraph plugins`` order.

    ``kinds`` keeps only those kinds; ``package`` only the plugins of that distribution
    (e.g. ``"physgraph"`` for the first-party ones, or your own package's name).
    """
    from ..registry import KINDS, load_registry

    registry = load_registry() if registry is None else registry
    if isinstance(kinds, str):
        kinds = [kinds]
    wanted = set(KINDS if kinds is None else kinds)
    unknown = wanted - set(KINDS)
    if unknown:
        raise ValueError(f"unknown plugin kinds {sorted(unknown)}; kinds: {KINDS}")
    return [(s.kind, s.name) for s in registry.specs()
            if s.kind in wanted and (package is None or s.package == package)]


def parametrize_plugins(kinds: str | Iterable[str] | None = None, *, package: str | None = None,
                        registry: Any = None, argnames: str = "kind,name") -> Any:
    """A ``pytest.mark.parametrize`` over ``installed_plugins(...)``, ids ``kind/name``.

    ::

        @parametrize_plugins(package="my-plugin")
        def test_my_plugins(kind, name, tmp_path):
            check_plugin(load_registry(), kind, name, tmp_dir=tmp_path)
    """
    import pytest

    pairs = installed_plugins(kinds, package=package, registry=registry)
    return pytest.mark.parametrize(argnames, pairs, ids=[f"{k}/{n}" for k, n in pairs])


def _check_config(registry: Any, kind: str, name: str, node: dict[str, Any]) -> Any:
    """The plugin's typed config from ``node``; its dataclass must be Hydra-structurable."""
    from omegaconf import OmegaConf

    from ..interfaces import PluginConfig

    where = f"{kind}/{name} config"
    spec = registry.spec(kind, name)
    cls = spec.config
    require(dataclasses.is_dataclass(cls) and issubclass(cls, PluginConfig), where,
            f"{cls!r} is not a PluginConfig dataclass")
    try:
        OmegaConf.structured(cls(name=name))
    except Exception as exc:  # noqa: BLE001
        raise AssertionError(f"{where}: {cls.__name__} cannot be stored in Hydra's "
                             f"ConfigStore ({type(exc).__name__}: {exc}); use fields of "
                             "types OmegaConf supports") from exc
    try:
        return registry.typed_config(kind, node)
    except Exception as exc:  # noqa: BLE001
        raise AssertionError(f"{where}: {node} does not validate against {cls.__name__}: "
                             f"{exc}") from exc


def check_plugin(registry: Any, kind: str, name: str,
                 overrides: Mapping[str, Any] | None = None, *,
                 tmp_dir: str | Path | None = None, **check_kwargs: Any) -> Any:
    """Build plugin ``kind/name`` from its default config (plus ``overrides``) through
    ``registry`` and run the matching ``check_*`` on synthetic inputs.

    ``overrides`` are config fields, e.g. ``{"path": "/data/scene"}`` (required for
    datasets, whose ``path`` has no default) or ``{"min_area": 20}``. ``tmp_dir`` is where
    an exporter writes (default: a temporary folder). ``check_kwargs`` go to the check
    (e.g. ``min_detections=1``). Returns the built backend.
    """
    from ..registry import INTERFACE_OF

    if kind not in INTERFACE_OF:
        raise ValueError(f"unknown plugin kind {kind!r}; kinds: {tuple(INTERFACE_OF)}")
    spec = registry.spec(kind, name)
    node = {"name": name, **dict(overrides or {})}
    if kind == "dataset":
        fields = {f.name: f for f in dataclasses.fields(spec.config)}
        if "path" in fields and "path" not in node:
            raise ValueError(f"dataset plugin {name!r} needs data: pass overrides="
                             "{'path': '/path/to/a/small/dataset'}")
    cfg = _check_config(registry, kind, name, node)
    try:
        backend = spec.factory(cfg)
    except Exception as exc:  # noqa: BLE001
        raise AssertionError(f"{kind}/{name} ({spec.package}): the factory failed on the "
                             f"config {cfg}: {type(exc).__name__}: {exc}") from exc
    interface = INTERFACE_OF[kind]
    wanted = interface if isinstance(interface, tuple) else (interface,)
    require(isinstance(backend, wanted), f"{kind}/{name} ({spec.package})",
            f"the factory built a {type(backend).__name__}, which is not a "
            f"{' or '.join(t.__name__ for t in wanted)}")
    checks: dict[str, Callable[..., Any]] = {
        "dataset": check_dataset,
        "detector": check_detector,
        "embedder": check_embedder,
        "map": check_map_backend,
        "part_segmenter": check_part_segmenter,
        "reasoner": check_reasoner,
        "query_reasoner": check_query_reasoner,
    }
    if kind == "exporter":
        check_exporter(backend, check_kwargs.pop("graph", None), tmp_dir)
    elif kind == "dataset" and isinstance(backend, SceneCollection):
        names = backend.scene_names()
        require(bool(names), f"dataset/{name}", "the collection has no scenes")
        require(len(set(names)) == len(names), f"dataset/{name}", "scene names repeat")
        check_dataset(backend.open(names[0]), **check_kwargs)
    else:
        checks[kind](backend, **check_kwargs)
    return backend
