"""Fixtures of the annotation tests."""

import json
import threading
from collections import defaultdict
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest


@pytest.fixture
def read_rrd():
    """Read an .rrd file back with the rerun SDK: entity path -> column name -> values in row order."""
    import rerun.chunk

    def read(path) -> dict[str, dict[str, list]]:
        out: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
        for chunk in rerun.chunk.RrdReader(path).store().stream():
            if chunk.entity_path.startswith("/__"):  # recording properties
                continue
            batch = chunk.to_record_batch()
            for name in batch.schema.names:
                if name != "log_time" and not name.startswith("rerun.controls"):  # wall clock, row ids
                    out[chunk.entity_path][name] += batch.column(name).to_pylist()
        return out

    return read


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
