"""Subcommands of ``physgraph``: each package declares its own through the
``physgraph_commands`` hook (as pytest plugins add options through ``pytest_addoption``),
so the benchmark package, the learned-perception plugin and third-party packages add
commands the way the core adds ``run``. A command's code is imported only when it runs,
so ``physgraph --help`` and ``physgraph plugins`` stay fast.
"""

from __future__ import annotations

import importlib
import logging
from dataclasses import dataclass

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Command:
    """One subcommand: ``target`` is ``"package.module:function"``, called as
    ``function(name, argv) -> int`` when the command runs."""

    name: str
    target: str
    usage: str  # its line in ``physgraph --help``: the arguments, then what it does
    hydra: bool = False  # a Hydra job: Hydra sets up logging for it
    completion: bool = False  # bash completion offers Hydra's groups and keys after it

    def run(self, argv: list[str]) -> int:
        module, _, func = self.target.partition(":")
        return int(getattr(importlib.import_module(module), func)(self.name, argv))


def installed_commands() -> dict[str, Command]:
    """Every installed command by name: the core's first, then each package's in the
    hook's order; a name taken already is skipped with a warning naming the package."""
    from .cli import core_commands
    from .registry import plugin_manager

    pm = plugin_manager()
    pm.register(core_commands, name="physgraph_core.cli.core_commands")
    dist_of = {id(plugin): dist.project_name for plugin, dist in pm.list_plugin_distinfo()}
    impls = reversed(pm.hook.physgraph_commands.get_hookimpls())  # pluggy's call order
    ordered = sorted(impls, key=lambda impl: impl.plugin is not core_commands)  # core first
    out: dict[str, Command] = {}
    for impl in ordered:
        for cmd in impl.function() or []:
            if cmd.name in out:
                log.warning("physgraph: warning: command %r of %s is taken; skipped", cmd.name,
                            dist_of.get(id(impl.plugin), impl.plugin_name))
                continue
            out[cmd.name] = cmd
    return out
