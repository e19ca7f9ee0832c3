"""Bad input through the real entry point: every error is one clean message that
names the file and line (a model file) or the option (the command line), with a
hint for the fix, and exits 2 (click's convention: 2 for bad input).

All cases run at once, two at a time, in a module fixture: each is a separate
``python -m setpoint`` process, and most of the time is the interpreter and
SymPy starting.
"""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import pytest

from .conftest import run_cli

BASE = """name = "spring"
[parameters]
k = 2
c = 0.5
[model]
inputs = ["u"]
equations = [
  "x'' = -k*x - c*x' + u",
]
outputs = ["y = x"]

[operating_point]
fixed = { x = 1 }
solve = ["u"]

[requirements]
settling_time = 5
overshoot = 0.1

[controller]
transfer_function = "2*(1 + s)/s"

[simulation]
t_final = 10

[study]
vary = { k = [1, 2, 3] }

[phase]
planes = [["x", "x'"]]
"""

JSON_FILES = {
    "notctl.json": '{"schema": "setpoint.analysis/1", "model": "spring"}',
    "list.json": "[1, 2, 3]",
    "broken.json": '{"controller": ',
    "nan.json": json.dumps({"A": [[float("nan")]], "B": [[1, 1]], "C": [[1]], "D": [[0, 0]],
                            "inputs": ["r", "y"], "outputs": ["u"]}),
    "other.json": json.dumps({"A": [[-1]], "B": [[1, -1]], "C": [[1]], "D": [[0, 0]],
                              "inputs": ["r", "q"], "outputs": ["w"]}),
}


@dataclass(frozen=True)
class Case:
    id: str
    command: str
    edit: tuple[str, str] | None = None     # (old, new) in BASE: a broken model file
    args: tuple[str, ...] = ()
    needles: tuple[str, ...] = ()           # must appear in the message
    option: str | None = None               # the command-line option it must name
    file: str | None = None                 # a file other than the model it must name


def model(cid, command, old, new, *needles, args=()):
    return Case("file-" + cid, command, (old, new), tuple(args), needles)


def option(cid, command, option_name, *args, needles=(), file=None):
    return Case("cli-" + cid, command, None, tuple(args), tuple(needles), option=option_name,
                file=file)


