"""A local OpenAI-compatible chat endpoint for tests (a ThreadingHTTPServer on 127.0.0.1, port 0), scripted per
test, for the plug-ins that talk to one (the LLM parser, the set-of-marks VLM grounder). No network beyond localhost."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest


def chat(content: str) -> tuple[int, str]:
    """A 200 chat-completions reply whose assistant message is ``content``."""
    return 200, json.dumps({"id": "x", "object": "chat.completion",
                            "choices": [{"index": 0, "message": {"role": "assistant", "content": content},
                                         "finish_reason": "stop"}]})


class Endpoint:
    """Answers POST /v1/chat/completions: each request takes the next ``script`` step, a (status, body) pair,
    ``("sleep", seconds)`` (stall, then answer ``after_sleep``) or a callable of the request body returning a
    step; ``responder`` (body -> step), when set, answers every request instead. ``requests`` records the path,
    headers and JSON body of each."""

    def __init__(self, after_sleep: str = ""):
        self.script: list = []
        self.responder: Callable[[dict], tuple] | None = None
        self.requests: list[dict] = []
        ep = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):  # noqa: N802 - http.server's name
                body = json.loads(self.rfile.read(int(self.headers.get("Content-Length", 0))))
                ep.requests.append({"path": self.path, "headers": dict(self.headers), "body": body})
                if ep.responder is not None:
                    step = ep.responder(body)
                else:
                    step = ep.script.pop(0) if ep.script else (500, '{"error": {"message": "script exhausted"}}')
                if callable(step):
                    step = step(body)
                if step[0] == "sleep":
                    time.sleep(step[1])
                    step = chat(after_sleep)
                status, text = step
                data = text.encode()
                try:
                    self.send_response(status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    self.end_headers()
                    self.wfile.write(data)
                except OSError:  # the client gave up (the timeout tests)
                    pass

            def log_message(self, *args):
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.thread = threading.Thread(target=self.server.serve_forever, args=(0.05,), daemon=True)
        self.thread.start()
        self.base_url = f"http://127.0.0.1:{self.server.server_address[1]}/v1"

    def close(self):
        self.server.shutdown()
        self.server.server_close()


def endpoint_fixture(after_sleep: str = ""):
    """A pytest fixture yielding an :class:`Endpoint` that is closed after the test."""

    @pytest.fixture
    def endpoint():
        ep = Endpoint(after_sleep)
        yield ep
        ep.close()

    return endpoint
