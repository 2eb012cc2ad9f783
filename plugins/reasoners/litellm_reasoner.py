"""A vision-language-model reasoner through litellm (the paper's GPT-5 prompting).

Any model litellm can call (default ``gpt-5``; ``openai/...`` with ``api_base`` for an
OpenAI-compatible server such as vLLM or Ollama) gets the paper's visual prompt: the
annotated key frame with numbered hinge candidates and the parts' 3D data as text
(``vlm_prompt``), and answers JSON: the object's category and, per part, its label,
motion (revolute / prismatic / fixed), hinge start and end vertices (right-hand rule),
slide edge, and material candidates with probabilities (``vlm_answer``).

What the model says is never trusted: the reply is parsed as JSON (never evaluated),
checked against a schema and against the view (indices exist, a hinge has two distinct
vertices and a non-zero axis, ...); material names are mapped onto the knowledge base,
whose cited constants are used (the model never supplies E, nu or rho). A bad reply is
retried with the reason fed back; timeouts, rate limits, connection errors, refusals
and malformed JSON are retried with exponential backoff. After ``max_retries`` the
rules reasoner answers that view instead and the answer's provenance records why.

Validated answers are cached on disk by the hash of the full prompt (``vlm_cache``): a
rerun of the same input makes no calls. Tokens and cost of every call are kept in
``usage()`` and, once ``set_run_dir`` (or ``usage_log``) names a place, written as JSON
lines. The API key is read from the environment variable ``api_key_env`` names at call
time and is never stored, logged or written.

litellm is imported only when the reasoner is built: the registry loads this module on
machines without it, and building it there raises a ``ConfigError`` with the install
hint.
"""

from __future__ import annotations

import copy
import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

from physgraph_core.errors import ConfigError, PhysGraphError
from physgraph_core.interfaces import PluginConfig, Reasoner
from physgraph_core.optional import require
from physgraph_core.types import Material, ReasoningView, RelationQuery, ViewAnswer

from .rules import RulesReasoner, RulesReasonerConfig
from .vlm_answer import (
    DEFAULT_RELATIONS,
    SCHEMA_VERSION,
    parse_json,
    relation_schema,
    to_view_answer,
    validate_relation,
    validate_view_answer,
    view_schema,
)
from .vlm_cache import AnswerCache, UsageLog, cache_key, default_cache_dir
from .vlm_prompt import relation_messages, view_messages

log = logging.getLogger(__name__)

RESPONSE_FORMATS = ("auto", "json_schema", "json_object", "none")
IMAGE_FORMATS = ("png", "jpeg")
FALLBACKS = ("rules", "error")
USAGE_FILE = "reasoner_usage.jsonl"
_ERROR_CHARS = 300


@dataclass
class LiteLLMReasonerConfig(PluginConfig):
    name: str = "litellm"
    model: str = "gpt-5"  # any litellm model string: gpt-5, openai/<name>, anthropic/<name>, ...
    api_base: str = ""  # e.g. http://localhost:8000/v1 for an OpenAI-compatible server
    api_key_env: str = ""  # NAME of the env var with the key; "" = litellm's default for the provider
    temperature: Optional[float] = None  # None: the model's default (gpt-5 accepts only 1)
    reasoning_effort: str = ""  # reasoning models: minimal | low | medium | high; "" = default
    max_tokens: int = 8192  # completion budget (reasoning tokens count towards it)
    timeout_s: float = 120.0  # per call
    max_retries: int = 3  # retries after the first call, then the fallback answers
    backoff_s: float = 2.0  # wait before retry n: backoff_s * 2**(n-1), at most max_backoff_s
    max_backoff_s: float = 60.0
    response_format: str = "auto"  # auto | json_schema | json_object | none (always validated)
    image_max_side: int = 1024  # px; the prompt image is shrunk to this (0 = never)
    image_format: str = "png"  # png (lossless labels) | jpeg
    crop_margin: float = 0.25  # crop to the object's box + this share per side; < 0: whole frame
    cache: bool = True
    cache_dir: str = ""  # "" = $PHYSGRAPH_CACHE_DIR/litellm or ~/.cache/physgraph/litellm
    usage_log: str = ""  # JSON-lines path for the token/cost log; "" = memory (or the run dir)
    fallback: str = "rules"  # rules: the rules reasoner answers; error: raise
    relate_with_model: bool = True  # False: object relations come from the rules reasoner
    relations: list[str] = field(default_factory=lambda: list(DEFAULT_RELATIONS))
    local_cost_map: bool = True  # use litellm's bundled price table (no fetch at import)