PLANE = 'planes = [["x", "x\'"]]'
CASES = [
    # ---- model files: file:line, the symbol and a hint
    model("settling-time-string", "analyze", "settling_time = 5", 'settling_time = "fast"',
          "settling_time must be a number", "without quotes"),
    model("t-final-quoted-number", "simulate", "t_final = 10", 't_final = "10"',
          "t_final must be a number", "remove the quotes"),
    model("t-final-negative", "simulate", "t_final = 10", "t_final = -1",
          "t_final must be positive", "t_final = 20"),
    model("points-one", "simulate", "t_final = 10", "t_final = 10\npoints = 1",
          "points must be at least 2", "points = 1001"),
    model("points-fractional", "simulate", "t_final = 10", "t_final = 10\npoints = 2.5",
          "whole number"),
    model("rtol-above-one", "simulate", "t_final = 10", "t_final = 10\nrtol = 2",
          "rtol", "rtol = 1e-6"),
    model("plane-unknown-state", "phase", PLANE, 'planes = [["x", "v"]]',
          "'v' in a phase plane is not a state", "states: x, x'"),
    model("plane-second-derivative", "phase", PLANE, 'planes = [["x", "x\'\'"]]',
          "is not a state", "did you mean \"x'\"?"),
    model("plane-one-name", "phase", PLANE, 'planes = [["x"]]', "has 1 name", "states: x, x'"),
    model("plane-four-names", "phase", PLANE, 'planes = [["x", "x\'", "x", "x\'"]]',
          "has 4 names", 'planes = [["x", "x\'"]]'),
    # a key of another section says where it goes; a near miss still gets did-you-mean
    model("key-in-the-wrong-section", "analyze", 'solve = ["u"]',
          'solve = ["u"]\nsettling_time = 5', "unknown key 'settling_time' in [operating_point]",
          "'settling_time' belongs in [requirements]"),
    model("lagrangian-key-in-model", "analyze", 'inputs = ["u"]',
          'inputs = ["u"]\ncoordinates = ["x"]', "unknown key 'coordinates' in [model]",
          "belongs in [model.lagrangian]"),
    model("near-miss-of-a-model-key", "analyze", 'inputs = ["u"]', 'input = ["u"]',
          "did you mean 'inputs'?"),
    model("vary-not-a-list", "sweep", "vary = { k = [1, 2, 3] }", "vary = { k = 3 }",
          "must be a list of numbers", "vary = { k = [3] }"),
    model("vary-empty-list", "sweep", "vary = { k = [1, 2, 3] }", "vary = { k = [] }",
          "empty list", "at least one value"),
    model("vary-unknown-name", "sweep", "vary = { k = [1, 2, 3] }", "vary = { kk = [1] }",
          "cannot vary 'kk'", "did you mean 'k'?"),
    model("study-mode", "sweep", "vary = { k = [1, 2, 3] }",
          'vary = { k = [1] }\nmode = "all"', "study mode", '"grid"'),
    model("controller-in-z", "analyze", '"2*(1 + s)/s"', '"2*(1 + z)/z"',
          "z in a controller without a sample time", "[controller] sample_time"),
    model("controller-in-t", "analyze", '"2*(1 + s)/s"', '"2*(1 + t)/s"',
          "time 't' cannot appear in the controller", "Laplace variable s"),
    model("controller-improper", "design", '"2*(1 + s)/s"', '"s^2 + 1"',
          "improper", "divide by (1 + s/100)"),
    model("controller-divides-by-zero-at-nominal", "simulate", '"2*(1 + s)/s"',
          '"1/(s*(k - 2))"', "divides by zero", "parameters", args=("--closed-loop",)),
    model("controller-complex", "simulate", '"2*(1 + s)/s"', '"sqrt(-1)*(1 + s)/s"',
          "complex", "square root", args=("--closed-loop",)),
    model("guess-complex", "analyze", 'solve = ["u"]', 'solve = ["u"]\nguess = { u = "sqrt(-1)" }',
          "guess for u is complex", "square root"),
    model("fixed-uses-time", "analyze", "fixed = { x = 1 }", 'fixed = { x = "t" }',
          "time 't' cannot appear in fixed value of x", "[simulation]"),
    model("initial-not-a-state", "simulate", "t_final = 10",
          't_final = 10\ninitial = { "x\'\'" = 1 }', "which is not a state", "states: x, x'"),
    model("input-unknown", "simulate", "t_final = 10", "t_final = 10\ninput = { v = 1 }",
          "'v' is not an input", "inputs: u"),
    # the key's own line, not the first line containing its text ("k" in "k_z")
    model("parameter-after-longer-name", "analyze", "k = 2", "k_z = 35\nk = true",
          "parameter 'k' must be a number", 'k = "pi/6"'),
    # ---- the command line: the option, a hint, exit 2
    option("perturb-not-a-number", "sweep", "--perturb", "--samples", "3", "--perturb", "k=abc",
           needles=("'abc' is not a number",)),
    option("perturb-negative", "sweep", "--perturb", "--samples", "3", "--perturb", "k=-2",
           needles=("at least 0",)),
    option("samples-zero", "sweep", "--samples", "--samples", "0", "--perturb", "k=0.1",
           needles=("at least 1",)),
    option("samples-without-perturb", "sweep", "--perturb", "--samples", "3",
           needles=("Monte Carlo needs both",)),
    option("vary-empty", "sweep", "--vary", "--vary", "k=", needles=("no value",)),
    option("vary-only-commas", "sweep", "--vary", "--vary", "k=,,", needles=("no values",)),
    option("vary-unknown-name", "sweep", "--vary", "--vary", "kk=1,2",
           needles=("not a parameter", "names you can vary")),
    option("vary-complex", "sweep", "--vary", "--vary", "k=log(-1)",
           needles=("not a finite real number",)),
    option("points-one", "simulate", "--points", "--points", "1", needles=("at least 2",)),
    option("points-zero-phase", "phase", "--points", "--points", "0", needles=("at least 2",)),
    option("t-final-zero", "simulate", "--t-final", "--t-final", "0", needles=("after 0",)),
    option("t-final-negative-sweep", "sweep", "--t-final", "--t-final", "-1",
           needles=("after 0",)),
    option("t-final-zero-closed-loop", "simulate", "--t-final", "--closed-loop", "--t-final",
           "0", needles=("after 0",)),
    option("rtol-zero", "simulate", "--rtol", "--rtol", "0", needles=("between 0 and 1",)),
    option("reference-not-finite", "simulate", "--reference", "--closed-loop", "--reference",
           "nan", needles=("finite number",)),
    option("linear-without-closed-loop", "simulate", "--linear", "--linear",
           needles=("closed loop only", "--closed-loop")),
    option("seed-not-a-number", "sweep", "--seed", "--seed", "x", needles=("whole number",)),
    option("threads-zero", "sweep", "--threads", "--threads", "0", needles=("at least 1",)),
    option("max-bandwidth-negative", "design", "--max-bandwidth", "--max-bandwidth", "-1",
           needles=("above 0",)),
    option("controller-missing", "simulate", None, "--closed-loop", "--controller",
           "missing.json", needles=("not found",), file="missing.json"),
    option("controller-not-a-controller", "design", None, "--controller", "notctl.json",
           needles=("not a controller document",), file="notctl.json"),
    option("controller-json-list", "design", None, "--controller", "list.json",
           needles=("the JSON is a list",), file="list.json"),
    option("controller-broken-json", "sweep", None, "--closed-loop", "--controller",
           "broken.json", needles=("not JSON",), file="broken.json:1:"),
    option("controller-nan", "simulate", None, "--closed-loop", "--controller", "nan.json",
           needles=("non-finite",), file="nan.json"),
    option("controller-other-model", "design", None, "--controller", "other.json",
           needles=("drives 'w'", "inputs: u"), file="other.json"),
    option("initial-uses-time", "simulate", "--initial", "--initial", "x=t",
           needles=("time 't' cannot appear",)),
    option("plane-unknown-state", "phase", "--plane", "--plane", "x,q",
           needles=("'q' is not a state", "states: x, x'")),
    option("start-without-value", "phase", "--start", "--start", "x",
           needles=("not NAME=VALUE",)),
    option("fix-unknown-name", "analyze", "--fix", "--fix", "q=1",
           needles=("not a coordinate, input, unknown or parameter",)),
    option("plots-into-a-file", "design", "--plots", "--plots", "notctl.json",
           needles=("needs a directory",)),
]


