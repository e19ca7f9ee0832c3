"""``setpoint studio MODEL``: the interactive loop-shaping designer in the browser.

The engine (studio.engine) computes every figure with the library functions
``setpoint design`` uses; the server (studio.server, Python's http.server)
serves a page of plain JavaScript and the vendored uPlot (MIT, static/);
studio.protocol checks each message, studio.modelsave writes the controller
back into the model file.

In a notebook::

    from setpoint.studio import start
    s = start("examples/rov.toml")     # a server on a free port, in a thread
    s                                  # shows the studio in an iframe
    s.stop()
"""

from __future__ import annotations

import threading


class Running:
    """A studio served from a background thread (for a notebook or a test)."""

    def __init__(self, studio, server):
        from .server import url
        self.studio, self.server = studio, server
        self.url = url(server, studio)
        self._thread = threading.Thread(target=server.serve_forever, daemon=True,
                                        name="setpoint-studio")
        self._thread.start()

    def stop(self) -> None:
        self.server.shutdown()
        self.server.server_close()

    def _repr_html_(self) -> str:
        from ..render.quote import html_text
        return (f'<iframe src="{html_text(self.url)}" width="100%" height="900" '
                'style="border:0"></iframe>')

    def __repr__(self) -> str:
        return f"<setpoint studio of {self.studio.path.name} at {self.url}>"


def start(model: str, *, host: str = "127.0.0.1", port: int = 0) -> Running:
    """Serve the studio of ``model`` from a thread; ``.url`` has the token, ``.stop()``."""
    from .server import Studio, make_server
    studio = Studio(str(model))
    return Running(studio, make_server(studio, host, port))
