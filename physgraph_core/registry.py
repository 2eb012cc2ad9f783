"""The one plugin registry: pluggy hooks over the ``physgraph`` entry-point group.

Each plugin declares ``(kind, name, factory, config dataclass, description)``. The registry
stores the config dataclass in Hydra's ConfigStore under the group of its kind, so
``physgraph run detector=NAME`` works for a plugin that ships no YAML, and builds backends
from a config node by its ``name`` field only: no config ever names an import path.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Union, cast, get_args, overload

import pluggy
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from . import hookspecs
from .errors import ConfigError, PluginNotFoundError
from .optional import missing, pip_name
from .interfaces import (
    DataSource,
    Detector,
    Embedder,
    Exporter,
    MapBackend,
    PartSegmenter,
    PluginConfig,
    QueryReasoner,
    Reasoner,
    SceneCollection,
)

ENTRY_POINT_GROUP = "physgraph"

PluginKind = Literal[
    "dataset", "detector", "embedder", "map", "part_segmenter", "reasoner", "query_reasoner",
    "exporter"
]
ConfigNode = Union[DictConfig, dict[str, Any], PluginConfig]  # what create() accepts
KINDS: tuple[str, ...] = get_args(PluginKind)
INTERFACE_OF: dict[str, type | tuple[type, ...]] = {
    "dataset": (DataSource, SceneCollection),  # one scene, or many in one run
    "detector": Detector,
    "embedder": Embedder,
    "map": MapBackend,
    "part_segmenter": PartSegmenter,
    "reasoner": Reasoner,
    "query_reasoner": QueryReasoner,
    "exporter": Exporter,
}
# Several exporters run in one job, so each exporter's config lives at exporter.<name>.
MULTI_KINDS = frozenset({"exporter"})


@dataclass
class PluginSpec:
    """What one plugin declares about itself."""

    kind: str
    name: str
    factory: Callable[[Any], Any]
    config: type[PluginConfig]
    description: str
    package: str = "?"
    requires: tuple[str, ...] = ()  # optional modules the backend imports when built


def readiness(spec: PluginSpec) -> str:
    """``ready``, or what the plugin's default config still needs: packages that are not
    installed (found by spec, never imported) and model files that are unset or absent."""
    needs = [pip_name(m) for m in missing(spec.requires)]
    for key, path in spec.config(name=spec.name).model_files().items():
        if not path:
            needs.append(f"{spec.kind}.{key}=PATH")
        elif not Path(path).expanduser().exists():
            needs.append(f"{spec.kind}.{key} ({path} is missing)")
    return "ready" if not needs else "needs: " + ", ".join(needs)


class Registry:
    """All plugins of all installed packages, by kind and name."""

    def __init__(self) -> None:
        self._specs: dict[tuple[str, str], PluginSpec] = {}
        self._current_package = "?"

    # -- declaration ---------------------------------------------------------------------
    def register(
        self,
        *,
        kind: str,
        name: str,
        factory: Callable[[Any], Any],
        config: type[PluginConfig],
        description: str,
        requires: Sequence[str] = (),
    ) -> None:
        """Declare one plugin; called from a ``physgraph_register`` hook. ``requires`` names
        the optional modules it imports when built (``import`` names: ``open_clip``), for
        the readiness ``physgraph plugins`` shows; the backend itself imports them through
        ``physgraph_core.optional.require``, after checking its own settings."""
        if kind not in KINDS:
            raise ConfigError(f"plugin {name!r} declares unknown kind {kind!r}; kinds: {KINDS}")
        if not (dataclasses.is_dataclass(config) and issubclass(config, PluginConfig)):
            raise ConfigError(f"plugin {kind}/{name}: config must be a PluginConfig dataclass")
        key = (kind, name)
        if key in self._specs:
            other = self._specs[key].package
            raise ConfigError(
                f"plugin {kind}/{name} registered twice (by {other} and {self._current_package})"
            )
        self._specs[key] = PluginSpec(kind, name, factory, config, description,
                                      self._current_package, tuple(requires))

    # -- lookup --------------------------------------------------------------------------
    def specs(self, kind: str | None = None) -> list[PluginSpec]:
        return sorted(
            (s for s in self._specs.values() if kind is None or s.kind == kind),
            key=lambda s: (KINDS.index(s.kind), s.name),
        )

    def names(self, kind: str) -> list[str]:
        return [s.name for s in self.specs(kind)]

    def spec(self, kind: str, name: str) -> PluginSpec:
        try:
            return self._specs[(kind, name)]
        except KeyError:
            raise PluginNotFoundError(kind, name, self.names(kind)) from None

    # -- construction --------------------------------------------------------------------
    def typed_config(self, kind: str, node: DictConfig | dict[str, Any] | PluginConfig,
                     key: str | None = None) -> PluginConfig:
        """Validate a config node against its plugin's dataclass (names the bad key)."""
        if isinstance(node, PluginConfig):
            return node
        raw = OmegaConf.create(node) if isinstance(node, dict) else node
        name = raw.get("name")
        where = key or kind
        if not name:
            raise ConfigError(f"config {where!r} has no 'name' selecting a {kind} plugin")
        spec = self.spec(kind, str(name))
        known = {f.name for f in dataclasses.fields(spec.config)}
        unknown = sorted(str(k) for k in raw.keys() if str(k) not in known)
        if unknown:  # `+detector.bogus=1` adds a key no dataclass reads: refuse, not ignore
            raise ConfigError(f"unknown config key {where}.{unknown[0]} for {kind} "
                              f"{spec.name!r}; its keys: {', '.join(sorted(known))}")
        try:
            merged = OmegaConf.merge(OmegaConf.structured(spec.config), raw)
            return cast(PluginConfig, OmegaConf.to_object(merged))
        except OmegaConfBaseException as exc:
            full_key = f"{where}.{exc.full_key}" if getattr(exc, "full_key", None) else where
            first = str(exc.msg).splitlines()[0]  # OmegaConf appends full_key/object_type lines
            raise ConfigError(f"invalid config value at {full_key!r}: {first}") from None

    # one overload per kind, so a caller's type checker knows what it got
    @overload
    def create(self, kind: Literal["dataset"], node: ConfigNode,
               key: str | None = None) -> DataSource | SceneCollection: ...
    @overload
    def create(self, kind: Literal["detector"], node: ConfigNode,
               key: str | None = None) -> Detector: ...
    @overload
    def create(self, kind: Literal["embedder"], node: ConfigNode,
               key: str | None = None) -> Embedder: ...
    @overload
    def create(self, kind: Literal["map"], node: ConfigNode,
               key: str | None = None) -> MapBackend: ...
    @overload
    def create(self, kind: Literal["part_segmenter"], node: ConfigNode,
               key: str | None = None) -> PartSegmenter: ...
    @overload
    def create(self, kind: Literal["reasoner"], node: ConfigNode,
               key: str | None = None) -> Reasoner: ...
    @overload
    def create(self, kind: Literal["query_reasoner"], node: ConfigNode,
               key: str | None = None) -> QueryReasoner: ...
    @overload
    def create(self, kind: Literal["exporter"], node: ConfigNode,
               key: str | None = None) -> Exporter: ...
    @overload
    def create(self, kind: str, node: ConfigNode, key: str | None = None) -> Any: ...

    def create(self, kind: str, node: ConfigNode, key: str | None = None) -> Any:
        """Build the backend a config node selects, checking it implements its interface."""
        cfg = self.typed_config(kind, node, key)
        spec = self.spec(kind, cfg.name)
        try:
            backend = spec.factory(cfg)
        except ValueError as exc:  # a plugin's own range check: one line naming the key
            where = key or kind
            message = str(exc)
            raise ConfigError(message if where in message else f"{where}: {message}") from exc
        interface = INTERFACE_OF[kind]
        if not isinstance(backend, interface):
            wanted = " or ".join(t.__name__ for t in
                                 (interface if isinstance(interface, tuple) else (interface,)))
            raise ConfigError(
                f"plugin {kind}/{spec.name} from {spec.package} built a "
                f"{type(backend).__name__}, which is not a {wanted}"
            )
        return backend

    # -- Hydra ---------------------------------------------------------------------------
    def store_configs(self) -> None:
        """Put every plugin's config dataclass into Hydra's ConfigStore by kind, and the
        method's parameters as ``pipeline_schema`` (``pipeline/params.py``)."""
        from hydra.core.config_store import ConfigStore

        from .pipeline.params import store_schema

        store_schema()
        cs = ConfigStore.instance()
        for spec in self.specs():
            node = spec.config(name=spec.name)
            package = f"{spec.kind}.{spec.name}" if spec.kind in MULTI_KINDS else None
            cs.store(group=spec.kind, name=spec.name, node=node, package=package,
                     provider=spec.package)


