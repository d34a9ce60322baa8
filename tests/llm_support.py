"""A scripted OpenAI-compatible HTTP endpoint on 127.0.0.1 for the LLM client tests (shared by
``test_llm_provider`` and ``test_llm_honest``)."""

from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

Reply = tuple[int, dict[str, Any]] | tuple[int, str, Any]


class ScriptedServer:
    """Each POST gets the next reply: ``(status, json body)`` or ``(status, content type, body)`` (a body
    of bytes is sent as is). ``repeat_last``: the last reply answers every later request; otherwise an
    exhausted script answers ``exhausted``. The request bodies are kept in ``bodies``."""

    def __init__(self, replies: list[Reply], repeat_last: bool = False,
                 exhausted: Reply = (500, {"error": "script exhausted"})) -> None:
        self.replies = [r if len(r) == 3 else (r[0], "application/json", r[1]) for r in replies]
        self.repeat_last = repeat_last
        self.exhausted = exhausted if len(exhausted) == 3 else (exhausted[0], "application/json", exhausted[1])
        self.bodies: list[dict[str, Any]] = []
        outer = self

        class H(BaseHTTPRequestHandler):
            def do_POST(self) -> None:  # noqa: N802
                n = int(self.headers.get("content-length", 0))
                outer.bodies.append(json.loads(self.rfile.read(n)))
                if outer.repeat_last and len(outer.replies) == 1:
                    status, ctype, body = outer.replies[0]
                else:
                    status, ctype, body = outer.replies.pop(0) if outer.replies else outer.exhausted
                data = body if isinstance(body, bytes) else json.dumps(body).encode()
                self.send_response(status)
                self.send_header("content-type", ctype)
                self.send_header("content-length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def log_message(self, *a: Any) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), H)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    def __enter__(self) -> ScriptedServer:
        self.thread.start()
        return self

    def __exit__(self, *a: Any) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
