"""``physgraph train`` as a user runs it, on a tiny generated train suite.

Why these and no more: the command's promises are that it writes a model file and a card
that matches it and names its data, that a rerun into its folder resumes, that heldout
figures stay out of what a model is chosen on, and that a bad setting fails in one line
naming the key. Each is checked on 2 train scenes of 4 frames at 160x120 (a test-only
recipe override; the dev and heldout scenes likewise), trained at 64x48 on one thread for
a few steps, so the fast tests take about 20 s; the sweep (a subprocess, with the
heldout evaluation) is the one slow test.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnxruntime")
pytest.importorskip("efficientnet_lite_pytorch")

from physgraph_core.cli.main import main as cli  # noqa: E402
from physgraph_plugins.learned.evaluate import evaluate_onnx, frame_indices  # noqa: E402
from physgraph_plugins.learned.export import read_model_card  # noqa: E402
from physgraph_plugins.learned.labels import (  # noqa: E402
    CATEGORY_CLASSES, MOTION_CLASSES, PART_CLASSES, SceneTargets)
from physgraph_plugins.learned.model import pretrained_weights_path  # noqa: E402
from physgraph_plugins.learned.train import build_targets  # noqa: E402

BIN = Path(sys.executable).parent / "physgraph"
PRETRAINED = "auto" if pretrained_weights_path() is not None else "null"


def tiny(root: Path, run: Path, *extra: str) -> list[str]:
    """Overrides of a seconds-long training: 2 scenes x 2 frames, 64x48, one thread."""
    return [
        "data.count=2", "data.frames_per_scene=2", "data.size=64x48",
        f"data.dir={root / 'suites' / 'train'}", "data.recipe.frames=4",
        "data.recipe.size=160x120",
        "train.steps=4", "train.batch_size=2", "train.warmup_steps=1", "train.num_threads=1",
        "train.checkpoint_every=2", f"train.pretrained={PRETRAINED}",
        "eval.dev_scenes=1", "eval.frames_per_scene=2", f"eval.dir={root / 'suites'}",
        "eval.recipe.frames=4", "eval.recipe.size=160x120",
        f"hydra.run.dir={run}", "progress=false", *extra,
    ]


@pytest.fixture(scope="module", autouse=True)
def _threads():
    old = torch.get_num_threads()
    yield
    torch.set_num_threads(old)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """One training stopped after 2 of 4 steps, then the same command again (resumes)."""
    root = tmp_path_factory.mktemp("train")
    run = root / "run"
    assert cli(["train", *tiny(root, run, "train.stop_after=2")]) == 0
    first = json.loads((run / "model.json").read_text())
    first_status = json.loads((run / "status.json").read_text())
    assert cli(["train", *tiny(root, run)]) == 0
    return {"root": root, "run": run, "first": first, "first_status": first_status,
            "card": json.loads((run / "model.json").read_text())}


@pytest.mark.slow
def test_writes_model_and_card_that_match(runs) -> None:
    run: Path = runs["run"]
    card = runs["card"]
    onnx = run / "model.onnx"
    assert card["sha256"] == hashlib.sha256(onnx.read_bytes()).hexdigest()
    assert read_model_card(onnx)["sha256"] == card["sha256"]  # verify=True
    assert card["inputs"][0]["shape"] == [1, 3, 48, 64]
    assert (run / ".hydra" / "config.yaml").is_file()
    import onnxruntime as ort

    sess = ort.InferenceSession(str(onnx), providers=["CPUExecutionProvider"])
    out = sess.run(["foreground"], {"rgb": np.zeros((1, 3, 48, 64), np.float32),
                                    "depth": np.ones((1, 1, 48, 64), np.float32)})
    assert out[0].shape == (1, 1, 12, 16)


@pytest.mark.slow
def test_card_names_the_data_and_the_recipe(runs) -> None:
    card = runs["card"]
    data = card["data"]
    assert data["suite"] == "train" and data["count"] == 2
    assert data["seeds"] == [10000, 10001]
    assert [s["name"] for s in data["scenes"]] == ["train_00000", "train_00001"]
    assert all(s["frames"] == 4 and s["size"] == [160, 120] for s in data["scenes"])
    assert data["recipe_override"] == {"frames": 4, "size": "160x120"}
    assert data["size"] == [64, 48] and data["n_frames"] == 4
    assert card["train"]["steps"] == 4 and card["train"]["lr"] == pytest.approx(2e-3)
    assert card["train"]["pretrained"] == (None if PRETRAINED == "null" else "auto")
    assert card["classes"] == {"part": list(PART_CLASSES), "motion": list(MOTION_CLASSES),
                               "category": list(CATEGORY_CLASSES)}
    for pkg in ("torch", "onnxruntime", "efficientnet-lite-pytorch"):
        assert pkg in card["versions"]
    assert card["losses"]["n"] == 4 and np.isfinite(card["losses"]["last"])
    assert set(card["losses"]["terms_last_mean"]) >= {"foreground", "part", "motion"}
    assert card["wall_s"]["train"] > 0
    # the scenes are where the card says, with the recipe it names
    folder = Path(data["dir"]) / "train_00001"
    assert json.loads((folder / "gt" / "recipe.json").read_text())["seed"] == 10001


@pytest.mark.slow
def test_rerun_into_the_same_folder_resumes(runs) -> None:
    first, card = runs["first"], runs["card"]
    assert first["steps_done"] == 2 and first["complete"] is False
    assert runs["first_status"]["state"] == "stopped"  # a resumed sweep reruns it
    assert card["resumed_from"] == 2 and card["steps_done"] == 4 and card["complete"]
    assert [(c["from_step"], c["to_step"]) for c in card["calls"]] == [(0, 2), (2, 4)]
    assert card["wall_s"]["train_all_calls"] >= card["wall_s"]["train"]
    assert card["sha256"] != first["sha256"]
    assert json.loads((runs["run"] / "status.json").read_text())["state"] == "done"


@pytest.mark.slow
def test_dev_metrics_from_the_exported_model(runs) -> None:
    card = runs["card"]
    dev = card["metrics"]["dev"]
    assert dev["scenes"] == ["dev_mj_000"] and dev["n_frames"] == 2
    for key in ("foreground_iou", "part_accuracy", "motion_accuracy", "category_accuracy"):
        assert dev[key] is None or 0.0 <= dev[key] <= 1.0
    assert "heldout" not in card["metrics"]  # only with eval.heldout=true
    metrics = json.loads((runs["run"] / "metrics.json").read_text())
    assert set(metrics) == {"dev"} and metrics["dev"]["n_frames"] == 2


@pytest.mark.slow
def test_more_steps_into_a_finished_folder_names_the_key(runs, capsys) -> None:
    # the lr schedule's length is part of the checkpoint: another needs another folder
    with pytest.raises(SystemExit) as exc:
        cli(["train", *tiny(runs["root"], runs["run"], "train.steps=8", "eval.dev=false")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "steps" in err[0] and "hydra.run.dir" in err[0]


@pytest.mark.parametrize(("override", "expected"), [
    ("train.lr=abc", "train.lr"),
    ("+train.bogus=1", "train.bogus"),
    ("data.size=big", "data.size"),
    ("data.suite=heldout", "data.suite"),
    ("train.pretrained=/nowhere/w.pth", "train.pretrained"),
])
def test_bad_value_fails_in_one_line_naming_the_key(tmp_path: Path, capsys, override: str,
                                                    expected: str) -> None:
    with pytest.raises(SystemExit) as exc:
        cli(["train", *tiny(tmp_path, tmp_path / "run", override)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0], err
    assert not (tmp_path / "suites").exists()  # nothing generated before the check


def test_missing_suite_data_names_the_folder(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit):
        cli(["train", *tiny(tmp_path, tmp_path / "run", "data.generate=false")])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "train_00000" in err[0] and "data.generate" in err[0]


def test_unknown_key_from_the_command_line(tmp_path: Path) -> None:
    res = subprocess.run([str(BIN), "train", "train.bogus=1", f"hydra.run.dir={tmp_path}"],
                         capture_output=True, text=True, timeout=120, env=dict(os.environ))
    assert res.returncode != 0
    assert "train.bogus" in res.stderr and "Traceback" not in res.stderr


def test_frame_indices() -> None:
    assert frame_indices(10) == list(range(10))
    assert frame_indices(10, 3) == [0, 4, 9]
    assert frame_indices(10, None, 4) == [0, 4, 8]
    assert frame_indices(10, 2, 3) == [0, 9]
    assert frame_indices(3, 8) == [0, 1, 2]


class _Oracle:
    """An onnxruntime-like session answering each frame with its own targets (shifted)."""

    def __init__(self, scene: Path, frames: list[int], shift: int = 0) -> None:
        st = SceneTargets(scene)
        self.queue = []
        for i in frames:
            t = st.frame(i, size=(64, 48))
            self.queue.append(build_targets(t.instance, t.boundary, t.part_class, t.motion,
                                            t.category))
        self.shift = shift

    def run(self, names: list[str], feeds: dict[str, np.ndarray]) -> list[np.ndarray]:
        assert feeds["rgb"].shape == (1, 3, 48, 64)
        tg = self.queue.pop(0)
        n = {"part": len(PART_CLASSES), "motion": len(MOTION_CLASSES),
             "category": len(CATEGORY_CLASSES)}
        out = {"foreground": (tg["fg"].numpy()[None] * 2 - 1),
               "boundary": tg["boundary"].numpy()[None], "offset": tg["offset"].numpy()[None]}
        for head, k in n.items():
            cls = tg[head].numpy()
            cls = np.where(cls > 0, (cls - 1 + self.shift) % (k - 1) + 1, 0)
            out[head] = np.eye(k, dtype=np.float32)[cls].transpose(2, 0, 1)[None]
        return [out[name] for name in names]


@pytest.mark.slow
def test_evaluation_scores_an_oracle_perfectly(runs) -> None:
    scene = Path(runs["card"]["data"]["dir"]) / "train_00000"
    frames = frame_indices(len(SceneTargets(scene)), 2)
    good = evaluate_onnx("unused", [scene], (64, 48), frames_per_scene=2,
                         session=_Oracle(scene, frames))
    assert good["n_frames"] == 2 and good["foreground_iou"] == pytest.approx(1.0)
    for head in ("part", "motion", "category"):
        assert good[f"{head}_labelled"] > 0
        assert good[f"{head}_accuracy"] == pytest.approx(1.0)
        assert good[f"{head}_balanced"] == pytest.approx(1.0)
    bad = evaluate_onnx("unused", [scene], (64, 48), frames_per_scene=2,
                        session=_Oracle(scene, frames, shift=1))
    assert bad["part_accuracy"] == 0.0 and bad["foreground_iou"] == pytest.approx(1.0)
    assert good["per_scene"]["train_00000"]["n_frames"] == 2


@pytest.mark.slow
def test_sweep_trains_each_job_and_keeps_heldout_out_of_its_metrics(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    args = [a for a in tiny(tmp_path, tmp_path / "unused", "eval.heldout=true",
                            "eval.heldout_scenes=1") if not a.startswith("hydra.run.dir")]
    res = subprocess.run([str(BIN), "train", "-m", *args, "train.lr=1e-3,3e-3",
                          f"hydra.sweep.dir={sweep}"], capture_output=True, text=True,
                         timeout=600, env=dict(os.environ))
    assert res.returncode == 0, res.stderr[-2000:]
    lrs = sorted(json.loads((sweep / j / "model.json").read_text())["train"]["lr"]
                 for j in "01")
    assert lrs == pytest.approx([1e-3, 3e-3])
    assert json.loads((sweep / "sweep.json").read_text())["counts"] == {"done": 2}
    card = json.loads((sweep / "0" / "model.json").read_text())
    held = card["metrics"]["heldout"]
    assert held["reporting_only"] is True and held["scenes"] == ["heldout_000"]
    assert held["n_frames"] == 2 and "dev" in card["metrics"]
    # what a sweep is chosen on (metrics.json, `physgraph report`) holds no heldout figure
    assert set(json.loads((sweep / "0" / "metrics.json").read_text())) == {"dev"}


def test_shipped_config_resolves_its_interpolations(tmp_path: Path) -> None:
    """conf/train.yaml's own defaults validate: data.dir = outputs/suites/${data.suite}
    resolves against the whole config, not the section alone."""
    from omegaconf import OmegaConf

    from physgraph_plugins.learned.train_app import train_job

    cfg = OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "train.yaml")
    del cfg["defaults"]  # Hydra's defaults list (the run log's config), consumed when composing
    job = train_job(cfg, tmp_path)
    assert job.data.dir == "outputs/suites/train"