def import_litellm(local_cost_map: bool = True) -> Any:
    """The litellm package, or a ConfigError that says how to get it."""
    if local_cost_map:
        os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
    litellm = require("litellm", "reasoner 'litellm'")
    litellm.suppress_debug_info = True  # no "Give Feedback / Get Help" banners on errors
    return litellm


def _check_config(cfg: LiteLLMReasonerConfig) -> None:
    def bad(key: str, msg: str) -> ConfigError:
        return ConfigError(f"reasoner.{key} {msg}")

    if not cfg.model.strip():
        raise bad("model", "is empty: give a litellm model name, e.g. gpt-5")
    if cfg.response_format not in RESPONSE_FORMATS:
        raise bad("response_format", f"must be one of {RESPONSE_FORMATS}, got {cfg.response_format!r}")
    if cfg.image_format not in IMAGE_FORMATS:
        raise bad("image_format", f"must be one of {IMAGE_FORMATS}, got {cfg.image_format!r}")
    if cfg.fallback not in FALLBACKS:
        raise bad("fallback", f"must be one of {FALLBACKS}, got {cfg.fallback!r}")
    if cfg.max_retries < 0 or cfg.backoff_s < 0 or cfg.max_backoff_s < 0:
        raise bad("max_retries", "/ backoff_s / max_backoff_s must be >= 0")
    if cfg.timeout_s <= 0 or cfg.max_tokens < 1 or cfg.image_max_side < 0:
        raise bad("timeout_s", "must be > 0, max_tokens >= 1 and image_max_side >= 0")
    if cfg.temperature is not None and not 0.0 <= cfg.temperature <= 2.0:
        raise bad("temperature", f"must be in [0, 2] or null, got {cfg.temperature}")
    if not cfg.relations or any(not isinstance(r, str) or not r.strip() for r in cfg.relations):
        raise bad("relations", "must be a non-empty list of relation names")
    if cfg.api_key_env and cfg.api_key_env not in os.environ:
        raise bad("api_key_env", f"names the environment variable {cfg.api_key_env!r}, which is "
                  "not set: export it with the API key (the key itself never goes in a config)")


