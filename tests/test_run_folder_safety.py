"""A run folder never mixes two runs: a lock while a run writes, a previous run's outputs
cleared (nothing else), interrupts recorded without a traceback, and readers that refuse
a run that did not finish (issue 20, items 1 and 2)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from physgraph_core.errors import InputError, RunLocked
from physgraph_core.sweep import (
    LOCK_FILE,
    OUTPUTS_FILE,
    Interrupted,
    clear_outputs,
    read_status,
    record_outputs,
    require_done,
    run_lock,
    run_recorded,
    sigterm_raises,
)

BIN = Path(sys.executable).parent / "physgraph"


def test_a_second_run_into_a_locked_folder_stops_and_leaves_its_status(tmp_path: Path,
                                                                         caplog) -> None:
    (tmp_path / "status.json").write_text(json.dumps({"state": "running"}))
    with run_lock(tmp_path):
        assert json.loads((tmp_path / LOCK_FILE).read_text())["pid"] == os.getpid()
        status: dict[str, int] = {"code": 0}
        with pytest.raises(SystemExit) as stop:
            run_recorded(tmp_path, False, lambda: "d", lambda d: pytest.fail("ran"), status)
        assert stop.value.code == 2
        err = caplog.text  # logged: the terminal (stderr) and the run log
        assert "another run" in err and str(tmp_path) in err and str(os.getpid()) in err
        assert read_status(tmp_path) == {"state": "running"}  # the other run's, untouched
    assert not (tmp_path / LOCK_FILE).exists()


def test_a_lock_whose_process_is_gone_is_taken_over(tmp_path: Path) -> None:
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    import socket

    (tmp_path / LOCK_FILE).write_text(json.dumps({"pid": int(dead),
                                                  "host": socket.gethostname()}))
    with run_lock(tmp_path):
        assert json.loads((tmp_path / LOCK_FILE).read_text())["pid"] == os.getpid()
    (tmp_path / LOCK_FILE).write_text(json.dumps({"pid": 1, "host": "elsewhere"}))
    with pytest.raises(RunLocked, match="elsewhere"):  # another host's: never assumed dead
        with run_lock(tmp_path):
            pass


def test_clear_outputs_deletes_only_what_the_last_run_listed(tmp_path: Path) -> None:
    (tmp_path / "mujoco").mkdir()
    (tmp_path / "mujoco" / "scene.xml").write_text("<mujoco/>")
    (tmp_path / "scene_graph.json").write_text("{}")
    (tmp_path / "notes.txt").write_text("mine")
    outside = tmp_path.parent / f"{tmp_path.name}_outside.txt"
    outside.write_text("keep")
    record_outputs(tmp_path, [tmp_path / "mujoco", tmp_path / "scene_graph.json"])
    listed = json.loads((tmp_path / OUTPUTS_FILE).read_text())["files"]
    assert listed == ["mujoco/scene.xml", "scene_graph.json"]
    # a tampered list must not reach outside the folder
    (tmp_path / OUTPUTS_FILE).write_text(json.dumps({"files": [*listed, f"../{outside.name}"]}))
    gone = clear_outputs(tmp_path)
    assert len(gone) == 2 and not (tmp_path / "mujoco").exists()
    assert (tmp_path / "notes.txt").read_text() == "mine" and outside.read_text() == "keep"
    assert not (tmp_path / OUTPUTS_FILE).exists() and clear_outputs(tmp_path) == []


@pytest.mark.parametrize("exc", [KeyboardInterrupt(), Interrupted("SIGTERM")])
def test_an_interrupt_is_recorded_with_one_line(tmp_path: Path, caplog, exc) -> None:
    def work(_digest: str) -> None:
        raise exc

    with pytest.raises(SystemExit) as stop:
        run_recorded(tmp_path, False, lambda: "abc", work, {"code": 0})
    assert stop.value.code == 130
    status = read_status(tmp_path)
    assert status is not None and status["state"] == "interrupted"
    assert status["config_digest"] == "abc"
    err = [r for r in caplog.records if r.name == "physgraph"]
    assert len(err) == 1 and err[0].exc_info is None  # one line, no traceback
    assert "interrupted" in err[0].getMessage()
    assert not (tmp_path / LOCK_FILE).exists()


def test_sigterm_becomes_interrupted_and_the_old_handler_returns() -> None:
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Interrupted, match="SIGTERM"):
        with sigterm_raises():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # the handler runs at the next bytecode: well before this ends
    assert signal.getsignal(signal.SIGTERM) == before


def test_readers_refuse_a_run_that_did_not_finish(tmp_path: Path) -> None:
    require_done(tmp_path)  # no status: a hand-made folder is read as it is
    for state in ("running", "failed", "interrupted"):
        (tmp_path / "status.json").write_text(json.dumps({"state": state}))
        with pytest.raises(InputError, match=f"is {state}, not done.*--allow-incomplete"):
            require_done(tmp_path)
        require_done(tmp_path, allow_incomplete=True)
    (tmp_path / "status.json").write_text(json.dumps({"state": "done"}))
    require_done(tmp_path)


@pytest.mark.slow
def test_a_rerun_with_fewer_exporters_keeps_no_stale_export(small_scene: Path,
                                                            tmp_path: Path) -> None:
    out = tmp_path / "run"
    common = [f"dataset.path={small_scene}", f"hydra.run.dir={out}", "progress=false"]
    env = dict(os.environ)
    first = subprocess.run([str(BIN), "run", *common, "exporter=[json,mujoco]"],
                           capture_output=True, text=True, timeout=300, env=env)
    assert first.returncode == 0, first.stderr[-2000:]
    assert (out / "mujoco" / "scene.xml").is_file()
    (out / "notes.txt").write_text("mine")
    second = subprocess.run([str(BIN), "run", *common, "exporter=[json]"],
                            capture_output=True, text=True, timeout=300, env=env)
    assert second.returncode == 0, second.stderr[-2000:]
    assert not (out / "mujoco").exists() and (out / "scene_graph.json").is_file()
    assert (out / "notes.txt").read_text() == "mine"
    assert not (out / LOCK_FILE).exists()
    # eval refuses the folder once its status says it failed
    (out / "status.json").write_text(json.dumps({"state": "failed"}))
    ev = subprocess.run([str(BIN), "eval", str(out), "--gt", str(small_scene)],
                        capture_output=True, text=True, timeout=120, env=env)
    assert ev.returncode == 2 and "is failed, not done" in ev.stderr
