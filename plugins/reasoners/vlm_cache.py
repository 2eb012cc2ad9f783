"""On-disk answer cache and the per-run token/cost log of the ``litellm`` reasoner.

Cache: one JSON file per validated answer, ``<dir>/<key[:2]>/<key>.json``, where ``key`` is
the sha256 of the canonical JSON of (schema version, model, the full prompt messages with
the base64 image, temperature, max tokens, reasoning effort, response format). A rerun on
the same input makes the same prompt, so it reads the answer back and calls nothing.
Only answers that passed validation are stored (a fallback is not, so a later run tries
the model again). Files are written atomically; an unreadable or foreign file is a miss.

Neither file ever holds the API key: the key is read from its environment variable at
call time and is never part of the key material, the cached record or a log line. Model
text is stored only as JSON strings (``json.dumps`` escapes it).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

from physgraph_core.atomic import write_text


def default_cache_dir() -> Path:
    """``$PHYSGRAPH_CACHE_DIR/litellm``, else ``$XDG_CACHE_HOME/physgraph/litellm``, else
    ``~/.cache/physgraph/litellm``."""
    root = os.environ.get("PHYSGRAPH_CACHE_DIR")
    if root:
        return Path(root).expanduser() / "litellm"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "physgraph" / "litellm"


def cache_key(material: dict[str, Any]) -> str:
    blob = json.dumps(material, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


class AnswerCache:
    """Validated answers by prompt hash; ``enabled=False`` makes every lookup a miss."""

    def __init__(self, folder: Path, enabled: bool = True) -> None:
        self.folder = Path(folder)
        self.enabled = enabled

    def path(self, key: str) -> Path:
        return self.folder / key[:2] / f"{key}.json"

    def get(self, key: str, schema_version: str) -> dict[str, Any] | None:
        if not self.enabled:
            return None
        try:
            record = json.loads(self.path(key).read_text("utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(record, dict) or record.get("key") != key \
                or record.get("schema_version") != schema_version \
                or not isinstance(record.get("answer"), dict):
            return None
        return record

    def put(self, key: str, record: dict[str, Any]) -> None:
        if not self.enabled:
            return
        write_text(self.path(key), json.dumps({"key": key, **record}, indent=1,
                                              ensure_ascii=True) + "\n")


class UsageLog:
    """Tokens and cost of every model call of this run, in memory and, when a path is set,
    as JSON lines (rewritten atomically after each call, so the file is always whole)."""

    def __init__(self, path: Path | None = None) -> None:
        self.path = path
        self.records: list[dict[str, Any]] = []

    def add(self, record: dict[str, Any]) -> None:
        self.records.append(record)
        self.flush()

    def flush(self) -> None:
        if self.path is not None:
            write_text(self.path, "".join(json.dumps(r, ensure_ascii=True, sort_keys=True) + "\n"
                                          for r in self.records))

    def totals(self) -> dict[str, Any]:
        calls = [r for r in self.records if r.get("event") == "call"]
        costs = [r.get("cost_usd") for r in calls]
        known = [c for c in costs if isinstance(c, (int, float))]
        return {
            "calls": len(calls),
            "failed_calls": sum(1 for r in calls if not r.get("ok")),
            "cache_hits": sum(1 for r in self.records if r.get("event") == "cache_hit"),
            "fallbacks": sum(1 for r in self.records if r.get("event") == "fallback"),
            "prompt_tokens": sum(int(r.get("prompt_tokens") or 0) for r in calls),
            "completion_tokens": sum(int(r.get("completion_tokens") or 0) for r in calls),
            # None when no call's cost is known (a local or unpriced model)
            "cost_usd": round(sum(known), 8) if known else None,
            "calls_without_cost": len(costs) - len(known),
        }
