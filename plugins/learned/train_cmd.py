"""``physgraph train``: the Hydra app that fine-tunes the learned perception model.

Why a Hydra app like ``physgraph run`` (and not argparse): a training is a job whose
every setting must be on record and sweepable, so it composes ``conf/train.yaml`` with
overrides, writes ``.hydra/`` and ``status.json`` into its run folder, and sweeps and
launchers work unchanged (``physgraph train -m train.lr=1e-3,3e-3``; a rerun of a sweep
into the same ``hydra.sweep.dir`` keeps the jobs that finished with the same config).
The job itself (``physgraph_plugins.learned.train_app``) needs torch, imported only here.
Errors a user can cause print one line naming the key or file, as ``run`` does.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from physgraph_core.optional import require


def _job() -> Any:
    """The training job's module, or a ``ConfigError`` naming what to install."""
    # PerceptionNet imports EfficientNet late and the export is checked in onnxruntime
    for module in ("torch", "efficientnet_lite_pytorch", "onnxruntime"):
        require(module, "physgraph train", extra="learned")
    from . import train_app

    return train_app


def _report(card: dict[str, Any], out_dir: Path) -> None:
    losses = card.get("losses") or {}
    state = "complete" if card.get("complete") else "stopped early (rerun to resume)"
    print(f"physgraph train: {card['steps_done']}/{card['steps']} steps, {state}; "
          f"loss {losses.get('first_mean', float('nan')):.3f} -> "
          f"{losses.get('last_mean', float('nan')):.3f}")
    dev = (card.get("metrics") or {}).get("dev")
    if dev:
        figs = ", ".join(f"{k} {dev[k]:.3f}" for k in ("foreground_iou", "part_accuracy",
                                                        "motion_accuracy", "category_accuracy")
                         if dev.get(k) is not None)
        print(f"  dev ({dev['n_scenes']} scenes, {dev['n_frames']} frames): {figs}")
    print(f"  outputs in {out_dir}: model.onnx (sha256 {card['sha256'][:12]}), model.json")


def hydra_entry(argv: list[str]) -> int:
    """Run the training app with ``argv`` as its overrides (``-m`` for a sweep)."""
    import hydra
    from hydra.core.hydra_config import HydraConfig

    from physgraph_core.atomic import write_json
    from physgraph_core.provenance import config_digest
    from physgraph_core.sweep import STATUS_FILE, call_hydra, mark_done, redact_snapshot, run_recorded

    status = {"code": 0}

    @hydra.main(version_base="1.3", config_path="pkg://physgraph_conf", config_name="train")
    def _main(cfg: DictConfig) -> None:
        out_dir = Path(HydraConfig.get().runtime.output_dir)
        multirun = HydraConfig.get().mode.name == "MULTIRUN"
        redact_snapshot(out_dir)

        def digest_of() -> str:
            config = OmegaConf.to_container(cfg, resolve=True)
            assert isinstance(config, dict)
            return config_digest(config)

        done = run_recorded(out_dir, multirun, digest_of,
                            lambda _digest: _job().run_training(cfg, out_dir), status)
        if done is None:
            return
        card, digest, started = done
        if card.get("complete"):
            mark_done(out_dir, digest, started)
        else:  # stopped early: a resumed sweep must run it again, not keep it
            write_json(out_dir / STATUS_FILE, {"state": "stopped", "config_digest": digest,
                                               "steps_done": card.get("steps_done"),
                                               "seconds": time.perf_counter() - started})
        _report(card, out_dir)

    return call_hydra(_main, "physgraph train", argv, status)


def main(cmd: str, argv: list[str]) -> int:
    """``physgraph train [OVERRIDES...] [-m]``."""
    return hydra_entry(argv)