def _run(case: Case, root):
    text = BASE
    if case.edit is not None:
        old, new = case.edit
        assert old in BASE, old
        text = BASE.replace(old, new, 1)
    d = root / case.id
    d.mkdir()
    for name, content in JSON_FILES.items():
        (d / name).write_text(content)
    path = d / "model.toml"
    path.write_text(text)
    res = run_cli(case.command, path, *case.args, cwd=d, timeout=120)
    return text, path, res


@pytest.fixture(scope="module")
def results(request, tmp_path_factory):
    # only the cases selected (-k), all of them in parallel, before the first check
    wanted = {item.callspec.params["case"].id for item in request.session.items
              if isinstance(getattr(getattr(item, "callspec", None), "params", {}).get("case"),
                            Case)}
    cases = [c for c in CASES if c.id in wanted]
    root = tmp_path_factory.mktemp("hints")
    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip((c.id for c in cases), pool.map(lambda c: _run(c, root), cases)))


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_error_names_place_and_fix(case, results):
    text, path, res = results[case.id]
    err = res.stderr
    assert "Traceback" not in err, err
    assert res.returncode == 2, (res.returncode, res.stdout[-500:], err)
    assert f"setpoint {case.command}: error:" in err, err
    assert "\n  hint: " in err, f"no hint: {err!r}"
    message = err[err.index(f"setpoint {case.command}: error:"):]
    for needle in case.needles:
        assert needle in message, f"{needle!r} not in {message!r}"
    if case.edit is not None:
        mark = case.edit[1].splitlines()[-1]        # the wrong line: the edit's last
        lines = text.splitlines()
        exact = [i for i, t in enumerate(lines) if t == mark]
        line = 1 + (exact or [i for i, t in enumerate(lines) if mark in t])[0]
        assert f"{path}:{line}:" in message, f"{path}:{line} not in {message!r}"
    if case.option:
        assert case.option in message, f"{case.option} not in {message!r}"
    if case.file:
        assert case.file in message, f"{case.file} not in {message!r}"


def test_cases_are_many_and_distinct():
    assert len({c.id for c in CASES}) == len(CASES) >= 25
