"""The viewer's HTTP side (stdlib ``http.server``): the bundled page, JSON state, images, and a
Server-Sent Events stream that pushes the state whenever it changes."""

from __future__ import annotations

import json
import logging
import threading
import time
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

from services.viewer.model import ViewModel

log = logging.getLogger(__name__)

STATIC_DIR = Path(__file__).resolve().parent / "static"
_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
    ".png": "image/png",
}
#: an SSE comment line is sent at least this often so proxies keep the stream open, s
KEEPALIVE_S = 10.0
#: at most this many state events per second per client (changes in between coalesce)
MAX_EVENTS_PER_S = 10.0


class ViewerServer(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, address: tuple[str, int], model: ViewModel) -> None:
        self.model = model
        self.clients = 0
        self.events_sent = 0
        self.lock = threading.Lock()
        super().__init__(address, ViewerHandler)


class ViewerHandler(BaseHTTPRequestHandler):
    server: ViewerServer
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: Any) -> None:
        log.debug("%s " + format, self.address_string(), *args)

    def _send(self, status: int, body: bytes, content_type: str, cache: bool = False) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "max-age=60" if cache else "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, obj: Any) -> None:
        self._send(HTTPStatus.OK, json.dumps(obj, allow_nan=False).encode(), "application/json")

    def _not_found(self) -> None:
        self._send(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain; charset=utf-8")

    def do_HEAD(self) -> None:
        self.do_GET()

    def do_GET(self) -> None:
        url = urlsplit(self.path)
        path = unquote(url.path)
        model = self.server.model
        if path in ("/", "/index.html"):
            self._static("index.html")
        elif path.startswith("/static/"):
            self._static(path[len("/static/") :])
        elif path == "/api/state":
            self._json(model.snapshot())
        elif path == "/api/events":
            self._events()
        elif path == "/healthz":
            self._json({"ok": True, "version": model.version, "clients": self.server.clients})
        else:
            try:
                frame: int | None = int(parse_qs(url.query)["frame"][0])
            except (KeyError, IndexError, ValueError):
                frame = None
            png = None
            if path == "/api/radar.png":
                png = model.radar_png(frame)
            elif path.startswith("/api/camera/") and path.endswith(".png"):
                png = model.camera_png(path[len("/api/camera/") : -len(".png")], frame)
            if png is None:
                self._not_found()
            else:
                self._send(HTTPStatus.OK, png, "image/png", cache=True)

    def _static(self, name: str) -> None:
        file = (STATIC_DIR / name).resolve()
        if STATIC_DIR not in file.parents or not file.is_file() or file.suffix not in _TYPES:
            self._not_found()
            return
        self._send(HTTPStatus.OK, file.read_bytes(), _TYPES[file.suffix])

    def _events(self) -> None:
        """``text/event-stream``: one ``state`` event now, then one per change (coalesced)."""
        model = self.server.model
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.send_header("Connection", "close")
        self.end_headers()
        self.close_connection = True
        with self.server.lock:
            self.server.clients += 1
        seen = -1
        last_write = 0.0
        try:
            self.wfile.write(b"retry: 1000\n\n")
            while not model.closed:
                version = model.wait(seen, KEEPALIVE_S)
                if model.closed:
                    break
                now = time.monotonic()
                if version != seen:
                    pause = 1.0 / MAX_EVENTS_PER_S - (now - last_write)
                    if pause > 0:
                        time.sleep(pause)
                    snap = model.snapshot()
                    seen = snap["version"]
                    data = json.dumps(snap, allow_nan=False)
                    self.wfile.write(f"event: state\nid: {seen}\ndata: {data}\n\n".encode())
                    with self.server.lock:
                        self.server.events_sent += 1
                else:
                    self.wfile.write(b": keepalive\n\n")
                self.wfile.flush()
                last_write = time.monotonic()
        except (BrokenPipeError, ConnectionResetError, TimeoutError):
            log.debug("event stream client went away")
        finally:
            with self.server.lock:
                self.server.clients -= 1


def start_server(host: str, port: int, model: ViewModel) -> ViewerServer:
    """Bind and serve in a daemon thread; ``port`` 0 picks a free one (see ``server_address``)."""
    server = ViewerServer((host, port), model)
    threading.Thread(target=server.serve_forever, name="viewer-http", daemon=True).start()
    return server
