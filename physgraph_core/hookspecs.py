"""Hook specifications: the hooks a PhysGraph plugin package implements.

A plugin module exposed in the ``physgraph`` entry-point group defines::

    from physgraph_core.hookspecs import hookimpl

    @hookimpl
    def physgraph_register(registry):
        registry.register(kind="detector", name="mine", factory=MyDetector,
                          config=MyDetectorConfig, description="...")

and, to add subcommands to ``physgraph``::

    @hookimpl
    def physgraph_commands():
        return [Command("my-cmd", "my_pkg.cli:main", "ARG   what it does")]
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pluggy

if TYPE_CHECKING:
    from .commands import Command
    from .registry import Registry

hookspec = pluggy.HookspecMarker("physgraph")
hookimpl = pluggy.HookimplMarker("physgraph")


@hookspec
def physgraph_register(registry: "Registry") -> None:
    """Declare this package's plugins with ``registry.register(...)``."""


@hookspec
def physgraph_commands() -> "list[Command]":
    """The ``physgraph`` subcommands this package adds (``physgraph_core.commands``)."""
