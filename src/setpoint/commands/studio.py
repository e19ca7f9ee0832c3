"""``setpoint studio MODEL``: the interactive loop-shaping designer in the browser
(docs/howto/studio.md).  The first line on standard output is the URL, token included."""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # small matrices: see commands/design


def add_arguments(p) -> None:
    p.add_argument("--port", type=int, default=0,
                   help="the port to listen on (default 0: a free one)")
    p.add_argument("--host", default="127.0.0.1",
                   help="the address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")


def run(args) -> int:
    import sys
    from ..errors import ModelError
    from ..studio.server import Studio, make_server, url
    from ._simcli import compile_ahead

    if not 0 <= args.port <= 65535:
        raise ModelError(f"--port {args.port}: a port is 0 to 65535", hint="--port 0 takes a free one")
    compile_ahead()
    studio = Studio(args.model)
    try:
        server = make_server(studio, args.host, args.port)
    except OSError as exc:
        raise ModelError(f"cannot listen on {args.host}:{args.port}: {exc.strerror}",
                         hint="give another --port, or --port 0 for a free one") from None
    address = url(server, studio)
    print(address, flush=True)
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"setpoint studio: warning: listening on {args.host}: other machines can reach "
              "it (the token still guards it)", file=sys.stderr)
    print("setpoint studio: Ctrl-C stops it", file=sys.stderr, flush=True)
    if not args.no_browser:
        import webbrowser
        webbrowser.open(address)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        print("setpoint studio: stopped", file=sys.stderr)
    finally:
        server.server_close()
    return 0
