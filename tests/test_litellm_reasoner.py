"""The ``litellm`` reasoner through the REAL litellm client against a local fake server.

The server (``fixtures_litellm.FakeChatServer``) speaks the OpenAI chat-completions API on
127.0.0.1 and replays scripted replies: valid answers, malformed JSON, impossible vertex
indices, a zero-length hinge axis, refusals, a delay past the client timeout, HTTP 429.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import logging
from pathlib import Path

import os

import numpy as np
import pytest

# litellm fetches its price table from GitHub at import unless told to use its bundled copy
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
pytest.importorskip("litellm", reason="litellm is not installed (pip install 'physgraph[vlm]')",
                    exc_type=ImportError)

from fixtures_litellm import (  # noqa: E402
    FAKE_KEY,
    FAKE_KEY_ENV,
    FakeChatServer,
    Reply,
    answer_any,
    conformance_reasoner_litellm,  # noqa: F401 - a fixture, used below
    fake_chat_server,  # noqa: F401 - a fixture
    recorded,
)

from physgraph_core.errors import ConfigError  # noqa: E402
from physgraph_core.pipeline.articulation import lift_joint  # noqa: E402
from physgraph_core.registry import load_registry  # noqa: E402
from physgraph_core.testing import check_plugin, synthetic_relation_query, synthetic_view  # noqa: E402
from physgraph_plugins.reasoners.rules import load_knowledge_base  # noqa: E402

KB = load_knowledge_base()["materials"]
# litellm's pydantic models warn about TypedDict ReadOnly items when first used
pytestmark = pytest.mark.filterwarnings("ignore:.*ReadOnly.*:UserWarning")


@pytest.fixture(scope="module")
def view():
    return synthetic_view()


@pytest.fixture
def make(fake_chat_server: FakeChatServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv(FAKE_KEY_ENV, FAKE_KEY)

    def build(**overrides):
        node = {"name": "litellm", "model": "openai/gpt-5",
                "api_base": fake_chat_server.api_base, "api_key_env": FAKE_KEY_ENV,
                "cache_dir": str(tmp_path / "cache"), "backoff_s": 0.01, "max_backoff_s": 0.05,
                "timeout_s": 5.0, "max_retries": 2, **overrides}
        return load_registry().create("reasoner", node)

    return build


def _valid() -> Reply:
    return Reply(content=recorded("cabinet_view_answer.json"))


def _without_vertex_3d(view, part: int, j: int, k: int):
    """A copy of the view where vertex ``k`` of ``part`` sits on vertex ``j`` in 3D."""
    parts = [dataclasses.replace(p, vertices_3d=p.vertices_3d.copy()) for p in view.parts]
    parts[part].vertices_3d[k] = parts[part].vertices_3d[j]
    return dataclasses.replace(view, parts=parts)


# --- a valid answer -------------------------------------------------------------------------


def test_valid_answer_maps_to_part_answers_with_kb_constants(make, fake_chat_server, view):
    fake_chat_server.script = [_valid()]
    reasoner = make()
    ans = reasoner.reason(view)
    assert ans.object_label == "cabinet"  # lower-cased
    door = ans.parts[1]
    assert (door.label, door.motion, door.hinge, door.slide_edge) == ("door", "revolute", (0, 1), None)
    joint = lift_joint(view.parts[1], door, view.object_aabb)
    assert joint is not None and joint.axis[2] < -0.99  # top -> bottom: opens towards -y
    pv = view.parts[1]
    assert np.cross(joint.axis, pv.centroid - joint.origin) @ pv.normal > 0  # right-hand rule
    body = {m.name: p for m, p in ans.parts[0].materials}
    assert body == pytest.approx({"wood": 0.9})  # "MDF" is wood: merged
    handle = {m.name: p for m, p in ans.parts[2].materials}
    assert handle == pytest.approx({"steel": 0.6, "aluminum": 0.3})
    steel = ans.parts[2].materials[0][0]
    assert steel.density_kg_m3 == KB["steel"]["density_kg_m3"]
    assert steel.youngs_modulus_pa == KB["steel"]["youngs_modulus_pa"]
    assert steel.source == KB["steel"]["source"]
    prov = ans.provenance
    assert prov["reasoner"] == "litellm" and prov["cache"] == "miss" and prov["attempts"] == 1
    assert prov["usage"]["prompt_tokens"] == 1200 and prov["usage"]["completion_tokens"] == 300
    # the request: one call, the real prompt with the image as a data URL and a JSON schema
    (req,) = fake_chat_server.chat_requests()
    assert req["headers"]["authorization"] == f"Bearer {FAKE_KEY}"
    body = req["body"]
    assert body["model"] == "gpt-5"
    user = body["messages"][1]["content"]
    assert user[1]["image_url"]["url"].startswith("data:image/png;base64,")
    assert '"vertex":1' in user[0]["text"] and "right-hand rule" in user[0]["text"]
    assert body["response_format"]["type"] == "json_schema"
    assert body["response_format"]["json_schema"]["schema"]["required"] == ["object_label", "parts"]
    usage = reasoner.usage()
    assert usage["calls"] == 1 and usage["prompt_tokens"] == 1200
    assert usage["cost_usd"] is None or usage["cost_usd"] > 0  # litellm's price for gpt-5


def test_the_answer_passes_the_conformance_kit(conformance_reasoner_litellm, fake_chat_server):  # noqa: F811
    check_plugin(load_registry(), "reasoner", "litellm", conformance_reasoner_litellm)
    assert len(fake_chat_server.chat_requests()) == 3  # view, view without parts, relation


# --- retries and fallback ---------------------------------------------------------------------


def test_malformed_json_is_retried_then_succeeds(make, fake_chat_server, view):
    fake_chat_server.script = [Reply(content='{"object_label": "cabinet", "parts": [ oops'),
                               _valid()]
    ans = make().reason(view)
    assert ans.provenance["reasoner"] == "litellm" and ans.provenance["attempts"] == 2
    assert "not valid JSON" in ans.provenance["retried"][0]
    assert ans.parts[1].hinge == (0, 1)
    second = fake_chat_server.chat_requests()[1]["body"]["messages"]
    assert second[-1]["role"] == "user" and "rejected" in second[-1]["content"]


def test_code_fenced_json_is_accepted(make, fake_chat_server, view):
    text = "```json\n" + json.dumps(recorded("cabinet_view_answer.json")) + "\n```"
    fake_chat_server.script = [Reply(content=text)]
    assert make().reason(view).provenance["attempts"] == 1


def test_bad_vertex_and_zero_axis_fall_back_to_rules(make, fake_chat_server, view):
    bad_vertex = recorded("cabinet_view_answer.json")
    bad_vertex["parts"][1]["hinge"] = {"start": 0, "end": 99}
    zero_axis = recorded("cabinet_view_answer.json")
    zero_axis["parts"][1]["hinge"] = {"start": 2, "end": 3}
    squashed = _without_vertex_3d(view, 1, 2, 3)  # vertices 2 and 3 coincide in 3D
    fake_chat_server.script = [Reply(content=bad_vertex), Reply(content=zero_axis)]
    ans = make(max_retries=1).reason(squashed)
    prov = ans.provenance
    assert prov["fallback"] == "rules" and prov["attempts"] == 2
    assert "vertex 99 does not exist" in prov["errors"][0]
    assert "zero-length axis" in prov["errors"][1]
    assert prov["fallback_reason"] == prov["errors"][1]
    assert prov["rules"]["reasoner"] == "rules"
    rules = load_registry().create("reasoner", {"name": "rules"}).reason(squashed)
    assert [(a.label, a.motion, a.hinge) for a in ans.parts] == \
        [(a.label, a.motion, a.hinge) for a in rules.parts]
    usage = make().usage()  # a fresh reasoner has its own log
    assert usage["fallbacks"] == 0


@pytest.mark.parametrize("mutate, message", [
    (lambda a: a["parts"].pop(), "not answered"),
    (lambda a: a["parts"][0].update(part=7), "part 7 does not exist"),
    (lambda a: a["parts"][1].update(hinge={"start": 1, "end": 1}), "same vertex"),
    (lambda a: a["parts"][0].update(hinge={"start": 0, "end": 1}), "motion is 'fixed'"),
    (lambda a: a["parts"][1].update(motion="prismatic", hinge=None, slide_edge=9), "slide_edge 9"),
    (lambda a: a["parts"][0]["materials"][0].update(probability=1.5), "schema"),
    (lambda a: a["parts"][0]["materials"][0].update(name="unobtainium"), "schema"),
    (lambda a: a["parts"][0].update(motion="helical"), "schema"),
    (lambda a: a.update(object_label="   "), "blank"),
])
def test_semantic_and_schema_checks(mutate, message, view):
    from physgraph_plugins.reasoners.rules import RulesReasoner, RulesReasonerConfig
    from physgraph_plugins.reasoners.vlm_answer import AnswerError, validate_view_answer

    answer = recorded("cabinet_view_answer.json")
    mutate(answer)
    with pytest.raises(AnswerError, match=message):
        validate_view_answer(answer, view, RulesReasoner(RulesReasonerConfig()).materials)


@pytest.mark.parametrize("text", [
    "[]", '"cabinet"', "3", "null", '{"object_label": 1, "parts": []}',
    '{"object_label": "a", "parts": {"0": {}}}',
    '{"object_label": "a", "parts": [{"part": true, "label": "x", "motion": "fixed", '
    '"hinge": null, "slide_edge": null, "materials": [{"name": "wood", "probability": 1}]}]}',
    '{"object_label": "a", "parts": [], "__import__(\'os\')": 1}',
    "[" * 100000, "NaN",
    '{"object_label": "a", "parts": [{"part": 0, "label": "x", "motion": "fixed", "hinge": null, '
    '"slide_edge": null, "materials": [{"name": "wood", "probability": NaN}]}]}', '{"object_label": "a\u0000b", "parts": []}',
])
def test_odd_replies_are_answer_errors(text, view):
    from physgraph_plugins.reasoners.rules import RulesReasoner, RulesReasonerConfig
    from physgraph_plugins.reasoners.vlm_answer import AnswerError, parse_json, validate_view_answer

    materials = RulesReasoner(RulesReasonerConfig()).materials
    with pytest.raises(AnswerError):
        validate_view_answer(parse_json(text), view, materials)


def test_refusal_is_retried(make, fake_chat_server, view):
    fake_chat_server.script = [Reply(refusal="I can't help with that."), Reply(content=""), _valid()]
    ans = make().reason(view)
    assert ans.provenance["attempts"] == 3
    assert ans.provenance["retried"][0].startswith("refusal: I can't")
    assert ans.provenance["retried"][1].startswith("refusal: the reply is empty")


def test_refusals_until_the_end_fall_back(make, fake_chat_server, view):
    fake_chat_server.script = [Reply(refusal="no")] * 3
    ans = make().reason(view)
    assert ans.provenance["fallback"] == "rules" and ans.provenance["attempts"] == 3
    assert len(fake_chat_server.chat_requests()) == 3


def test_timeout_is_retried(make, fake_chat_server, view):
    fake_chat_server.script = [Reply(content=recorded("cabinet_view_answer.json"), delay_s=2.0),
                               _valid()]
    ans = make(timeout_s=0.4).reason(view)
    assert ans.provenance["attempts"] == 2
    assert ans.provenance["retried"][0].startswith("Timeout")


def test_rate_limit_is_retried(make, fake_chat_server, view):
    fake_chat_server.script = [Reply(status=429), Reply(status=503), _valid()]
    reasoner = make()
    ans = reasoner.reason(view)
    assert ans.provenance["attempts"] == 3
    assert ans.provenance["retried"][0].startswith("RateLimitError")
    assert len(fake_chat_server.chat_requests()) == 3  # litellm's own retries are off
    assert reasoner.usage()["failed_calls"] == 2


def test_fallback_error_mode_raises(make, fake_chat_server, view):
    from physgraph_core.errors import PhysGraphError

    fake_chat_server.script = [Reply(content="not json")] * 2
    with pytest.raises(PhysGraphError, match="no valid answer for object 1 after 2"):
        make(max_retries=1, fallback="error").reason(view)


def test_bad_key_disables_the_model_for_the_run(make, fake_chat_server, view):
    fake_chat_server.script = [Reply(status=401)]
    reasoner = make()
    first = reasoner.reason(view)
    second = reasoner.reason(view)
    assert first.provenance["fallback"] == "rules" and "AuthenticationError" in \
        first.provenance["fallback_reason"]
    assert second.provenance["attempts"] == 0 and "disabled" in second.provenance["fallback_reason"]
    assert len(fake_chat_server.chat_requests()) == 1


# --- cache, logs, secrets -------------------------------------------------------------------


def test_cache_rerun_makes_no_requests_and_answers_the_same(make, fake_chat_server, view, tmp_path,
                                                            caplog):
    caplog.set_level(logging.DEBUG)
    fake_chat_server.script = [Reply(content="{broken"), _valid(),
                               Reply(content=recorded("relation_on.json"))]
    first = make(usage_log=str(tmp_path / "usage.jsonl"))
    a1 = first.reason(view)
    r1 = first.relate(synthetic_relation_query())
    assert r1 == ("on", 0.93)
    n = len(fake_chat_server.chat_requests())
    assert n == 3
    second = make()
    run_dir = tmp_path / "run"
    log_path = second.set_run_dir(run_dir)
    a2 = second.reason(view)
    r2 = second.relate(synthetic_relation_query())
    assert len(fake_chat_server.chat_requests()) == n  # zero new requests
    assert r2 == r1
    strip = lambda a: [(p.part_index, p.label, p.motion, p.hinge, p.slide_edge,  # noqa: E731
                        [(m, pr) for m, pr in p.materials]) for p in a.parts]
    assert a2.object_label == a1.object_label and strip(a2) == strip(a1)
    assert a2.provenance["cache"] == "hit" and a2.provenance["attempts"] == 0
    assert a2.provenance["cache_key"] == a1.provenance["cache_key"]
    totals = second.usage()
    assert totals["calls"] == 0 and totals["cache_hits"] == 2 and totals["prompt_tokens"] == 0
    lines = [json.loads(x) for x in log_path.read_text().splitlines()]
    assert [x["event"] for x in lines] == ["cache_hit", "cache_hit"]
    first_log = [json.loads(x) for x in (tmp_path / "usage.jsonl").read_text().splitlines()]
    assert [(x["event"], x["ok"]) for x in first_log] == [("call", False), ("call", True),
                                                          ("call", True)]
    # the key is in no file and no log line (it did reach the server)
    assert all(r["headers"]["authorization"] == f"Bearer {FAKE_KEY}"
               for r in fake_chat_server.chat_requests())
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert len([p for p in files if p.parent.parent.name == "cache"]) == 2
    for p in files:
        assert FAKE_KEY not in p.read_text("utf-8", errors="replace"), p
    assert FAKE_KEY not in caplog.text
    assert FAKE_KEY not in json.dumps([a1.provenance, a2.provenance, first.usage()], default=str)


def test_an_edited_cache_file_is_checked_again(make, fake_chat_server, view, tmp_path):
    fake_chat_server.script = [_valid(), _valid()]
    key = make().reason(view).provenance["cache_key"]
    (path,) = (tmp_path / "cache").rglob(f"{key}.json")
    record = json.loads(path.read_text())
    record["answer"]["parts"][1]["hinge"] = {"start": 0, "end": 42}
    path.write_text(json.dumps(record))
    again = make().reason(view)
    assert again.provenance["cache"] == "miss" and again.parts[1].hinge == (0, 1)
    assert len(fake_chat_server.chat_requests()) == 2


def test_a_different_image_is_a_cache_miss(make, fake_chat_server, view):
    fake_chat_server.script = [_valid(), _valid()]
    make().reason(view)
    other = copy.copy(view)
    other.annotated_image = view.annotated_image.copy()
    ys, xs = np.nonzero(view.object_mask)
    y, x = int(ys.mean()), int(xs.mean())  # inside the crop the model sees
    other.annotated_image[y, x] = 255 - other.annotated_image[y, x]
    assert make().reason(other).provenance["cache"] == "miss"
    assert len(fake_chat_server.chat_requests()) == 2


def test_relation_invalid_then_fallback_to_rules(make, fake_chat_server):
    fake_chat_server.script = [Reply(content={"relation": "levitating over", "confidence": 0.9}),
                               Reply(content={"relation": "on", "confidence": 7})]
    query = synthetic_relation_query()
    reasoner = make(max_retries=1)
    assert reasoner.relate(query) == load_registry().create(
        "reasoner", {"name": "rules"}).relate(query)
    assert reasoner.usage()["fallbacks"] == 1


# --- configuration --------------------------------------------------------------------------


def test_config_errors_name_the_key(make, monkeypatch):
    monkeypatch.delenv("PHYSGRAPH_NO_SUCH_KEY", raising=False)
    with pytest.raises(ConfigError, match="api_key_env.*PHYSGRAPH_NO_SUCH_KEY"):
        make(api_key_env="PHYSGRAPH_NO_SUCH_KEY")
    with pytest.raises(ConfigError, match="response_format"):
        make(response_format="yaml")
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    with pytest.raises(ConfigError, match="OPENAI_API_KEY"):
        load_registry().create("reasoner", {"name": "litellm"})


def test_missing_litellm_is_a_config_error(monkeypatch):
    import sys

    from physgraph_plugins.reasoners import litellm_reasoner

    monkeypatch.setitem(sys.modules, "litellm", None)  # import litellm -> ImportError
    with pytest.raises(ConfigError, match="pip install"):
        litellm_reasoner.import_litellm()


def test_answer_any_helper_answers_every_part(view):
    body = {"messages": [{"role": "system", "content": "x"},
                         {"role": "user", "content": [{"type": "text", "text": "Geometry (JSON):\n"
                                                       + json.dumps({"parts": [{"part": 0}]})}]}]}
    assert answer_any(body).content["parts"][0]["part"] == 0


@pytest.mark.slow
def test_a_run_whose_model_fails_counts_its_fallbacks_and_keeps_the_usage_log(
        fake_chat_server, small_scene, tmp_path):  # noqa: F811
    """End to end: every call fails (HTTP 500), the rules answer, the console says how
    often, and the per-call log lands in the run folder, without the key."""
    import subprocess
    import sys

    fake_chat_server.default = lambda body: Reply(status=500)
    run = tmp_path / "run"
    env = {**os.environ, FAKE_KEY_ENV: FAKE_KEY}
    res = subprocess.run(
        [str(Path(sys.executable).parent / "physgraph"), "run", f"dataset.path={small_scene}",
         f"hydra.run.dir={run}", "exporter=[json]", "progress=false", "reasoner=litellm",
         "reasoner.model=openai/gpt-5", f"reasoner.api_base={fake_chat_server.api_base}",
         f"reasoner.api_key_env={FAKE_KEY_ENV}", "reasoner.max_retries=0",
         "reasoner.backoff_s=0", f"reasoner.cache_dir={tmp_path / 'cache'}"],
        capture_output=True, text=True, timeout=300, env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "reasoner answers fell back to the rules" in res.stderr
    usage = (run / "reasoner_usage.jsonl").read_text()
    events = [json.loads(line)["event"] for line in usage.splitlines()]
    assert "fallback" in events and "call" in events
    assert json.loads((run / "outputs.json").read_text())["files"].count(
        "reasoner_usage.jsonl") == 1
    for name in ("reasoner_usage.jsonl", "provenance.json", "physgraph.log",
                 ".hydra/config.yaml"):
        assert FAKE_KEY not in (run / name).read_text(), name
