"""Hook specifications: the one hook a PhysGraph plugin implements.

A plugin module exposed in the ``physgraph`` entry-point group defines::

    from physgraph_core.hookspecs import hookimpl

    @hookimpl
    def physgraph_register(registry):
        registry.register(kind="detector", name="mine", factory=MyDetector,
                          config=MyDetectorConfig, description="...")
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pluggy

if TYPE_CHECKING:
    from .registry import Registry

hookspec = pluggy.HookspecMarker("physgraph")
hookimpl = pluggy.HookimplMarker("physgraph")


@hookspec
def physgraph_register(registry: "Registry") -> None:
    """Declare this package's plugins with ``registry.register(...)``."""
