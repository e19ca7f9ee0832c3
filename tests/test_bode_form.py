"""The Bode form as the report prints it (LaTeX, Markdown, HTML's MathML) reads back
as G(s): each rendering is parsed back here and compared with the ROV's G(jω) at
several frequencies (tests/seed-reference.md, ROV: K = −2.49306, τ' = 0.662358 and −0.728166,
τ = 8.01611, ωn = 0.205977, ζ = 0.558316)."""

from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import sympy as sp

import setpoint
from setpoint.render import latex as rl
from setpoint.render import markdown as rmd
from setpoint.render import mathml as rm
from setpoint.steps import Relation
from setpoint.transfer import bode_expression

_ALLOWED = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Add, ast.Sub, ast.Mult, ast.Div,
            ast.Pow, ast.USub, ast.UAdd, ast.Constant, ast.Name, ast.Load)


def _evaluate(expr: str, s: complex) -> complex:
    """An arithmetic expression in s (checked to be nothing else) at s."""
    tree = ast.parse(expr, mode="eval")
    for node in ast.walk(tree):
        assert isinstance(node, _ALLOWED), (type(node).__name__, expr)
        if isinstance(node, ast.Name):
            assert node.id == "s", expr
    return complex(eval(compile(tree, "<bode>", "eval"), {"__builtins__": {}}, {"s": s}))


def _juxtapose(tokens: list[str]) -> str:
    """Tokens joined, with the multiplication a juxtaposition means made explicit."""
    out = []
    for tok in tokens:
        if out and (out[-1][-1].isdigit() or out[-1] in (")", "s")) and (
                tok[0].isdigit() or tok in ("(", "s")):
            out.append("*")
        out.append(tok)
    return "".join(out)


def latex_to_python(tex: str) -> str:
    tex = tex.replace(r"\left(", "(").replace(r"\right)", ")").replace(r"\cdot", "*")
    tokens: list[str] = []
    i = 0

    def group(j):            # the {...} starting at j: (its text, the index after it)
        assert tex[j] == "{", tex[j:]
        depth, k = 0, j
        while True:
            depth += {"{": 1, "}": -1}.get(tex[k], 0)
            if depth == 0:
                return tex[j + 1:k], k + 1
            k += 1
    while i < len(tex):
        c = tex[i]
        if tex.startswith(r"\frac", i):
            a, i = group(i + 5)
            b, i = group(i)
            tokens += ["(", "(", latex_to_python(a), ")", "/", "(", latex_to_python(b), ")", ")"]
        elif c == "{":
            a, i = group(i)
            tokens += ["(", latex_to_python(a), ")"]
        elif c == "^":
            a, i = group(i + 1)
            tokens += ["**", "(", latex_to_python(a), ")"]
        elif c.isdigit() or c == ".":
            m = re.match(r"[0-9.]+", tex[i:])
            tokens.append(m.group())
            i += len(m.group())
        elif c in "+-*/()s":
            tokens.append(c)
            i += 1
        elif c.isspace():
            i += 1
        else:
            raise AssertionError(f"unexpected {tex[i:i + 20]!r} in {tex!r}")
    return _juxtapose(tokens)


def mathml_to_python(xml: str) -> str:
    root = ET.fromstring(xml.replace("&#8290;", "*").replace("\u2062", "*"))

    def walk(e) -> str:
        tag = e.tag.split("}")[-1]
        text = (e.text or "").strip()
        if tag == "mn":
            return text
        if tag == "mi":
            assert text == "s", text
            return "s"
        if tag == "mo":
            return {"−": "-", "⁢": "*", "·": "*"}.get(text, text)
        kids = [walk(k) for k in e]
        if tag == "mfrac":
            return f"(({kids[0]})/({kids[1]}))"
        if tag == "msup":
            return f"(({kids[0]})**({kids[1]}))"
        return "(" + _juxtapose([k for k in kids if k]) + ")"
    return walk(root)


@pytest.fixture(scope="module")
def rov():
    a = setpoint.analyze(setpoint.load_model("examples/rov.toml"))
    return a, a.transfer[0]


