"""The studio's local web server: Python's http.server, no dependency.

It serves the page and its scripts from the package (no CDN: it works offline)
and answers the page's JSON requests with the engine's numbers.  Safety, as
Jupyter does it: it listens on 127.0.0.1 unless told otherwise, and every
request must carry the random token of the URL it printed (the page's own
requests send it in a header, which a page of another origin cannot add
without a CORS preflight this server never grants); a request without it is
refused with 403.  Each message is checked by studio.protocol; a bad one gets a
400 with the reason, never a crash and never a write.  The only file it writes
is the model file it was started on, on "save".
"""

from __future__ import annotations

import io
import json
import re
import secrets
import sys
import threading
import traceback
import zipfile
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from ..errors import SetpointError
from . import modelsave, protocol
from .engine import Loop

TOKEN_HEADER = "X-Setpoint-Token"
_HOST = re.compile(r"(?:\[([0-9A-Fa-f:.]+)\]|([A-Za-z0-9.-]+))(?::[0-9]{1,5})?")
_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
          ".css": "text/css; charset=utf-8", ".txt": "text/plain; charset=utf-8"}
_CSP = ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
        "img-src 'self' data: blob:; frame-ancestors 'self' http://127.0.0.1:* "
        "http://localhost:*")


def _static_files() -> dict[str, bytes]:
    """name → content of every file the page may load (a fixed list: no path is
    looked up from a request)."""
    root = resources.files("setpoint.studio") / "static"
    return {p.name: p.read_bytes() for p in root.iterdir()
            if p.is_file() and Path(p.name).suffix in _TYPES}


class Studio:
    """The state behind one server: the loop of one model file and its file's text."""

    def __init__(self, model_path: str):
        self.path = Path(model_path)
        self.loop = Loop.open(str(self.path))          # a missing or bad file: a ModelError
        self.digest = modelsave.digest(self.path.read_text(encoding="utf-8"))
        self.token = secrets.token_urlsafe(32)
        self.lock = threading.Lock()          # the engine runs one request at a time
        self.static = _static_files()

    # ------------------------------------------------------------ the answers
    def state(self) -> dict:
        lp = self.loop
        d = lp.start_design
        G = d.Gi if lp.kind == "inner-outer" else d.G
        inner = lp.inner()
        return {"model": d.model_name, "file": self.path.name, "structure": d.structure,
                "kind": lp.kind, "input": lp.input, "output": lp.output,
                "time_unit": d.time_unit, "amplitude": lp.amplitude,
                "tracking": lp.tracking, "disturbance": lp.disturbance,
                "requirements": lp.requirements(),
                "controller": protocol.controller_json(lp.start),
                "inner": None if inner is None else modelsave.transfer_text(inner),
                "plant": {"zeros": [[z.real, z.imag] for z in G.zeros],
                          "poles": [[p.real, p.imag] for p in G.poles]},
                "saves_to_model": lp.kind != "series"}

    def views(self, body: bytes) -> dict:
        shaped, _ = protocol.request(body, amplitude=False)
        return self.loop.views(shaped)

    def steps(self, body: bytes) -> dict:
        shaped, a = protocol.request(body)
        return self.loop.steps(shaped, a)

    def largest_step(self, body: bytes) -> dict:
        shaped, a = protocol.request(body)
        return self.loop.largest_step(shaped, a)

    def design_document(self, body: bytes) -> dict:
        shaped, _ = protocol.request(body, amplitude=False)
        return self.loop.design(shaped).to_json()

    def save(self, body: bytes) -> dict:
        shaped, _ = protocol.request(body, amplitude=False)
        lp = self.loop
        if lp.kind == "series":
            raise modelsave.SaveError(
                f"a {lp.start_design.structure} controller has no [controller] "
                "transfer_function in the model format", hint="download the design document "
                "instead (it is what `setpoint design --controller FILE` reads)")
        values: dict[str, str | None] = {
            "transfer_function": modelsave.transfer_text(shaped.tf())}
        if lp.kind == "inner-outer" and lp.model.sections.controller is None:
            values["inner_transfer_function"] = modelsave.polynomial_text(lp.inner())
        elif lp.kind == "unity":
            values["inner_transfer_function"] = None
        text = modelsave.save(self.path, self.digest, values)
        self.digest = modelsave.digest(text)
        return {"saved": str(self.path), **{k: v for k, v in values.items() if v}}

    def report(self, body: bytes) -> bytes:
        """The report of the current controller, as a zip of its directory."""
        import tempfile
        from ..workflow import write_report
        shaped, _ = protocol.request(body, amplitude=False)
        d = self.loop.report_design(shaped)
        with tempfile.TemporaryDirectory(prefix="setpoint-studio-") as tmp:
            out = Path(tmp) / "report"
            files = write_report(d, out)
            buf = io.BytesIO()
            with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
                for f in files:
                    z.write(f, Path("report") / Path(f).relative_to(out))
        return buf.getvalue()

    def page(self) -> bytes:
        html = self.static["index.html"].decode("utf-8")
        return html.replace("{{TOKEN}}", self.token).encode("utf-8")


_POSTS = {"/api/views": Studio.views, "/api/steps": Studio.steps,
          "/api/largest-step": Studio.largest_step, "/api/design": Studio.design_document,
          "/api/save": Studio.save}


class Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"          # keep-alive: a drag sends many requests
    server_version = "setpoint-studio"
    sys_version = ""
    studio: Studio                         # set on the subclass made by make_server
    timeout = 120      # s: an idle or stalled connection frees its thread (keep-alive reconnects)

    def log_message(self, format, *args):  # the request line carries the token: never logged
        pass

    def _refused(self, *, header_only: bool) -> bool:
        """Answer 403 (and True) to a request for another host or without the token."""
        if not self._host_allowed():
            self._json(HTTPStatus.FORBIDDEN, {"error": "this server answers requests for "
                                              "127.0.0.1 or localhost only"})
            return True
        if not self._authorized(header_only=header_only):
            self._json(HTTPStatus.FORBIDDEN, {"error": "a valid token is required"})
            return True
        return False

    def _authorized(self, *, header_only: bool) -> bool:
        given = self.headers.get(TOKEN_HEADER)
        if given is None and not header_only:
            given = (parse_qs(urlsplit(self.path).query).get("token") or [None])[0]
        return given is not None and secrets.compare_digest(given.encode(),
                                                            self.studio.token.encode())

    def _host_allowed(self) -> bool:
        """DNS rebinding (a page of evil.com whose name then resolves to 127.0.0.1 is
        of the same origin as this server): a server on a loopback address answers only
        requests that name a loopback host, as Jupyter does.  Listening elsewhere
        (--host) is asking to be reached by other names."""
        bound = self.server.server_address[0]
        if not _loopback(bound):
            return True
        m = _HOST.fullmatch(self.headers.get("Host") or "")
        if m is None:                      # none, or not host[:port] (user@host, ...)
            return False
        name = (m.group(1) or m.group(2)).lower()
        return name in ("localhost", bound) or _loopback(name)

    def _send(self, status: int, body: bytes, ctype: str, extra: dict | None = None):
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("Referrer-Policy", "no-referrer")     # the page's URL holds the token
        self.send_header("Content-Security-Policy", _CSP)
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, doc) -> None:
        self._send(status, encode(doc), "application/json")

    def do_GET(self):
        if self._refused(header_only=False):
            return
        path = urlsplit(self.path).path
        if path == "/":
            return self._send(200, self.studio.page(), _TYPES[".html"])
        if path == "/api/state":
            return self._guarded(lambda: self._json(200, self.studio.state()))
        name = path.removeprefix("/static/")
        if path.startswith("/static/") and name in self.studio.static:
            return self._send(200, self.studio.static[name], _TYPES[Path(name).suffix])
        self._json(HTTPStatus.NOT_FOUND, {"error": "no such page"})

    do_HEAD = do_GET

    def do_POST(self):
        body = self._body()
        if body is None:
            return
        if self._refused(header_only=True):
            return
        path = urlsplit(self.path).path
        if path == "/api/report":
            return self._guarded(lambda: self._send(
                200, self.studio.report(body), "application/zip",
                {"Content-Disposition": 'attachment; filename="report.zip"'}))
        answer = _POSTS.get(path)
        if answer is None:
            return self._json(HTTPStatus.NOT_FOUND, {"error": "no such request"})
        self._guarded(lambda: self._json(200, answer(self.studio, body)))

    def _body(self) -> bytes | None:
        try:
            n = int(self.headers.get("Content-Length") or 0)
        except ValueError:
            n = -1
        if not 0 <= n <= protocol.MAX_BYTES:
            self.close_connection = True
            self._json(HTTPStatus.REQUEST_ENTITY_TOO_LARGE if n > 0 else HTTPStatus.BAD_REQUEST,
                       {"error": f"a message has 0 to {protocol.MAX_BYTES} bytes"})
            return None
        return self.rfile.read(n)

    def _guarded(self, act) -> None:
        """Run ``act`` under the studio's lock: a setpoint error is the caller's (400,
        its text); anything else is ours (500, logged), and the server goes on."""
        try:
            with self.studio.lock:
                act()
        except SetpointError as exc:
            self._json(HTTPStatus.BAD_REQUEST, {"error": str(exc)})
        except Exception as exc:           # a bug must not take the server down
            traceback.print_exc(file=sys.stderr)
            self._json(HTTPStatus.INTERNAL_SERVER_ERROR,
                       {"error": f"internal error ({type(exc).__name__}); see the terminal"})


def _loopback(host: str) -> bool:
    import ipaddress
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:                     # a name, not an address
        return False


def _array(obj):
    """A NumPy array as {"f64": base64 of its little-endian doubles}: a step of 8,000
    samples is 85 kB and no float printing (the page turns it back into numbers)."""
    import base64
    import numpy as np
    if isinstance(obj, np.ndarray):
        return {"f64": base64.b64encode(np.ascontiguousarray(obj, "<f8").tobytes()).decode()}
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"{type(obj).__name__} is not JSON")


def encode(doc) -> bytes:
    """JSON with the arrays in binary; a NaN or infinity outside an array is a bug (500)."""
    return json.dumps(doc, allow_nan=False, default=_array).encode()


def make_server(studio: Studio, host: str = "127.0.0.1", port: int = 0) -> ThreadingHTTPServer:
    handler = type("StudioHandler", (Handler,), {"studio": studio})
    server = ThreadingHTTPServer((host, port), handler)
    server.daemon_threads = True
    return server


def url(server: ThreadingHTTPServer, studio: Studio) -> str:
    host, port = server.server_address[:2]
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/?token={studio.token}"
