"""A mutation fuzzer over the example and test model files (issue 10: "never a
traceback, never a hang").

Each case mutates a real model file a few times (numbers to extremes, names and
operators swapped, functions wrapped around terms, lines deleted or doubled, keys
renamed, sections dropped, non-ASCII characters) and drives the library in
process: load, analyze, and on a fraction a short simulation.  The law: every
outcome is a result or a SetpointError, within a time bound.  Anything else
fails the test and prints the mutated file, so it can be kept as a regression
case.  The seeded random mutator is deterministic: the same cases every run
(CI or not), so a failure reproduces from its case number.
"""

from __future__ import annotations

import os
import random
import re
import signal
import traceback
import warnings
from pathlib import Path

import pytest

from setpoint.analysis import analyze
from setpoint.errors import SetpointError
from setpoint.modelfile import model_from_text

from .conftest import EXAMPLES, ROOT

CORPUS = sorted(EXAMPLES.glob("*.toml")) + sorted((ROOT / "tests" / "plants").rglob("*.toml"))
# Files whose analysis takes a fraction of a second: the normal run's corpus.
QUICK = [p for p in CORPUS if p.stem in {
    "cartpole", "maglev", "rov", "cancel", "critical", "duffing", "msd", "oscillator",
    "pendulum_hanging", "van_der_pol", "rov_like", "sqrt_negative", "step_inputs",
    "blowup", "dc_motor_speed", "two_mass", "ball_beam", "feedthrough",
    "hidden_mode", "pendulum_motor", "disturbed", "antenna_azimuth"}]

NUMBERS = ["0", "-0", "0.0", "-1", "1e308", "-1e308", "1.8e308", "1e-320", "-1e-320",
           "1e-400", "1e19", "2e19", "18446744073709551616", "9" * 320, "9" * 4301,
           "inf", "-inf", "nan", "1e300", "0.5", "3"]
NAMES = ["x", "u", "t", "pi", "s", "sin", "step", "lambda", "k", "theta", "F", "y", "_x",
         "x1", "a" * 70]
OPERATORS = ["+", "-", "*", "/", "^", "**", "%", "//", "==", "<", "&", "@", ","]
FUNCTIONS = ["sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp",
             "log", "sqrt", "abs", "sign"]
UNICODE = ["ｋ", "𝐱", "é", "π", "\u200b", "\u02b9", "\u00a0", "θ", "ﬁ", "\x00", "\x1b[31m",
           "\u202e", "\ufeff", "\n", "'", '"', "\\"]
TOKEN = re.compile(r"\d+(?:\.\d*)?(?:[eE][+-]?\d+)?|[A-Za-z_][A-Za-z0-9_]*|\*\*|[-+*/^]")


def _tokens(text: str, kind: str) -> list[re.Match]:
    out = []
    for m in TOKEN.finditer(text):
        tok = m.group()
        if kind == "number" and tok[0].isdigit():
            out.append(m)
        elif kind == "name" and (tok[0].isalpha() or tok[0] == "_"):
            out.append(m)
        elif kind == "operator" and tok in ("+", "-", "*", "/", "^", "**"):
            out.append(m)
    return out


def _replace(text: str, m: re.Match, new: str) -> str:
    return text[: m.start()] + new + text[m.end():]


def _wrap(rng: random.Random, term: str) -> str:
    fn = rng.choice(FUNCTIONS + ["atan2", "max", "min", "exp(exp", "deep", "pow"])
    if fn == "atan2":
        return f"atan2({term}, 0)"
    if fn in ("max", "min"):
        return f"{fn}({term}, 0)"
    if fn == "exp(exp":
        return f"exp(exp({term} + 20))"
    if fn == "deep":
        return "(" * 40 + term + ")" * 40
    if fn == "pow":
        return f"({term} + 1)^{rng.choice([3, 7, 64, -64, 0.5, 65])}"
    return f"{fn}({term})"