def _check(python: str, g, what: str) -> None:
    for w in (0.01, 0.1, 0.2, 0.5, 1.0, 3.0):
        s = 1j * w
        exact = np.polyval(g.num, s) / np.polyval(g.den, s)
        assert _evaluate(python, s) == pytest.approx(exact, rel=2e-5), (what, w, python)


@pytest.mark.slow
def test_every_rendering_of_the_bode_form_reads_back_as_g(rov):
    _, g = rov
    e = bode_expression(g)
    tex = rl.expr_to_latex(e)
    _check(latex_to_python(tex), g, "latex")
    md = rmd.math_to_markdown(e)
    body = re.search(r"\\quad (.*)\n", md) or re.search(r"\$\$?(.*?)\$", md, re.S)
    _check(latex_to_python(body.group(1).strip()), g, "markdown")
    _check(mathml_to_python(rm.expr_to_mathml(e)), g, "mathml")
    # ωn and ζ stand as the table gives them, not folded into 1/ωn² or 2ζ/ωn
    assert r"{0.205977}^{2}" in tex and "0.558316" in tex and "0.0424264" not in tex
    assert "4.85492" not in tex and "5.42115" not in tex


@pytest.mark.slow
def test_the_report_prints_that_form(rov, tmp_path):
    _, g = rov
    from .conftest import run_cli
    r = run_cli("report", "examples/rov.toml", "-o", tmp_path / "r")
    assert r.returncode == 0, r.stderr
    tex = rl.expr_to_latex(bode_expression(g))
    assert tex in (tmp_path / "r" / "report.tex").read_text()
    assert tex in (tmp_path / "r" / "report.md").read_text()
    html = (tmp_path / "r" / "report.html").read_text()
    assert rm.expr_to_mathml(bode_expression(g)) in html
    for text in ((tmp_path / "r" / f).read_text() for f in ("report.tex", "report.md")):
        assert "s^{2}}{0.0424264}" not in text and "4.85492" not in text


_SUPER = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹", "0123456789")


def terminal_to_python(text: str) -> str:
    """The terminal's one-line Bode form (``pretty.bode``) as Python: juxtaposed factors
    multiply, ·/− are * and -, superscripts are powers."""
    tokens: list[str] = []
    i = 0
    while i < len(text):
        c = text[i]
        if c in "0123456789.":           # not isdigit(): "²" is a digit to Python
            m = re.match(r"[0-9.]+(e[-+−]?[0-9]+)?", text[i:])
            tokens.append(m.group().replace("−", "-"))
            i += len(m.group())
        elif c in "⁰¹²³⁴⁵⁶⁷⁸⁹":
            m = re.match("[⁰¹²³⁴⁵⁶⁷⁸⁹]+", text[i:])
            tokens += ["**", m.group().translate(_SUPER)]
            i += len(m.group())
        elif c in "+−-*·/()s":
            tokens.append({"−": "-", "·": "*"}.get(c, c))
            i += 1
        elif c.isspace():
            i += 1
        else:
            raise AssertionError(f"unexpected {text[i:i + 20]!r} in {text!r}")
    return _juxtapose(tokens)


def _check_tf(python: str, tf, what: str) -> None:
    for w in (0.01, 0.1, 0.2, 0.5, 1.0, 3.0, 10.0):
        s = 1j * w
        exact = np.polyval(tf.num, s) / np.polyval(tf.den, s)
        assert _evaluate(python, s) == pytest.approx(exact, rel=2e-5), (what, w, python)


def test_the_terminal_bode_form_is_the_readable_one_line(rov):
    from setpoint.commands.analyze import text_report
    a, g = rov
    # tests/seed-reference.md, ROV: the analysis as the README shows it
    line = ("−2.49306 · (1 + 0.662358 s) (1 − 0.728166 s) / (s (1 + 8.01611 s) "
            "(1 + 2·0.558316·s/0.205977 + s²/0.205977²))")
    assert f"    Bode form: {line}\n" in text_report(a)
    _check_tf(terminal_to_python(line), g, "terminal")


