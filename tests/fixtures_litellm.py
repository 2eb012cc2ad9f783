"""Shared test fixtures (litellm reasoner): a local OpenAI-compatible chat server.

``FakeChatServer`` listens on 127.0.0.1 (a free port) and answers
``POST .../chat/completions`` from a script of replies (a JSON answer, malformed text, a
refusal, an HTTP error, a delay longer than the client's timeout), recording every
request, so the tests drive the REAL litellm client end to end with no network. When
the script runs out it answers with ``default`` (a callable of the request body), which
the conformance fixture uses to answer any view or relation correctly.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import pytest

DATA = Path(__file__).parent / "data" / "litellm"
FAKE_KEY_ENV = "PHYSGRAPH_TEST_LLM_KEY"
FAKE_KEY = "sk-physgraph-test-DO-NOT-LEAK-0123456789abcdef"


def recorded(name: str) -> Any:
    return json.loads((DATA / name).read_text("utf-8"))


@dataclass
class Reply:
    """One scripted reply: message ``content`` (str or JSON-able), or a ``refusal``, or an
    HTTP ``status`` with an error body; ``delay_s`` first."""

    content: Any = None
    refusal: str | None = None
    status: int = 200
    delay_s: float = 0.0
    finish_reason: str = "stop"
    usage: tuple[int, int] = (1200, 300)

    def body(self, model: str) -> dict[str, Any]:
        if self.status != 200:
            kind = "rate_limit_exceeded" if self.status == 429 else "server_error"
            return {"error": {"message": f"scripted HTTP {self.status}", "type": kind,
                              "code": kind}}
        content = self.content
        if content is not None and not isinstance(content, str):
            content = json.dumps(content)
        p, c = self.usage
        return {
            "id": "chatcmpl-test", "object": "chat.completion", "created": 1700000000,
            "model": model,
            "choices": [{"index": 0, "finish_reason": self.finish_reason,
                         "message": {"role": "assistant", "content": content,
                                     "refusal": self.refusal}}],
            "usage": {"prompt_tokens": p, "completion_tokens": c, "total_tokens": p + c},
        }


@dataclass
class FakeChatServer:
    script: list[Reply] = field(default_factory=list)
    default: Callable[[dict[str, Any]], Reply] | None = None
    requests: list[dict[str, Any]] = field(default_factory=list)
    port: int = 0

    @property
    def api_base(self) -> str:
        return f"http://127.0.0.1:{self.port}/v1"

    def next_reply(self, body: dict[str, Any]) -> Reply:
        if self.script:
            return self.script.pop(0)
        if self.default is not None:
            return self.default(body)
        return Reply(status=500)

    def chat_requests(self) -> list[dict[str, Any]]:
        return [r for r in self.requests if r["path"].endswith("/chat/completions")]


def _handler(server: FakeChatServer) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args: Any) -> None:  # quiet
            pass

        def do_POST(self) -> None:  # noqa: N802
            length = int(self.headers.get("Content-Length") or 0)
            raw = self.rfile.read(length)
            try:
                body = json.loads(raw)
            except ValueError:
                body = {}
            server.requests.append({"path": self.path,
                                    "headers": {k.lower(): v for k, v in self.headers.items()},
                                    "body": body})
            if not self.path.endswith("/chat/completions"):
                self._send(404, {"error": {"message": f"no route {self.path}"}})
                return
            reply = server.next_reply(body)
            if reply.delay_s:
                time.sleep(reply.delay_s)
            self._send(reply.status, reply.body(str(body.get("model", "test-model"))))

        def _send(self, status: int, payload: dict[str, Any]) -> None:
            data = json.dumps(payload).encode("utf-8")
            try:
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                if status == 429:
                    self.send_header("Retry-After", "0")
                self.end_headers()
                self.wfile.write(data)
            except OSError:  # the client timed out and hung up
                pass

    return Handler


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    block_on_close = False


@pytest.fixture
def fake_chat_server() -> Iterator[FakeChatServer]:
    state = FakeChatServer()
    httpd = _Server(("127.0.0.1", 0), _handler(state))
    state.port = httpd.server_address[1]
    thread = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.05},
                              daemon=True)
    thread.start()
    try:
        yield state
    finally:
        httpd.shutdown()
        httpd.server_close()


def answer_any(body: dict[str, Any]) -> Reply:
    """A valid reply to any view or relation prompt: every part fixed wood, "next to"."""
    system = next((m["content"] for m in body.get("messages", []) if m["role"] == "system"), "")
    if "spatial-reasoning" in str(system):
        return Reply(content={"relation": "next to", "confidence": 0.5})
    user = next(m for m in body["messages"] if m["role"] == "user")
    prompt = next(c["text"] for c in user["content"] if c.get("type") == "text")
    geometry = json.loads(prompt.split("Geometry (JSON):\n", 1)[1])
    parts = [{"part": p["part"], "label": "body", "motion": "fixed", "hinge": None,
              "slide_edge": None, "materials": [{"name": "wood", "probability": 1.0}]}
             for p in geometry["parts"]]
    return Reply(content={"object_label": "cabinet", "parts": parts})


@pytest.fixture
def conformance_reasoner_litellm(fake_chat_server: FakeChatServer, tmp_path: Path,
                                 monkeypatch: pytest.MonkeyPatch) -> dict[str, object]:
    """litellm against the local fake server (skipped where litellm is not installed)."""
    os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")  # no fetch at import
    pytest.importorskip("litellm", reason="litellm is not installed (pip install 'physgraph[vlm]')",
                    exc_type=ImportError)
    monkeypatch.setenv(FAKE_KEY_ENV, FAKE_KEY)
    fake_chat_server.default = answer_any
    return {"model": "openai/gpt-5", "api_base": fake_chat_server.api_base,
            "api_key_env": FAKE_KEY_ENV, "cache_dir": str(tmp_path / "llm-cache"),
            "backoff_s": 0.0, "timeout_s": 10.0}



@pytest.fixture
def conformance_query_reasoner_litellm(conformance_reasoner_litellm: dict[str, object]
                                       ) -> dict[str, object]:
    """The litellm query reasoner: the reasoner's fake server and config."""
    return conformance_reasoner_litellm
