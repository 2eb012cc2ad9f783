"""Task queries (``physgraph query``): the compact graph form, the offline reasoner on the
ci benchmark suite, the CLI, the safety rules, and the litellm reasoner via the fake
OpenAI-compatible server."""

from __future__ import annotations

import copy
import json
import os
import shutil
from pathlib import Path

import pytest

from physgraph_core.queries import (
    NoMatchError,
    SceneIndex,
    escape_label,
    evaluate_affordance_run,
    load_run,
)
from physgraph_core.errors import InputError
from physgraph_plugins.reasoners.query_offline import OfflineQueryReasoner
from physgraph_core.cli.main import main as cli
from physgraph_core.graph_compact import compact_graph, compact_ids, compact_text
from physgraph_core.scene_io import graph_to_dict, load_graph, save_graph

from fixtures_litellm import FAKE_KEY, FAKE_KEY_ENV, FakeChatServer, Reply  # noqa: F401
from fixtures_litellm import fake_chat_server  # noqa: F401 - a fixture


@pytest.fixture(scope="module")
def ci_suite(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The three tiny ci benchmark scenes (seconds to render)."""
    out = tmp_path_factory.mktemp("ci") / "ci"
    assert cli(["bench-data", "--suite", "ci", "--out", str(out)]) == 0
    return out


def _needs_file_assets(ci: Path) -> None:
    """ci_001 holds the kitchen counter only when the shared data folder is present."""
    if not json.loads((ci / "suite.json").read_text())["data_dir_present"]:
        pytest.skip("needs the shared data (ci_001's kitchen counter): set PHYSGRAPH_DATA")


def _scene(ci: Path, name: str = "ci_000") -> Path:
    return ci / name / "gt"


# --- compact form ---------------------------------------------------------------------------


def test_compact_round_trips_ids_and_is_stable(small_scene: Path, ci_suite: Path) -> None:
    for path in (small_scene / "gt" / "scene_graph.json",
                 _scene(ci_suite, "ci_001") / "scene_graph.json"):
        graph = load_graph(path)
        text = compact_text(graph)
        assert text == compact_text(load_graph(path))  # same graph -> same bytes
        objs, parts = compact_ids(json.loads(text))
        assert objs == [o.id for o in graph.objects]
        assert parts == [p.id for o in graph.objects for p in o.parts]
        assert json.loads(text) == compact_graph(graph)
        full = json.dumps(graph_to_dict(graph))
        assert len(text) < len(full) / 2
        print(f"{path}: compact {len(text)} chars vs full {len(full)} "
              f"({len(text) / len(full):.1%})")
    c = compact_graph(graph)
    part = next(p for o in c["objects"] for p in o["parts"] if "joint" in p)
    assert set(part["joint"]) == {"type", "axis", "origin", "limits"}
    assert all(round(x, 2) == x for x in c["objects"][0]["size"])


# --- the offline reasoner -------------------------------------------------------------------


def test_offline_on_the_ci_suite_ground_truth(ci_suite: Path) -> None:
    """GT graph as the run: the benchmark's own phrases are resolved geometrically."""
    total = ok = 0
    for scene in sorted(p for p in ci_suite.iterdir() if p.is_dir()):
        res = evaluate_affordance_run(scene / "gt", scene)
        total += res["n_queries"]
        ok += sum(q["success"] for q in res["queries"])
        print(f"{scene.name}: success {res['success_rate']:.3f} of {res['n_queries']}")
    assert total >= 30
    assert ok / total >= 0.9


def test_answers_file_scores_the_same_in_eval(ci_suite: Path, tmp_path: Path) -> None:
    scene = ci_suite / "ci_001"
    run = tmp_path / "run"
    shutil.copytree(scene / "gt", run)
    (run / "points.npz").rename(run / "geometry.npz")
    assert cli(["query", str(run), "--eval", str(scene), "--answers",
                str(run / "affordances.json")]) == 0
    from physgraph_core.metrics import evaluate_run

    ours = evaluate_affordance_run(run, scene)
    assert evaluate_run(run, scene)["affordance"]["success_rate"] == ours["success_rate"]


def test_answer_point_joint_and_ranking(ci_suite: Path) -> None:
    graph, points = load_run(_scene(ci_suite, "ci_000"))
    index = SceneIndex(graph, points)
    r = OfflineQueryReasoner(similarities=_no_model)
    a = r.answer(index, "open the door of the oven")
    assert a.part_ids == ["202"] and a.action == "open"
    assert a.joint is not None and a.joint["part_id"] == "202"
    assert a.joint["type"] == "revolute" and a.joint["sign"] == 1
    handle = index.by_id["2"].parts["203"].points.mean(axis=0)
    assert a.interaction_point == pytest.approx(list(handle))  # the door's handle
    knob = r.answer(index, "turn the right knob of the oven")
    assert knob.part_ids == ["205"] and knob.joint["part_id"] == "205"
    up = r.answer(index, "pick up the box")
    assert set(up.part_ids) == {"401", "402", "403"} and up.joint is None
    with pytest.raises(NoMatchError):
        r.answer(index, "")


def _no_model(queries: list[str], texts: list[str]):  # exact-grammar tests need no model
    raise AssertionError("the embedder should not be needed for the benchmark grammar")


@pytest.mark.slow
def test_paraphrase_uses_minilm(ci_suite: Path) -> None:
    _needs_file_assets(ci_suite)
    index = SceneIndex(*load_run(_scene(ci_suite, "ci_001")))
    r = OfflineQueryReasoner()
    assert r.answer(index, "pull out the upper drawer of the drawer cabinet").part_ids == ["402"]
    assert r.answer(index, "Open the lowest drawer of the drawer-cabinet!").part_ids == ["406"]
    with pytest.raises(NoMatchError, match="fly to the moon"):
        r.answer(index, "fly to the moon")


@pytest.mark.slow
def test_safety_rules(ci_suite: Path) -> None:
    index = SceneIndex(*load_run(_scene(ci_suite, "ci_000")))
    r = OfflineQueryReasoner()
    heat = r.answer(index, "heat the mug in the oven")
    assert heat.candidates[0].object_id in {"6", "8"}  # a mug, not the oven
    flagged = {(w["rule"], w["object_id"]) for w in heat.warnings}
    assert ("plastic_near_heat", "4") in flagged  # the polypropylene box on the oven
    assert not any(w["object_id"] == "2" for w in heat.warnings)  # the oven's own knobs
    throw = r.answer(index, "throw the mug")
    assert [w["rule"] for w in throw.warnings] == ["fragile_throw"]
    assert r.answer(index, "open the door of the oven").warnings == []


# --- the CLI --------------------------------------------------------------------------------


@pytest.mark.slow
def test_cli_query(ci_suite: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _needs_file_assets(ci_suite)
    gt = _scene(ci_suite, "ci_001")
    assert cli(["query", str(gt), "open the top left drawer of the kitchen counter"]) == 0
    out = capsys.readouterr().out
    assert "102 (drawer)" in out and "prismatic" in out and "interaction point" in out
    assert cli(["query", str(gt), "grasp the handle of the left door of the cabinet",
                "--json", "--top-k", "2"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["part_ids"] == ["205"] and len(d["candidates"]) == 2
    assert d["joint"]["part_id"] == "204" and len(d["interaction_point"]) == 3
    assert cli(["query", str(gt), "fly to the moon"]) == 2
    assert "no match" in capsys.readouterr().err


def test_cli_bad_graph_and_odd_labels(ci_suite: Path, tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad"
    bad.mkdir()
    d = json.loads((_scene(ci_suite) / "scene_graph.json").read_text())
    broken = copy.deepcopy(d)
    del broken["objects"][0]["label"]
    (bad / "scene_graph.json").write_text(json.dumps(broken))
    assert cli(["query", str(bad), "open the door of the oven"]) == 2
    assert str(bad / "scene_graph.json") in capsys.readouterr().err
    odd = tmp_path / "odd"
    odd.mkdir()
    graph = load_graph(_scene(ci_suite) / "scene_graph.json")
    oven = next(o for o in graph.objects if o.label == "oven")
    oven.parts[1].label = "door\x07"  # set past the constructor's cleaning: refused on save
    with pytest.raises(InputError, match="label"):
        save_graph(graph, odd / "scene_graph.json")
    oven.parts[1].label = "door\u2603"  # printable but not ASCII: escaped when printed
    save_graph(graph, odd / "scene_graph.json")
    assert cli(["query", str(odd), "open the oven"]) == 0
    out = capsys.readouterr().out
    assert "\u2603" not in out and "\\u2603" in out
    assert escape_label("plain label") == "plain label"


# --- litellm --------------------------------------------------------------------------------


@pytest.fixture
def llm(fake_chat_server: FakeChatServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
    pytest.importorskip("litellm", exc_type=ImportError)
    monkeypatch.setenv(FAKE_KEY_ENV, FAKE_KEY)
    from physgraph_plugins.reasoners.litellm_reasoner import LiteLLMReasonerConfig
    from physgraph_plugins.reasoners.query_llm import LiteLLMQueryReasoner

    cfg = LiteLLMReasonerConfig(model="openai/gpt-5", api_base=fake_chat_server.api_base,
                                api_key_env=FAKE_KEY_ENV, cache_dir=str(tmp_path / "cache"),
                                backoff_s=0.0, timeout_s=10.0, max_retries=1)
    return LiteLLMQueryReasoner(cfg)


@pytest.mark.filterwarnings("ignore:.*ReadOnly.*:UserWarning")
def test_litellm_query_validates_retries_and_caches(llm, fake_chat_server: FakeChatServer,
                                                    ci_suite: Path) -> None:
    index = SceneIndex(*load_run(_scene(ci_suite, "ci_000")))
    fake_chat_server.script = [Reply(content={"part_ids": ["999"]}),  # no such part
                               Reply(content={"part_ids": ["203"], "object_id": "2"})]
    a = llm.answer(index, "grasp the oven handle")
    assert a.reasoner == "litellm" and a.part_ids == ["203"]
    assert a.joint is not None and a.joint["part_id"] == "202"
    reqs = fake_chat_server.chat_requests()
    assert len(reqs) == 2
    prompt = reqs[0]["body"]["messages"][1]["content"]
    assert '"id":"203"' in prompt and "grasp the oven handle" in prompt
    assert "do not exist" in json.dumps(reqs[1]["body"]["messages"])  # the reason fed back
    assert llm.answer(index, "grasp the oven handle").part_ids == ["203"]  # cached
    assert len(fake_chat_server.chat_requests()) == 2


@pytest.mark.filterwarnings("ignore:.*ReadOnly.*:UserWarning")
def test_litellm_query_falls_back_to_offline(llm, fake_chat_server: FakeChatServer,
                                             ci_suite: Path) -> None:
    index = SceneIndex(*load_run(_scene(ci_suite, "ci_000")))
    fake_chat_server.script = [Reply(content="not json"), Reply(status=500)]
    a = llm.answer(index, "open the door of the oven")
    assert a.part_ids == ["202"] and a.provenance["fallback"] == "offline"
