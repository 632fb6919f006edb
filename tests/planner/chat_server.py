"""A real local HTTP server speaking the OpenAI chat-completions protocol, for planner tests.

``ChatServer`` runs ``http.server`` in a thread on ``127.0.0.1`` (port 0: the OS picks a free
one). ``POST /v1/chat/completions`` answers from a queue of scripted replies and records every
request it received (path, headers, JSON body). Scripted replies:

- ``reply("...")``: HTTP 200 with a chat completion whose message content is the text;
- ``status(429, retry_after="0")``, ``status(500)``: an error with an OpenAI-style error body;
- ``hang(seconds)``: wait that long before answering (past the client's timeout);
- ``trickle("...", every_s)``: HTTP 200 whose body arrives one byte at a time;
- ``raw(b"...")``: HTTP 200 with an arbitrary body (e.g. not JSON at all).

When the queue is empty the server answers HTTP 500 "no scripted reply left", so a test that
makes more calls than it scripted fails loudly (with ``max_retries=0``).
"""

from __future__ import annotations

import json
import threading
from collections import deque
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Self


@dataclass(frozen=True)
class Scripted:
    """One scripted HTTP answer."""

    status: int = 200
    content: str | None = None  # chat message content (for status 200)
    body: bytes | None = None  # raw body, overrides content
    headers: dict[str, str] = field(default_factory=dict)
    delay_s: float = 0.0
    finish_reason: str = "stop"
    trickle_s: float = 0.0  # pause between the body's bytes (a server that never stalls a read)


def reply(content: str | dict | list, **kw: Any) -> Scripted:
    """HTTP 200 with ``content`` (a dict/list is sent as its JSON text)."""
    text = content if isinstance(content, str) else json.dumps(content)
    return Scripted(content=text, **kw)


def status(code: int, *, retry_after: str | None = None, message: str = "scripted error") -> Scripted:
    headers = {} if retry_after is None else {"Retry-After": retry_after}
    body = json.dumps({"error": {"message": message, "type": "scripted", "code": code}}).encode()
    return Scripted(status=code, body=body, headers=headers)


def hang(seconds: float, then: str = "{}") -> Scripted:
    return Scripted(content=then, delay_s=seconds)


def trickle(content: str, every_s: float) -> Scripted:
    """HTTP 200 with ``content``, its body sent one byte per ``every_s`` seconds."""
    return Scripted(content=content, trickle_s=every_s)


def raw(body: bytes) -> Scripted:
    return Scripted(body=body, headers={"Content-Type": "application/json"})


@dataclass(frozen=True)
class Received:
    """One request the server received."""

    path: str
    headers: dict[str, str]
    body: Any

    @property
    def messages(self) -> list[dict[str, Any]]:
        return self.body.get("messages", []) if isinstance(self.body, dict) else []

    def text(self) -> str:
        """Every text of every message, joined (image parts left out)."""
        out = []
        for m in self.messages:
            c = m.get("content")
            if isinstance(c, str):
                out.append(c)
            elif isinstance(c, list):
                out += [p.get("text", "") for p in c if p.get("type") == "text"]
        return "\n".join(out)

    def images(self) -> list[dict[str, Any]]:
        return [p["image_url"] for m in self.messages if isinstance(m.get("content"), list)
                for p in m["content"] if p.get("type") == "image_url"]


class ChatServer:
    """The server; use as a context manager or call :meth:`close`."""

    def __init__(self) -> None:
        self.queue: deque[Scripted] = deque()
        self.requests: list[Received] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args: Any) -> None:  # keep test output quiet
                pass

            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                data = self.rfile.read(length)
                try:
                    body = json.loads(data)
                except json.JSONDecodeError:
                    body = data.decode(errors="replace")
                with server._lock:
                    server.requests.append(Received(self.path, dict(self.headers), body))
                    item = server.queue.popleft() if server.queue else None
                if self.path.rstrip("/") != "/v1/chat/completions":
                    item = status(404, message=f"no route {self.path}")
                elif item is None:
                    item = status(500, message="no scripted reply left")
                if item.delay_s and server._stop.wait(item.delay_s):
                    return
                if item.body is not None:
                    payload = item.body
                else:
                    model = body.get("model", "scripted") if isinstance(body, dict) else "scripted"
                    payload = json.dumps({
                        "id": f"chatcmpl-{len(server.requests)}", "object": "chat.completion",
                        "created": 0, "model": model,
                        "choices": [{"index": 0, "finish_reason": item.finish_reason,
                                     "message": {"role": "assistant", "content": item.content}}],
                        "usage": {"prompt_tokens": 1, "completion_tokens": 1, "total_tokens": 2},
                    }).encode()
                try:
                    self.send_response(item.status)
                    headers = {"Content-Type": "application/json", **item.headers}
                    for k, v in headers.items():
                        self.send_header(k, v)
                    self.send_header("Content-Length", str(len(payload)))
                    self.end_headers()
                    if item.trickle_s:
                        for i in range(len(payload)):
                            if server._stop.wait(item.trickle_s):
                                return
                            self.wfile.write(payload[i:i + 1])
                            self.wfile.flush()
                    else:
                        self.wfile.write(payload)
                except (BrokenPipeError, ConnectionResetError):  # the client gave up (timeout)
                    pass

        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, daemon=True,
                                        kwargs={"poll_interval": 0.05})
        self._thread.start()

    @property
    def base_url(self) -> str:
        host, port = self._httpd.server_address[:2]
        return f"http://{host}:{port}/v1"

    def script(self, *items: Scripted | str | dict) -> None:
        """Queue answers (a plain string or dict is a 200 reply with that content)."""
        with self._lock:
            for it in items:
                self.queue.append(it if isinstance(it, Scripted) else reply(it))

    def close(self) -> None:
        self._stop.set()
        self._httpd.shutdown()
        self._httpd.server_close()
        self._thread.join(timeout=5)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