class LiteLLMReasoner(Reasoner):
    """The paper's VLM reasoning through litellm, validated, cached, with a rules fallback."""

    def __init__(self, cfg: LiteLLMReasonerConfig) -> None:
        _check_config(cfg)
        self.cfg = cfg
        self._litellm = import_litellm(cfg.local_cost_map)
        self.rules = RulesReasoner(RulesReasonerConfig())
        self.materials: dict[str, Material] = dict(self.rules.materials)
        self.material_names = sorted(self.materials)
        self.relations = [" ".join(r.split()).lower() for r in cfg.relations]
        folder = Path(cfg.cache_dir).expanduser() if cfg.cache_dir else default_cache_dir()
        self.cache = AnswerCache(folder, cfg.cache)
        self.usage_log = UsageLog(Path(cfg.usage_log).expanduser() if cfg.usage_log else None)
        self._disabled: str | None = None  # set after an error no retry can fix (bad key)
        ex = self._litellm
        self._transient = tuple(getattr(ex, n) for n in (
            "Timeout", "RateLimitError", "APIConnectionError", "ServiceUnavailableError",
            "InternalServerError") if hasattr(ex, n))
        self._refusals = tuple(getattr(ex, n) for n in ("ContentPolicyViolationError",)
                               if hasattr(ex, n))
        self._fatal = tuple(getattr(ex, n) for n in (
            "AuthenticationError", "PermissionDeniedError", "NotFoundError") if hasattr(ex, n))
        self._bad_request = tuple(getattr(ex, n) for n in ("BadRequestError",) if hasattr(ex, n))
        if not cfg.api_key_env and not cfg.api_base:
            self._check_environment()

    def _check_environment(self) -> None:
        """Fail at build time, not after perception, when the provider's key is missing."""
        try:
            env = self._litellm.validate_environment(model=self.cfg.model)
        except Exception:  # noqa: BLE001 - an unknown provider: litellm will say at call time
            return
        if not env.get("keys_in_environment", True):
            missing = ", ".join(env.get("missing_keys") or []) or "an API key"
            raise ConfigError(f"reasoner.model {self.cfg.model!r} needs {missing} in the "
                              "environment: export it, or set reasoner.api_key_env to the "
                              "name of the variable that holds the key (or reasoner.api_base "
                              "for a local server)")

    # -- the run's output folder and usage --------------------------------------------------
    def set_run_dir(self, run_dir: Path) -> Path:
        """Write the token/cost log into ``run_dir`` (unless ``usage_log`` names a file)."""
        if not self.cfg.usage_log:
            self.usage_log.path = Path(run_dir) / USAGE_FILE
            self.usage_log.flush()
        return self.usage_log.path  # type: ignore[return-value]

    def usage(self) -> dict[str, Any]:
        """Totals over this reasoner's calls (tokens, cost in USD or None, cache hits,
        fallbacks) and the per-call records."""
        return {"model": self.cfg.model, **self.usage_log.totals(),
                "records": [dict(r) for r in self.usage_log.records]}

    # -- the interface ---------------------------------------------------------------------
    def reason(self, view: ReasoningView) -> ViewAnswer:
        messages = view_messages(view, self.material_names, max_side=self.cfg.image_max_side,
                                 margin=self.cfg.crop_margin, image_format=self.cfg.image_format)
        schema = view_schema(self.material_names)
        answer, info = self.ask("view", view.object_id, messages, schema,
                                 lambda value: validate_view_answer(value, view, self.materials))
        if answer is not None:
            out = to_view_answer(answer, self.materials, {"reasoner": "litellm", **info})
            # wall thickness is a category prior, not something to read off an image
            out.wall_thickness_m, out.closed_shell = self.rules.shell_prior(out.object_label, view)
            return out
        self._fallback(f"object {view.object_id}", info)
        ruled = self.rules.reason(view)
        ruled.provenance = {"reasoner": "litellm", "fallback": "rules", **info,
                            "rules": ruled.provenance}
        return ruled

    def relate(self, query: RelationQuery) -> tuple[str, float]:
        if not self.cfg.relate_with_model:
            return self.rules.relate(query)
        messages = relation_messages(query, self.relations)
        schema = relation_schema(self.relations)
        what = f"{query.source.id}->{query.target.id}"
        answer, info = self.ask("relation", what, messages, schema,
                                 lambda value: validate_relation(value, self.relations, query))
        if answer is not None:
            return str(answer["relation"]), float(answer["confidence"])
        self._fallback(f"relation {what}", info)
        return self.rules.relate(query)

    # -- one question, with cache, retries and validation ----------------------------------
    def _fallback(self, what: str, info: dict[str, Any]) -> None:
        reason = info.get("fallback_reason", "no valid answer")
        if self.cfg.fallback == "error":
            raise PhysGraphError(f"reasoner litellm ({self.cfg.model}): no valid answer for "
                                 f"{what} after {info.get('attempts', 0)} attempt(s): {reason}")
        log.warning("reasoner litellm: %s falls back to the rules reasoner (%s)", what, reason)

    def _response_format(self, name: str, schema: dict[str, Any]) -> dict[str, Any] | None:
        mode = self.cfg.response_format
        if mode == "auto":
            mode = "none"
            try:
                if self._litellm.supports_response_schema(model=self.cfg.model):
                    mode = "json_schema"
                elif "response_format" in (self._litellm.get_supported_openai_params(
                        model=self.cfg.model) or []):
                    mode = "json_object"
            except Exception:  # noqa: BLE001 - unknown models: plain text, validated anyway
                mode = "none"
        if mode == "json_schema":
            return {"type": "json_schema",
                    "json_schema": {"name": name, "schema": schema, "strict": False}}
        if mode == "json_object":
            return {"type": "json_object"}
        return None

    def _key_material(self, messages: list[dict[str, Any]], rf: dict[str, Any] | None) -> dict[str, Any]:
        c = self.cfg
        return {"schema_version": SCHEMA_VERSION, "model": c.model, "messages": messages,
                "temperature": c.temperature, "max_tokens": c.max_tokens,
                "reasoning_effort": c.reasoning_effort, "response_format": rf}

    def ask(self, kind: str, what: str, messages: list[dict[str, Any]], schema: dict[str, Any],
             validate: Callable[[Any], dict[str, Any]]) -> tuple[dict[str, Any] | None, dict[str, Any]]:
        """(validated answer or None, provenance) for one prompt."""
        c = self.cfg
        rf = self._response_format(f"physgraph_{kind}", schema)
        key = cache_key(self._key_material(messages, rf))
        base = {"model": c.model, "cache_key": key, "schema_version": SCHEMA_VERSION}
        hit = self.cache.get(key, SCHEMA_VERSION)
        if hit is not None:
            try:  # a cached answer is checked again: the file may have been edited
                hit["answer"] = validate(copy.deepcopy(hit["answer"]))
            except Exception as exc:  # noqa: BLE001
                log.warning("reasoner litellm: ignoring the cached answer %s (%s)", key,
                            _clip(str(exc)))
                hit = None
        if hit is not None:
            self.usage_log.add({"event": "cache_hit", "kind": kind, "item": what, "cache_key": key})
            return hit["answer"], {**base, "cache": "hit", "attempts": 0,
                                   "usage": {"prompt_tokens": 0, "completion_tokens": 0,
                                             "cost_usd": 0.0},
                                   "run_totals": self.usage_log.totals()}
        if self._disabled is not None:
            info = {**base, "cache": "miss", "attempts": 0, "fallback_reason": self._disabled}
            self.usage_log.add({"event": "fallback", "kind": kind, "item": what,
                                "reason": self._disabled, "attempts": 0})
            info["run_totals"] = self.usage_log.totals()
            return None, info
        convo = list(messages)
        errors: list[str] = []
        spent = {"prompt_tokens": 0, "completion_tokens": 0, "cost_usd": 0.0}
        cost_known = True
        attempts = 0
        for attempt in range(1, c.max_retries + 2):
            if attempt > 1:
                time.sleep(min(c.backoff_s * 2 ** (attempt - 2), c.max_backoff_s))
            attempts = attempt
            record: dict[str, Any] = {"event": "call", "kind": kind, "item": what,
                                      "attempt": attempt, "model": c.model, "cache_key": key,
                                      "ok": False, "prompt_tokens": None,
                                      "completion_tokens": None, "cost_usd": None}
            t0 = time.perf_counter()
            try:
                resp = self._litellm.completion(**self._call_args(convo, rf))
            except Exception as exc:  # noqa: BLE001 - sorted below; never escapes
                record["latency_s"] = round(time.perf_counter() - t0, 3)
                error = f"{type(exc).__name__}: {_clip(str(exc))}"
                record["outcome"] = error
                self.usage_log.add(record)
                errors.append(error)
                if isinstance(exc, self._transient) or isinstance(exc, self._refusals):
                    continue
                if isinstance(exc, self._fatal):
                    self._disabled = f"disabled after {error}"
                    break
                if isinstance(exc, self._bad_request):
                    if rf is not None and "response_format" in str(exc).lower():
                        rf = None  # the server rejects structured output: ask in plain text
                        continue
                    break
                continue  # anything else litellm raises: retry
            record["latency_s"] = round(time.perf_counter() - t0, 3)
            record.update(self._usage_of(resp))
            for k in ("prompt_tokens", "completion_tokens"):
                spent[k] += int(record[k] or 0)
            if record["cost_usd"] is None:
                cost_known = False
            else:
                spent["cost_usd"] += float(record["cost_usd"])
            content, problem = _content(resp)
            if problem is not None:
                record["outcome"] = problem
                self.usage_log.add(record)
                errors.append(problem)
                continue
            try:
                answer = validate(parse_json(content))
            except Exception as exc:  # noqa: BLE001 - AnswerError, or a check tripping on odd input
                record["outcome"] = f"invalid: {_clip(str(exc))}"
                self.usage_log.add(record)
                errors.append(f"invalid answer: {_clip(str(exc))}")
                convo = list(messages) + [
                    {"role": "assistant", "content": content[:8000]},
                    {"role": "user", "content": f"Your answer was rejected: {exc} Reply again "
                     "with the corrected JSON object only."}]
                continue
            record["ok"], record["outcome"] = True, "answer"
            self.usage_log.add(record)
            spent["cost_usd"] = round(spent["cost_usd"], 8) if cost_known else None
            self.cache.put(key, {"schema_version": SCHEMA_VERSION, "kind": kind,
                                 "model": c.model, "answer": answer, "attempts": attempt,
                                 "usage": spent})
            return answer, {**base, "cache": "miss", "attempts": attempt, "retried": errors,
                            "usage": spent, "run_totals": self.usage_log.totals()}
        reason = errors[-1] if errors else "no attempt made"
        self.usage_log.add({"event": "fallback", "kind": kind, "item": what, "reason": reason,
                            "attempts": attempts})
        spent["cost_usd"] = round(spent["cost_usd"], 8) if cost_known else None
        return None, {**base, "cache": "miss", "attempts": attempts, "errors": errors,
                      "fallback_reason": reason, "usage": spent,
                      "run_totals": self.usage_log.totals()}

    def _call_args(self, messages: list[dict[str, Any]], rf: dict[str, Any] | None) -> dict[str, Any]:
        c = self.cfg
        args: dict[str, Any] = {"model": c.model, "messages": messages, "timeout": c.timeout_s,
                                "max_tokens": c.max_tokens, "num_retries": 0, "max_retries": 0,
                                "drop_params": True}
        if c.api_base:
            args["api_base"] = c.api_base
        if c.api_key_env:
            key = os.environ.get(c.api_key_env)
            if key:
                args["api_key"] = key
        if c.temperature is not None:
            args["temperature"] = c.temperature
        if c.reasoning_effort:
            args["reasoning_effort"] = c.reasoning_effort
        if rf is not None:
            args["response_format"] = rf
        return args

    def _usage_of(self, resp: Any) -> dict[str, Any]:
        usage = getattr(resp, "usage", None)
        out: dict[str, Any] = {
            "prompt_tokens": _int_or_none(getattr(usage, "prompt_tokens", None)),
            "completion_tokens": _int_or_none(getattr(usage, "completion_tokens", None)),
            "cost_usd": None,
            "response_model": str(getattr(resp, "model", "") or ""),
        }
        try:
            cost = self._litellm.completion_cost(completion_response=resp)
            out["cost_usd"] = float(cost) if cost is not None else None
        except Exception:  # noqa: BLE001 - an unpriced model: cost unknown
            pass
        return out


