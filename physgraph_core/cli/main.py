"""``physgraph``: the command frame. The subcommands are the installed packages'
(``commands.installed_commands``: run, plugins, eval, query, report from the core; demo,
make-scene, bench-data, bench from ``physgraph_bench``; train from the learned plugin)."""

from __future__ import annotations

import sys

from ..commands import Command, installed_commands
from ..errors import PhysGraphError, as_user_error


def usage(commands: dict[str, Command]) -> str:
    """``physgraph --help``: one line per installed command (``commands.py``)."""
    lines = [f"usage: physgraph [--version] {{{','.join(commands)}}} ...", ""]
    lines += [f"  {c.name} {c.usage}" for c in commands.values()]
    lines += ["", '  bash completion:  eval "$(physgraph run -sc install=bash)"']
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = installed_commands()
    if not argv or argv[0] in ("-h", "--help"):
        print(usage(commands))
        return 0 if argv else 1
    if argv[0] in ("-V", "--version"):
        from .. import __version__

        print(f"physgraph {__version__}")
        return 0
    cmd, rest = argv[0], argv[1:]
    from ..logs import quiet_foreign_output, setup_cli_logging, wants_verbose
    from .completion import bash_script, completion_request, strip_subcommand

    command = commands.get(cmd)
    if command is not None and command.hydra:  # Hydra sets up logging (conf/hydra/job_logging)
        quiet_foreign_output(wants_verbose(rest))
    else:
        setup_cli_logging()
    request = completion_request(rest) if command is not None and command.completion else None
    if request is not None and request.startswith(("install=", "uninstall=")):
        if request != "install=bash":
            print("physgraph: shell completion is for bash (zsh: autoload bashcompinit; "
                  "bashcompinit first): physgraph run -sc install=bash", file=sys.stderr)
            return 2
        print(bash_script(list(commands), [c.name for c in commands.values() if c.completion]))
        return 0
    if request is not None:  # query=...: Hydra answers for the overrides after the command
        strip_subcommand(cmd)
    if command is None:
        print(f"physgraph: unknown command {cmd!r}\n{usage(commands)}", file=sys.stderr)
        return 1
    try:
        return command.run(rest)
    except (PhysGraphError, OSError, MemoryError, RecursionError) as exc:
        user = as_user_error(exc)
        if user is None:  # an OSError without an errno: a bug, with its traceback
            raise
        print(f"physgraph: error: {user}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
