"""Fixtures of the annotation tests."""

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest


class ChatServer:
    """Answers POST /v1/chat/completions and records the requests.

    The content of the answer is ``reply`` (a string), or ``reply(body)`` when it is callable.
    """

    def __init__(self):
        self.requests: list[dict] = []
        self.reply = "[]"
        self.status = 200
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):  # noqa: N802 (http.server's name)
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                server.requests.append({"path": self.path, "headers": dict(self.headers), "body": body})
                content = server.reply(body) if callable(server.reply) else server.reply
                payload = json.dumps({"choices": [{"message": {"role": "assistant", "content": content}}]})
                status = (
                    server.status.pop(0)
                    if isinstance(server.status, list) and len(server.status) > 1
                    else (server.status[0] if isinstance(server.status, list) else server.status)
                )  # a list: one per request
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.end_headers()
                self.wfile.write(payload.encode())

            def log_message(self, *args):
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"
        self.thread = threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True)
        self.thread.start()

    def close(self):
        """Stop serving and release the port."""
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def server():
    s = ChatServer()
    yield s
    s.close()


@pytest.fixture
def chat_server():
    """A chat-completions server on loopback, in a thread (``.url`` is its API base)."""
    server = ChatServer()
    yield server
    server.close()
