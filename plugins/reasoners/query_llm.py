"""Task queries answered by a language model through litellm, with the offline fallback.

The model gets the compact scene graph (``physgraph_core.graph_compact``, with each part's
centre and grid ``position`` words) and the task, and answers JSON: the ranked part ids
that solve it and the object they belong to. The call goes through the ``litellm``
reasoner's own machinery (``LiteLLMReasoner.ask``: retries with backoff, the reason of a
rejected answer fed back, the on-disk answer cache keyed by the full prompt, the
token/cost log), so nothing of it is duplicated here. The answer is validated against
``QUERY_SCHEMA`` and the graph: every part id must exist, and the object id (when given)
must be the object of the first part. Without a valid answer after the retries the
offline reasoner answers and the provenance records why. Interaction point, joint and
safety warnings are computed from the graph (``build_answer``), never taken from the model.
"""

from __future__ import annotations

import json
from typing import Any

import jsonschema

from physgraph_core.graph_compact import compact_text
from physgraph_core.interfaces import QueryReasoner
from physgraph_core.queries import (
    Candidate,
    NoMatchError,
    QueryAnswer,
    SceneIndex,
    build_answer,
    normalise,
    split_verb,
)

from .litellm_reasoner import LiteLLMReasoner, LiteLLMReasonerConfig
from .query_offline import OfflineQueryReasoner
from .vlm_answer import AnswerError

QUERY_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "part_ids": {"type": "array", "items": {"type": "string", "minLength": 1},
                     "minItems": 0, "maxItems": 50},
        "object_id": {"type": ["string", "null"]},
        "whole_object": {"type": "boolean"},
        "explanation": {"type": "string", "maxLength": 500},
    },
    "required": ["part_ids"],
    "additionalProperties": True,
}

SYSTEM = (
    "You are the task-grounding module of a robot. You get a 3D scene graph in compact "
    "JSON (metres; z is up unless 'up' says otherwise; each part may have a 'centre' and "
    "a 'position' such as 'top left', which is relative to its object's front as seen by "
    "someone facing it) and a task. Answer with the part ids that the robot must act on, "
    "best first. For picking up or moving a whole object, list all of that object's part "
    "ids and set whole_object to true. For a handle, answer the handle's id. If nothing in "
    "the graph fits, answer an empty part_ids list. Reply with one JSON object only: "
    '{"part_ids": ["..."], "object_id": "...", "whole_object": false, "explanation": "..."}'
)


def query_messages(index: SceneIndex, query: str) -> list[dict[str, Any]]:
    """The prompt: the compact graph with part centres and grid positions, then the task."""
    centres = {pid: p.centre for o in index.objects for pid, p in o.parts.items()}
    positions = {pid: p.position for o in index.objects for pid, p in o.parts.items()
                 if p.position}
    graph = compact_text(index.graph, centres, positions)
    return [{"role": "system", "content": SYSTEM},
            {"role": "user", "content": f"Scene graph (JSON):\n{graph}\n\nTask: "
                                        f"{json.dumps(query, ensure_ascii=True)}"}]


def validate_query_answer(value: Any, index: SceneIndex) -> dict[str, Any]:
    """The reply checked against ``QUERY_SCHEMA`` and the graph (``AnswerError`` says why)."""
    try:
        jsonschema.validate(value, QUERY_SCHEMA)
    except jsonschema.ValidationError as exc:
        raise AnswerError(f"the answer does not match the schema: {exc.message}.") from None
    owner = {pid: o.node.id for o in index.objects for pid in o.parts}
    bad = [p for p in value["part_ids"] if p not in owner]
    if bad:
        raise AnswerError(f"part ids {bad} do not exist in the scene graph; use only the "
                          "'id' values of the parts listed.")
    if not value["part_ids"]:
        raise AnswerError("no part ids: the task does not match the scene graph.")
    oid = value.get("object_id")
    first = owner[value["part_ids"][0]]
    if oid not in (None, "", first):
        raise AnswerError(f"object_id {oid!r} is not the object of part "
                          f"{value['part_ids'][0]!r} (that is {first!r}).")
    return {"part_ids": list(dict.fromkeys(value["part_ids"])), "object_id": first,
            "whole_object": bool(value.get("whole_object", False)),
            "explanation": str(value.get("explanation", ""))}


class LiteLLMQueryReasoner(QueryReasoner):
    """Compact graph + task to a model via the litellm reasoner; offline fallback."""

    name = "litellm"

    def __init__(self, cfg: LiteLLMReasonerConfig | None = None,
                 offline: OfflineQueryReasoner | None = None) -> None:
        self.llm = LiteLLMReasoner(cfg or LiteLLMReasonerConfig())
        self.offline = offline or OfflineQueryReasoner()

    def answer(self, index: SceneIndex, query: str, top_k: int = 3) -> QueryAnswer:
        messages = query_messages(index, query)
        answer, info = self.llm.ask("query", query[:80], messages, QUERY_SCHEMA,
                                     lambda v: validate_query_answer(v, index))
        info = {k: v for k, v in info.items() if k != "run_totals"}
        if answer is None:
            try:
                out = self.offline.answer(index, query, top_k)
            except NoMatchError as exc:
                raise NoMatchError(f"{exc} (the model gave no valid answer either: "
                                   f"{info.get('fallback_reason', 'no answer')})") from None
            out.reasoner = "litellm"
            out.provenance = {"fallback": "offline", **info, "offline": out.provenance}
            return out
        verb, _ = split_verb(normalise(query))
        ids = answer["part_ids"]
        oid = answer["object_id"]
        if answer["whole_object"]:
            ranked = [Candidate(oid, ids, "", "model answer (whole object)", 1.0)]
        else:
            ranked = [Candidate(index.by_id[_owner(index, p)].node.id, [p], p,
                                "model answer", 1.0 - 0.01 * i)
                      for i, p in enumerate(ids[:max(1, top_k)])]
        action = verb or ("pick up" if answer["whole_object"] else "")
        return build_answer(index, query, action, ranked, "litellm",
                            {**info, "explanation": answer["explanation"]})


def _owner(index: SceneIndex, part_id: str) -> str:
    return next(o.node.id for o in index.objects if part_id in o.parts)


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(kind="query_reasoner", name="litellm", factory=LiteLLMQueryReasoner,
                      config=LiteLLMReasonerConfig, requires=("litellm",),
                      description="task queries by a model through litellm (the compact "
                                  "graph and the task), validated; offline fallback")


__all__ = ["LiteLLMQueryReasoner", "QUERY_SCHEMA", "query_messages", "validate_query_answer"]
