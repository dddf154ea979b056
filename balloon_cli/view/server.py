"""The local web server of `balloon view` (standard library ``http.server``, one thread per
request, in a background thread).

Endpoints (all under the printed URL):

* ``GET /``: the page (``page.html``: plain JavaScript polling the endpoints below).
* ``GET /frame.jpg?o=heat,filled,...``: the latest frame with those overlays, JPEG; 503
  before the first frame.
* ``GET /scatter.png``: the A/B scatter over the profile's model.
* ``GET /status.json``: FPS, lock state, the block's A/B, sample counts, the last message.
* ``POST /sample`` ``{"x", "y", "w", "h", "mode"}`` (frame pixels; ``target`` or
  ``background``): append the cells inside the rectangle, as ``balloon sample --cells``.
* ``POST /fit``: commit the CSVs and fit the profile, as ``balloon fit``.

The actions answer ``{"ok": true, ...}`` or ``{"ok": false, "error": "..."}`` (HTTP 400):
a library error is shown on the page, never a traceback.

It binds to 127.0.0.1 unless told otherwise; :func:`parse_listen` refuses another address
unless the caller allows it (``--listen`` given explicitly).
"""

from __future__ import annotations

import ipaddress
import json
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from urllib.parse import parse_qs, urlsplit

from balloon_cli.errors import BalloonError
from balloon_cli.firmware.cells import Rect
from balloon_cli.view import render
from balloon_cli.view.session import ViewSession

DEFAULT_HOST = "127.0.0.1"
MAX_BODY = 1 << 16


class ListenError(BalloonError):
    """A ``--listen`` address that cannot or may not be used."""


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and loopback IP addresses (127.0.0.0/8, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def parse_listen(text: str | None, *, allow_remote: bool = False) -> tuple[str, int]:
    """``HOST:PORT``, ``PORT`` or ``HOST`` -> (host, port); default 127.0.0.1 on a free port.

    Args:
        allow_remote: accept a non-loopback host (only when the user named it explicitly).

    Raises:
        ListenError: a bad port, or a non-loopback host without `allow_remote`.
    """
    host, port_text = DEFAULT_HOST, "0"
    if text:
        text = text.strip()
        if text.isdigit():
            port_text = text
        elif text.startswith("[") and "]" in text:   # [::1]:8000
            host, _, rest = text[1:].partition("]")
            port_text = rest.lstrip(":") or "0"
        elif text.count(":") == 1:
            host, port_text = text.split(":")
            port_text = port_text or "0"
        else:
            host = text
    host = host or DEFAULT_HOST
    if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise ListenError(f"--listen {text!r}: the port must be 0..65535",
                          hint="e.g. --listen 127.0.0.1:8000 (0: a free port)")
    if not is_loopback(host) and not allow_remote:
        raise ListenError(f"refusing to serve on {host}: it is not a loopback address",
                          hint=f"pass --listen {host}:{port_text} to expose the camera on "
                               f"the network")
    return host, int(port_text)


def _page() -> bytes:
    return resources.files("balloon_cli.view").joinpath("page.html").read_bytes()


class _Handler(BaseHTTPRequestHandler):
    server: ViewServer  # type: ignore[assignment]
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args) -> None:  # noqa: A002 - the base's name
        pass  # core code never prints; requests are not worth a log line

    def _send(self, status: int, body: bytes, kind: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, data: dict, status: int = HTTPStatus.OK) -> None:
        self._send(status, json.dumps(data).encode(), "application/json")

    def do_GET(self) -> None:  # noqa: N802 - http.server's name
        url = urlsplit(self.path)
        session = self.server.session
        try:
            if url.path in ("/", "/index.html"):
                self._send(HTTPStatus.OK, _page(), "text/html; charset=utf-8")
            elif url.path == "/frame.jpg":
                query = parse_qs(url.query)
                overlays = render.parse_overlays(query["o"][0] if "o" in query else None)
                jpeg = session.frame_jpeg(overlays)
                if jpeg is None:
                    self._send(HTTPStatus.SERVICE_UNAVAILABLE, b"no frame yet", "text/plain")
                else:
                    self._send(HTTPStatus.OK, jpeg, "image/jpeg")
            elif url.path == "/scatter.png":
                self._send(HTTPStatus.OK, session.scatter_png(), "image/png")
            elif url.path == "/status.json":
                self._json(session.status())
            else:
                self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain")
        except BalloonError as exc:
            self._json({"ok": False, "error": str(exc)}, HTTPStatus.BAD_REQUEST)
        except (BrokenPipeError, ConnectionResetError):
            pass

    def do_POST(self) -> None:  # noqa: N802
        url = urlsplit(self.path)
        session = self.server.session
        try:
            length = int(self.headers.get("Content-Length") or 0)
            if length > MAX_BODY:
                raise ListenError("request too large")
            data = json.loads(self.rfile.read(length) or b"{}") if length else {}
            if not isinstance(data, dict):
                raise ListenError("the request body must be a JSON object")
            if url.path == "/sample":
                try:
                    rect = Rect(*(float(data[k]) for k in ("x", "y", "w", "h")))
                except (KeyError, TypeError, ValueError):
                    raise ListenError("a sample needs numbers x, y, w, h") from None
                result = session.sample(rect, str(data.get("mode", "target")))
                self._json({"ok": True, **result.to_dict(), "message": session.message})
            elif url.path == "/fit":
                report = session.fit()
                self._json({"ok": True, "profile": str(report.profile_path),
                            "samples": report.samples.n, "message": session.message})
            else:
                self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain")
        except BalloonError as exc:
            session.report_error(exc)
            self._json({"ok": False, "error": str(exc)}, HTTPStatus.BAD_REQUEST)
        except json.JSONDecodeError:
            self._json({"ok": False, "error": "the request body is not JSON"},
                       HTTPStatus.BAD_REQUEST)
        except (BrokenPipeError, ConnectionResetError):
            pass


class ViewServer(ThreadingHTTPServer):
    """The page's HTTP server for one :class:`ViewSession`, serving from a daemon thread.

    Example:
        >>> server = ViewServer(session, ("127.0.0.1", 0)).start()      # doctest: +SKIP
        >>> server.url                                                  # doctest: +SKIP
        'http://127.0.0.1:41234/'
    """

    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, session: ViewSession, address: tuple[str, int]) -> None:
        self.session = session
        host = address[0].strip("[]")
        if ":" in host:
            import socket

            self.address_family = socket.AF_INET6
        try:
            super().__init__((host, address[1]), _Handler)
        except OSError as exc:
            raise ListenError(f"cannot serve on {host}:{address[1]}: {exc.strerror or exc}",
                              hint="pick another port with --listen HOST:PORT") from None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        if host in ("0.0.0.0", "::"):
            host = "127.0.0.1"
        return f"http://[{host}]:{port}/" if ":" in str(host) else f"http://{host}:{port}/"

    def start(self) -> ViewServer:
        self._thread = threading.Thread(target=self.serve_forever, name="balloon-view-http",
                                        daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self.shutdown()
        self.server_close()
