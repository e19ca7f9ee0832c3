"""The ``setpoint`` command: a thin layer over the library API.

Each subcommand lives in ``setpoint.commands.<name>`` with ``add_arguments``
and ``run``; it is imported only when used, so ``setpoint analyze`` never
pays for SciPy, python-control or matplotlib.  Errors map to exit codes the
way click does it: 2 for bad input, 1 for a failed computation, 130 for Ctrl-C.
"""

from __future__ import annotations

import argparse
import atexit
import importlib
import os
import sys
import threading

from . import __version__

COMMANDS = {
    "analyze": "equilibrium, linearization, modes, stability and transfer functions",
    "simulate": "simulate the nonlinear model, open or closed loop",
    "sweep": "parametric study or Monte Carlo over parameter sets",
    "phase": "phase portraits in 2D and 3D",
    "design": "design a controller from the requirements and verify it",
    "report": "write the whole workflow up: HTML, LaTeX, Markdown and a MATLAB script",
    "studio": "shape the controller by hand in the browser, linear and nonlinear views",
    "export": "write the controller as C99 for the target (setpoint_controller.h/.c)",
}


class _Parser(argparse.ArgumentParser):
    """argparse's own messages ("expected one argument") get a hint like ours."""

    def error(self, message: str):
        if "hint:" not in message:
            message += f"\n  hint: see `{self.prog} --help`"
        super().error(message)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = _Parser(
        prog="setpoint",
        description="From the equations of a nonlinear plant to a verified controller.")
    parser.add_argument("--version", action="version", version=f"setpoint {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, help_text in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--debug", action="store_true", help="show the traceback on errors")
        # one spelling of the model argument for every command (it reads the same in
        # each help and in the documentation generated from this parser)
        p.add_argument("model", metavar="MODEL", help="the model file (TOML)")
        if only is None or only == name:
            importlib.import_module(f"setpoint.commands.{name}").add_arguments(p)
        else:
            p.add_argument("rest", nargs=argparse.REMAINDER)
    return parser


class _TerminalText:
    """sys.stdout or sys.stderr while a command runs: whatever is written loses
    the control characters model text may carry (ANSI escapes, CR, NUL, bidi
    overrides: render.quote.terminal_text), wherever the message was made.
    ``unfiltered`` is the stream itself, for setpoint's own progress lines."""

    def __init__(self, stream):
        self.unfiltered = stream

    def write(self, text: str) -> int:
        from .render.quote import terminal_text
        return self.unfiltered.write(terminal_text(text))

    def __getattr__(self, name):
        return getattr(self.unfiltered, name)


def main(argv: list[str] | None = None) -> int:
    """Run one command: its exit status, and one line on stderr for an error or Ctrl-C."""
    argv = list(sys.argv[1:] if argv is None else argv)
    streams = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _TerminalText(sys.stdout), _TerminalText(sys.stderr)
    try:
        return _main(argv)
    except KeyboardInterrupt:        # while the parser or a command module was imported
        _interrupted(next((a for a in argv if a in COMMANDS), None))
        return 130
    finally:
        sys.stdout, sys.stderr = streams


def _interrupted(command: str | None) -> None:
    print(f"setpoint{' ' + command if command else ''}: interrupted", file=sys.stderr)


def _main(argv: list[str]) -> int:
    # setpoint's matrices have tens of rows at most: OpenBLAS worker threads cannot
    # speed those up, and their spinning cost the analysis ~0.15 s of CPU (measured
    # with benchmarks/bench_analyze.py).  Set before NumPy loads; a user's own
    # setting wins.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command if command in COMMANDS else None)
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return 2
    debug = getattr(args, "debug", False)
    from .errors import SetpointError

    try:
        module = importlib.import_module(f"setpoint.commands.{args.command}")
        return int(module.run(args) or 0)
    except SetpointError as exc:
        if debug:
            raise
        print(f"setpoint {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        _interrupted(args.command)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())


def entry() -> None:
    """The console script (and ``python -m setpoint``): main(), then a quick exit
    when setpoint is the program itself."""
    code = main()
    if _driven_by_another_program():
        sys.exit(code)
    try:
        _leave(code)
    except KeyboardInterrupt:        # a second Ctrl-C while the threads finish
        os._exit(130)


def _driven_by_another_program() -> bool:
    """Whether a tool runs setpoint and acts after it returns (a profiler, coverage,
    a debugger: `python -m cProfile -m setpoint ...`), so the process must end the
    ordinary way for it to write its results."""
    if sys.gettrace() is not None or sys.getprofile() is not None:
        return True
    own = {os.path.abspath(os.path.join(os.path.dirname(__file__), "__main__.py"))}
    if sys.argv and sys.argv[0]:
        own.add(os.path.abspath(sys.argv[0]))        # the console script
    frame = sys._getframe(2)                         # entry's caller, and up
    while frame is not None:
        name = frame.f_code.co_filename
        if "runpy" not in name and os.path.abspath(name) not in own:
            return True
        frame = frame.f_back
    return False


def _leave(code: int) -> None:
    # Once SymPy is imported, the interpreter's own teardown (freeing every module
    # and object one by one) takes 0.1-0.13 s: measured, `python -c "import sympy"`
    # ran 0.53-0.61 s against 0.40-0.50 s ending in os._exit.  Everything a command
    # writes is complete by now (files are written atomically and closed), so do
    # what a normal exit does that matters (wait for threads, run the exit handlers,
    # flush the streams) and skip freeing memory the OS takes back anyway.
    run_handlers = getattr(atexit, "_run_exitfuncs", None)
    if run_handlers is None:            # not CPython: exit the ordinary way
        sys.exit(code)
    for th in threading.enumerate():
        if th is not threading.main_thread() and not th.daemon:
            th.join()
    run_handlers()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):   # a closed pipe (| head), no stream
            pass
    os._exit(code)
