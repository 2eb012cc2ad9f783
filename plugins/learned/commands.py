"""``physgraph train``, added through the ``physgraph_commands`` hook."""

from __future__ import annotations

from physgraph_core.commands import Command
from physgraph_core.hookspecs import hookimpl


@hookimpl
def physgraph_commands() -> list[Command]:
    return [Command("train", "physgraph_plugins.learned.train_cmd:main",
                    "[OVERRIDES...] [-m] compose conf/train.yaml, fine-tune the learned "
                    "perception model on\n                            the train suite "
                    "(resumable), write model.onnx + model.json", hydra=True, completion=True)]