@pytest.mark.parametrize("plant", ["examples/rov.toml", "tests/plants/flexible.toml",
                                   "tests/plants/flexible_shaft.toml", "tests/plants/rhp_zero.toml",
                                   "tests/plants/galvo_flexure.toml",
                                   "tests/plants/pendulum_upright.toml"])
@pytest.mark.slow
def test_every_transfer_function_s_terminal_bode_line_reads_back_as_g(plant):
    from setpoint.commands.analyze import text_report
    a = setpoint.analyze(setpoint.load_model(plant))
    lines = [ln.split("Bode form: ", 1)[1] for ln in text_report(a).splitlines()
             if "Bode form: " in ln]
    assert len(lines) == len(a.transfer)
    for line, g in zip(lines, a.transfer):
        if g.bode_gain:
            _check_tf(terminal_to_python(line), g, f"{plant} {g.output}/{g.input}")


def _controllers():
    from setpoint.lti import TransferFunction
    return {
        "PID": TransferFunction([2.0, 3.0, 1.0], [1.0, 0.0]),
        "PI with filter, double integrator": TransferFunction([5.0, 1.0], [0.1, 1.0, 0.0, 0.0]),
        "notch": TransferFunction([1.0, 0.5, 4.0], [1.0, 2.0]),
        "undamped zeros, repeated pole": TransferFunction([3.0, 0.0, 12.0], [1.0, 4.0, 4.0]),
        "derivative": TransferFunction([1.0, 0.0], [1.0, 3.0, 2.0]),
        "RHP zero, unit gain": TransferFunction([-1.0, 1.0], [1.0, 0.0]),
        "static": TransferFunction([3.0], [1.0]),
    }


@pytest.mark.parametrize("name", list(_controllers()))
def test_design_s_controller_bode_text_and_latex_read_back_as_c(name):
    from setpoint import pretty as pp
    C = _controllers()[name]
    e = bode_expression(C)
    _check_tf(terminal_to_python(pp.bode(e)), C, f"{name}: terminal")
    _check_tf(latex_to_python(rl.expr_to_latex(e)), C, f"{name}: latex")
    # no "1 s" for a unit time constant, no "((1 + s))" around a lone factor
    assert not re.search(r"(?<![0-9.])1 s", pp.bode(e)), pp.bode(e)
    assert not re.search(r"\(\([^()]*\)\)", pp.bode(e)), pp.bode(e)


@pytest.mark.slow
def test_the_design_report_prints_c_in_that_form():
    from setpoint.design import render
    from setpoint.design.designer import analysis_for_design, design
    from setpoint.controller import from_model
    from setpoint import pretty as pp
    base = analysis_for_design(setpoint.load_model("examples/rov.toml"))
    d = design(base, controller=from_model(base.model, base.op.parameter_values))
    line = pp.bode(bode_expression(d.C))
    assert f"        = {line}   (time constants)" in render.text(d)
    _check_tf(terminal_to_python(line), d.C, "design C(s)")
    assert rl.expr_to_latex(bode_expression(d.C)) in render.latex(d)


# Plants with what the Bode form must get right: complex pairs (also of zeros, undamped,
# negative ζ, ωn = 1), poles and zeros at the origin (s³ over, s² above), right-half-plane
# zeros and poles, repeated factors, tiny time constants (3.5e−05), K = −1.
FORM_PLANTS = ["examples/rov.toml", "tests/plants/marginal.toml",
               "tests/plants/critical.toml", "tests/plants/lagrange3.toml",
               "tests/plants/furuta.toml", "tests/plants/van_der_pol.toml",
               "tests/plants/resonant_chain.toml", "tests/plants/pvtol.toml",
               "tests/plants/pure_gain.toml", "tests/plants/boost.toml",
               "tests/plants/triple.toml", "tests/plants/double_pendulum.toml",
               "tests/plants/flexible_shaft.toml", "tests/plants/rhp_zero.toml"]


def _frequencies(tf) -> list[float]:
    """Around every corner of G (0.3×, 1×·1.7, 3×), away from undamped resonances, where
    6 printed digits of ωn cannot give G(jω) to 1e-4."""
    corners = [abs(r) for r in tuple(tf.zeros) + tuple(tf.poles) if r != 0] or [1.0]
    near = [abs(r) for r in tuple(tf.zeros) + tuple(tf.poles) if r != 0 and abs(r.real) < 0.1 * abs(r)]
    ws = sorted({round(c * k, 12) for c in corners for k in (0.3, 1.7, 3.0)})
    return [w for w in ws if all(abs(w - c) > 0.15 * c for c in near)]