def _int_or_none(x: Any) -> int | None:
    try:
        return int(x) if x is not None else None
    except (TypeError, ValueError):
        return None


def _clip(text: str) -> str:
    return text if len(text) <= _ERROR_CHARS else text[:_ERROR_CHARS] + "..."


def _content(resp: Any) -> tuple[str, str | None]:
    """(reply text, problem or None): refusals, empty or cut-off replies are problems."""
    try:
        choice = resp.choices[0]
        message = choice.message
    except (AttributeError, IndexError, TypeError):
        return "", "the response has no choices"
    refusal = getattr(message, "refusal", None)
    if refusal:
        return "", f"refusal: {_clip(str(refusal))}"
    finish = getattr(choice, "finish_reason", None)
    if finish == "content_filter":
        return "", "refusal: the reply was withheld by the content filter"
    content = getattr(message, "content", None)
    if not isinstance(content, str) or not content.strip():
        if finish == "length":
            return "", "empty reply: the token budget ran out (raise reasoner.max_tokens)"
        return "", "refusal: the reply is empty"
    return content, None


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="reasoner",
        name="litellm",
        factory=LiteLLMReasoner,
        config=LiteLLMReasonerConfig,
        requires=("litellm",),
        description="A vision-language model via litellm (default gpt-5), validated, cached; "
                    "rules fallback",
    )