def mutate(text: str, rng: random.Random) -> str:
    """One mutation of a model file's text."""
    lines = text.splitlines(keepends=True)
    op = rng.randrange(11)
    if op <= 2:
        kind = ("number", "name", "operator")[op]
        toks = _tokens(text, kind)
        if toks:
            m = rng.choice(toks)
            if kind == "number":
                new = rng.choice(NUMBERS)
            elif kind == "name":
                pool = [t.group() for t in _tokens(text, "name")]
                new = rng.choice(pool + NAMES)
            else:
                new = rng.choice(OPERATORS)
            return _replace(text, m, new)
    if op == 3:
        toks = _tokens(text, "name") + _tokens(text, "number")
        if toks:
            m = rng.choice(toks)
            return _replace(text, m, _wrap(rng, m.group()))
    if op in (4, 5) and lines:
        i = rng.randrange(len(lines))
        if op == 4:
            del lines[i]
        else:
            lines.insert(i, lines[i])
        return "".join(lines)
    if op == 6:
        keys = [m for m in re.finditer(r"(?m)^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=", text)]
        if keys:
            m = rng.choice(keys)
            other = rng.choice([k.group(1) for k in keys] + ["solve", "fixed", "x_"])
            return text[: m.start(1)] + other + text[m.end(1):]
    if op == 7:
        heads = [i for i, line in enumerate(lines) if line.lstrip().startswith("[")]
        if heads:
            start = rng.choice(heads)
            end = next((i for i in heads if i > start), len(lines))
            return "".join(lines[:start] + lines[end:])
    if op == 8:
        at = rng.randrange(len(text) + 1)
        return text[:at] + rng.choice(UNICODE) + text[at:]
    if op == 9:
        # a prime added or taken away: a derivative where there was none, or gone
        names = _tokens(text, "name")
        primes = [m for m in re.finditer(r"'", text)]
        if primes and rng.random() < 0.5:
            m = rng.choice(primes)
            return text[: m.start()] + text[m.end():]
        if names:
            m = rng.choice(names)
            return text[: m.end()] + "'" + text[m.end():]
    # a number with one of its digits changed: a near miss of a valid model
    toks = _tokens(text, "number")
    if toks:
        m = rng.choice(toks)
        return _replace(text, m, str(rng.choice([-3, -1, 0, 2, 10, 1000])))
    return text


def case(corpus: list[Path], seed: int) -> tuple[Path, str]:
    rng = random.Random(seed)
    path = rng.choice(corpus)
    text = path.read_text()
    for _ in range(rng.choice([1, 1, 2, 3])):
        text = mutate(text, rng)
    return path, text


class CaseTimeout(BaseException):
    """A case used more than its CPU time (BaseException: nothing in the library
    catches it).  CPU time, so a loaded machine does not make a hang of a slow case;
    ITIMER_PROF is a timer of its own, apart from the library's ITIMER_VIRTUAL limits."""


def _expired(signum, frame):
    raise CaseTimeout()


def drive(text: str, seed: int) -> str:
    """load → analyze (→ simulate on every 8th case): the outcome's name."""
    model = model_from_text(text, "fuzz.toml")
    result = analyze(model)
    if seed % 8 == 0:
        from setpoint.sim.api import simulate

        sim = model.sections.simulation
        simulate(model, t_final=min(1.0, sim.t_final or 1.0), initial=dict(sim.initial),
                 inputs=dict(sim.input), op=result.op, points=11)
    return "result"


def check(corpus: list[Path], seeds: range, bound: float) -> None:
    """Run the cases; fail on any exception that is not a SetpointError, on a
    SetpointError whose message is not one line, or on a case past ``bound`` s of CPU."""
    failures = []
    previous = signal.signal(signal.SIGPROF, _expired)
    try:
        for seed in seeds:
            path, text = case(corpus, seed)
            signal.setitimer(signal.ITIMER_PROF, bound)
            try:
                # the law is about exceptions; pytest records every warning, and a
                # mutant overflowing in each step of an integration warns thousands
                # of times (100x slower)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    drive(text, seed)
            except SetpointError as exc:
                if "\n" in exc.message:
                    failures.append((seed, path, text, f"a message of several lines: "
                                                       f"{exc.message!r}"))
            except CaseTimeout:
                failures.append((seed, path, text, f"ran past {bound:g} s of CPU time"))
            except Exception:
                failures.append((seed, path, text, traceback.format_exc(limit=-6)))
            finally:
                signal.setitimer(signal.ITIMER_PROF, 0)
            if len(failures) >= 5:
                break
    finally:
        signal.signal(signal.SIGPROF, previous)
    if failures:
        report = "\n\n".join(f"case {seed} (mutated {path.relative_to(ROOT)}):\n{why}\n"
                             f"--- the mutated file ---\n{text}"
                             for seed, path, text, why in failures)
        pytest.fail(f"{len(failures)} case(s) ended outside the law:\n\n{report}",
                    pytrace=False)


@pytest.fixture(autouse=True)
def _python_core(monkeypatch):
    # the simulation in process, without compiling a C library per mutant
    monkeypatch.setenv("SETPOINT_SIM_BACKEND", "scipy")


@pytest.mark.slow
def test_mutated_model_files_give_a_result_or_a_setpoint_error():
    check(QUICK, range(int(os.environ.get("SETPOINT_FUZZ_CASES", 300))), bound=20.0)


@pytest.mark.slow
@pytest.mark.long
def test_twenty_thousand_mutated_model_files_give_a_result_or_a_setpoint_error():
    check(CORPUS, range(10_000, 30_000), bound=60.0)


def test_the_mutator_changes_the_file():
    # a fuzzer that returns its input tests nothing
    changed = sum(case(QUICK, seed)[1] != case(QUICK, seed)[0].read_text()
                  for seed in range(200))
    assert changed > 180
