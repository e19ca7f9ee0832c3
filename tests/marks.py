"""The marks that say which outside program a test runs, read from the test's code.

conftest.py adds them at collection (``pytest_collection_modifyitems``), so a test
written tomorrow is selected by ``-m cli`` or left out by ``-m "not octave"`` without
anyone remembering a decorator.  The rule, over the test function, the fixtures it
uses and every module-level function of the test package either of them calls
(transitively, through global names only):

* ``cli`` — it calls conftest's ``run_cli`` or ``on_terminal``, uses the ``cli``
  fixture, or writes the command line out (the constants ``"-m"`` and ``"setpoint"``
  in one function, as in ``[sys.executable, "-m", "setpoint", ...]``);
* ``octave``, ``latex``, ``browser`` — it names the program: the string constant
  ``"octave"``, ``"pdflatex"`` or ``"chromium"`` (``need("octave")``,
  ``shutil.which("pdflatex")``).

conftest.py marks every test with one of these marks ``slow`` as well: starting a
program costs a second or more, and the fast loop (-m "not slow") stays in-process.

The rule errs on the side of marking: a test that merely holds the string "octave"
is marked octave too (it is then selected by -m octave, which costs nothing).  A test
may carry any of these marks by hand; the hook only adds.
tests/test_marks.py checks the rule on functions written for it and on the suite.
"""

from __future__ import annotations

import dis
import functools
import inspect
import types
from typing import Callable, Iterator

CLI_HELPERS = frozenset({"run_cli", "on_terminal"})
CLI_FIXTURE = "cli"
PROGRAMS = {"octave": "octave", "pdflatex": "latex", "chromium": "browser"}
# the marks of a test that starts another program (conftest.py makes those slow too)
PROGRAM_MARKS = frozenset({"cli", *PROGRAMS.values()})


def _codes(code: types.CodeType) -> Iterator[types.CodeType]:
    """A function's code and every code nested in it (lambdas, comprehensions, inner
    functions)."""
    yield code
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            yield from _codes(c)


def _constants(values) -> Iterator[object]:
    for c in values:
        if isinstance(c, (tuple, frozenset)):     # folded list/tuple/set literals
            yield from _constants(c)
        elif not isinstance(c, types.CodeType):
            yield c


@functools.cache
def _globals_read(code: types.CodeType) -> frozenset[str]:
    # cached: collection reads the same helpers for every parametrized case
    return frozenset(i.argval for i in dis.get_instructions(code)
                     if i.opname in ("LOAD_GLOBAL", "LOAD_NAME"))


def _own(obj: object) -> bool:
    """A function of the test package (the rule never walks into setpoint or a library,
    nor into this module, whose constants are the rule's)."""
    module = getattr(obj, "__module__", None) or ""
    return isinstance(obj, types.FunctionType) and module.split(".")[0] == "tests" and module != __name__


def marks_of(func: Callable) -> set[str]:
    """The marks ``func`` earns by the rule above, following the global functions of
    the test package it calls."""
    func = inspect.unwrap(func)
    code = getattr(func, "__code__", None)
    if code is None:
        return set()
    if code not in _MARKS:
        _MARKS[code] = frozenset(_marks(func, set()))
    return set(_MARKS[code])


_MARKS: dict[types.CodeType, frozenset[str]] = {}


def _marks(func: Callable, seen: set) -> set[str]:
    func = inspect.unwrap(func)
    code = getattr(func, "__code__", None)
    if code is None or code in seen:
        return set()
    seen.add(code)
    found: set[str] = set()
    namespace = getattr(func, "__globals__", {})
    for c in _codes(code):
        consts = {k for k in _constants(c.co_consts) if isinstance(k, str)}
        if {"-m", "setpoint"} <= consts:
            found.add("cli")
        found.update(mark for program, mark in PROGRAMS.items() if program in consts)
        names = _globals_read(c)
        if names & CLI_HELPERS:
            found.add("cli")
        for name in names:
            obj = namespace.get(name)
            if _own(obj):
                found |= _marks(obj, seen)
    return found


def marks_of_item(item) -> set[str]:
    """The marks of one collected test: its function and the fixtures it uses."""
    found = marks_of(item.function) if hasattr(item, "function") else set()
    if CLI_FIXTURE in getattr(item, "fixturenames", ()):
        found.add("cli")
    info = getattr(item, "_fixtureinfo", None)
    for defs in (info.name2fixturedefs.values() if info is not None else ()):
        for fixturedef in defs:
            if _own(fixturedef.func):
                found |= marks_of(fixturedef.func)
    return found
