"""The plugin registry: discovery through entry points, configs, clear errors."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from physgraph_core.errors import ConfigError, PluginNotFoundError
from physgraph_core.interfaces import Detector, PluginConfig
from physgraph_core.registry import KINDS, Registry, load_registry


def test_every_kind_has_a_first_party_plugin_from_the_entry_point_group() -> None:
    reg = load_registry(refresh=True)
    for kind in KINDS:
        assert reg.names(kind), f"no {kind} plugin registered"
    assert {s.package for s in reg.specs()} == {"physgraph"}


def test_configs_are_stored_in_hydra_config_store_by_kind() -> None:
    from hydra.core.config_store import ConfigStore

    reg = load_registry()
    reg.store_configs()
    repo = ConfigStore.instance().repo
    assert "geometric.yaml" in repo["detector"]
    assert "json.yaml" in repo["exporter"]
    assert repo["exporter"]["json.yaml"].package == "exporter.json"


def test_unknown_plugin_lists_available_names() -> None:
    reg = load_registry()
    with pytest.raises(PluginNotFoundError) as err:
        reg.create("detector", {"name": "nope"})
    assert "nope" in str(err.value) and "geometric" in str(err.value)


def test_invalid_config_value_names_the_key() -> None:
    reg = load_registry()
    with pytest.raises(ConfigError) as err:
        reg.create("detector", {"name": "geometric", "scale": "big"}, "detector")
    assert "detector.scale" in str(err.value)
    with pytest.raises(ConfigError) as err:
        reg.create("detector", {"name": "geometric", "no_such_field": 1}, "detector")
    assert "no_such_field" in str(err.value)


@dataclass
class _Cfg(PluginConfig):
    threshold: float = 0.5


class _NotADetector:
    def __init__(self, cfg: _Cfg) -> None:
        self.cfg = cfg


class _Det(Detector):
    def __init__(self, cfg: _Cfg) -> None:
        self.cfg = cfg

    def detect(self, frame):  # type: ignore[no-untyped-def]
        return []


def test_registration_is_checked() -> None:
    reg = Registry()
    reg.register(kind="detector", name="x", factory=_Det, config=_Cfg, description="d")
    with pytest.raises(ConfigError, match="twice"):
        reg.register(kind="detector", name="x", factory=_Det, config=_Cfg, description="d")
    with pytest.raises(ConfigError, match="unknown kind"):
        reg.register(kind="teleporter", name="y", factory=_Det, config=_Cfg, description="d")
    reg.register(kind="detector", name="bad", factory=_NotADetector, config=_Cfg, description="d")
    with pytest.raises(ConfigError, match="not a Detector"):
        reg.create("detector", {"name": "bad"})
    det = reg.create("detector", {"name": "x", "threshold": 0.9})
    assert isinstance(det, _Det) and det.cfg.threshold == 0.9


def test_registration_goes_through_the_pluggy_hook_and_its_ordering() -> None:
    """``registry_from`` calls each ``@hookimpl``: ``tryfirst`` ones first, unmarked
    functions never (they are not hook implementations)."""
    import types

    import pluggy

    from physgraph_core import hookspecs
    from physgraph_core.hookspecs import hookimpl
    from physgraph_core.registry import registry_from

    calls: list[str] = []

    def plugin(name: str, **marks: bool) -> types.SimpleNamespace:
        def physgraph_register(registry) -> None:  # noqa: ANN001
            calls.append(name)
        return types.SimpleNamespace(physgraph_register=hookimpl(**marks)(physgraph_register))

    pm = pluggy.PluginManager("physgraph")
    pm.add_hookspecs(hookspecs)
    pm.register(plugin("plain"), name="plain")
    pm.register(plugin("first", tryfirst=True), name="first")
    pm.register(plugin("last", trylast=True), name="last")
    unmarked = types.SimpleNamespace(physgraph_register=lambda registry: calls.append("unmarked"))
    pm.register(unmarked, name="unmarked")
    registry_from(pm)
    assert calls == ["first", "plain", "last"]