_REGISTRY: Registry | None = None


def plugin_manager() -> pluggy.PluginManager:
    """A pluggy manager with the hook specs and every installed entry point loaded."""
    pm = pluggy.PluginManager(ENTRY_POINT_GROUP)
    pm.add_hookspecs(hookspecs)
    pm.load_setuptools_entrypoints(ENTRY_POINT_GROUP)
    return pm


def registry_from(pm: pluggy.PluginManager) -> Registry:
    """The registry the plugins of ``pm`` declare: each ``physgraph_register`` hook
    implementation in the hook's own call order (``tryfirst``/``trylast`` honoured; a
    function without ``@hookimpl`` is not one), its entries credited to the distribution
    that installed the implementation's plugin."""
    registry = Registry()
    dist_of = {id(plugin): dist.project_name for plugin, dist in pm.list_plugin_distinfo()}
    # pluggy calls the implementations last registered first: get_hookimpls() reversed
    for impl in reversed(pm.hook.physgraph_register.get_hookimpls()):
        registry._current_package = dist_of.get(id(impl.plugin), "?")
        impl.function(registry=registry)
    registry._current_package = "?"
    return registry


def load_registry(refresh: bool = False) -> Registry:
    """The registry of all installed plugins (built once per process)."""
    global _REGISTRY
    if _REGISTRY is not None and not refresh:
        return _REGISTRY
    _REGISTRY = registry_from(plugin_manager())
    return _REGISTRY
