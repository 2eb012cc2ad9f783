"""Bash completion for ``physgraph``: subcommands, and Hydra's override completion for the
Hydra commands (``run``, ``train``).

Hydra's own script cannot serve a subcommand: it registers the completion for the program
name it was started as ("physgraph run") and asks ``physgraph -sc query=bash``. So
``physgraph run -sc install=bash`` prints this script instead, which completes subcommand
names and, after ``run``/``train``, asks that subcommand; the query drops the subcommand
from ``COMP_LINE`` before Hydra reads it (Hydra strips only the program name).
"""

from __future__ import annotations

import os

FLAGS = ("-sc", "--shell-completion")

SCRIPT = r"""# physgraph bash completion: eval "$(physgraph run -sc install=bash)"
_physgraph_completion()
{
    local cur="${COMP_WORDS[COMP_CWORD]}"
    if [ "$COMP_CWORD" -eq 1 ]; then
        COMPREPLY=($(compgen -W "__COMMANDS__ --help --version" -- "$cur"))
        return
    fi
    case "${COMP_WORDS[1]}" in
        __HYDRA__)
            local choices
            choices=$(COMP_POINT=$COMP_POINT COMP_LINE=$COMP_LINE \
                "${COMP_WORDS[0]}" "${COMP_WORDS[1]}" -sc query=bash 2>/dev/null)
            COMPREPLY=($(compgen -o nospace -o default -W "$choices" -- "$cur"))
            ;;
        *)
            COMPREPLY=($(compgen -o default -- "$cur"))
            ;;
    esac
}
COMP_WORDBREAKS=${COMP_WORDBREAKS//=}
complete -o nospace -o default -F _physgraph_completion physgraph
"""


def bash_script(commands: list[str], hydra_commands: list[str]) -> str:
    """The completion script for these subcommands (Hydra's for ``hydra_commands``)."""
    return (SCRIPT.replace("__COMMANDS__", " ".join(commands))
            .replace("__HYDRA__", "|".join(hydra_commands)))


def completion_request(argv: list[str]) -> str | None:
    """``install=bash``/``query=bash``/... when ``argv`` asks for shell completion, else None."""
    if len(argv) >= 2 and argv[0] in FLAGS:
        return argv[1]
    return None


def strip_subcommand(command: str) -> None:
    """Drop ``command`` from ``COMP_LINE`` (and shift ``COMP_POINT``) so Hydra, which
    strips one program name, sees the overrides alone."""
    line = os.environ.get("COMP_LINE", "")
    words = line.split(" ", 2)
    if len(words) >= 2 and words[1] == command:
        os.environ["COMP_LINE"] = " ".join([words[0], *words[2:]])
        point = os.environ.get("COMP_POINT", "")
        if point.isdigit():
            os.environ["COMP_POINT"] = str(max(0, int(point) - len(command) - 1))