def _agrees(python: str, tf, what: str) -> None:
    for w in _frequencies(tf):
        s = 1j * w
        exact = np.polyval(tf.num, s) / np.polyval(tf.den, s)
        assert _evaluate(python, s) == pytest.approx(exact, rel=1e-4), (what, w, python)


def _factors_in_order(text: str, what: str) -> None:
    """Every parenthesised factor is 1 + …: 1 + τs, 1 + 2ζs/ωn + s²/ωn², in that order;
    no factor in doubled parentheses, no unit coefficient written (1 s, 1s⁴)."""
    inner = re.findall(r"\(([^()]*)\)", text)
    for f in inner:
        if f.strip():
            terms = re.split(r" [-+−] ", f.strip())
            assert terms[0] == "1" and 2 <= len(terms) <= 3, (what, f, text)
            # 1, then the s term, then the s² term
            assert [("s²" in x or "s^{2}" in x or "s**(2)" in x) for x in terms] == \
                sorted("s²" in x or "s^{2}" in x or "s**(2)" in x for x in terms), (what, f)
    assert not re.search(r"\(\([^()]*\)\)", text), (what, text)
    assert not re.search(r"(?<![0-9.])1 ?s", text), (what, text)


@pytest.mark.parametrize("plant", FORM_PLANTS, ids=lambda p: p.rsplit("/", 1)[-1][:-5])
@pytest.mark.slow
def test_every_printer_s_bode_form_reads_back_as_g_and_in_the_engineer_s_order(plant):
    from setpoint import pretty as pp
    a = setpoint.analyze(setpoint.load_model(plant))
    checked = 0
    for g in a.transfer:
        if not g.bode_gain:
            continue                      # G = 0: no Bode form to print
        e = bode_expression(g)
        what = f"{plant} {g.output}/{g.input}"
        tex = rl.expr_to_latex(e)
        md = rmd.math_to_markdown(Relation(sp.Symbol("G"), e))
        md_body = re.search(r"G &= (.*)\n", md).group(1)
        for name, python in (("terminal", terminal_to_python(pp.bode(e))),
                             ("latex", latex_to_python(tex)),
                             ("markdown", latex_to_python(md_body)),
                             ("mathml", mathml_to_python(rm.expr_to_mathml(e)))):
            _agrees(python, g, f"{what}: {name}")
        plain = tex.replace(r"\left(", "(").replace(r"\right)", ")")
        _factors_in_order(pp.bode(e), what + " terminal")
        _factors_in_order(plain, what + " latex")
        checked += 1
    assert checked


@pytest.mark.slow
def test_the_rov_s_bode_form_is_the_hand_in_s():
    """issue 11's wording, in each printer: (1 + 0.662358 s)(1 − 0.728166 s) over
    s (1 + 8.01611 s)(1 + 2·0.558316 s/0.205977 + s²/0.205977²)."""
    a = setpoint.analyze(setpoint.load_model("examples/rov.toml"))
    e = bode_expression(a.transfer[0])
    assert rl.expr_to_latex(e) == (
        r"- \frac{2.49306 \left(1 + 0.662358 s\right) \left(1 - 0.728166 s\right)}"
        r"{s \left(1 + 8.01611 s\right) \left(1 + 2 \cdot 0.558316 s/0.205977 "
        r"+ s^{2}/{0.205977}^{2}\right)}")
    ml = rm.expr_to_mathml(e)
    tokens = [t for t in ET.fromstring(ml).itertext() if t != "\u2062"]    # invisible times
    assert " ".join(tokens) == ("− 2.49306 ( 1 + 0.662358 s ) ( 1 − 0.728166 s ) s ( 1 + 8.01611 "
                                "s ) ( 1 + 2 · 0.558316 s / 0.205977 + s 2 / 0.205977 2 )")
