"""The Step renderers: model names, LaTeX, MathML, Markdown, row breaking."""

from xml.dom.minidom import parseString

import sympy as sp
import pytest

from setpoint.model import sym
from setpoint.render import latex as rl
from setpoint.render import mathml as rml
from setpoint.render import markdown as rmd
from setpoint.render.layout import LIMIT, rows, width
from setpoint.render.names import nice
from setpoint.steps import Relation, Step


def test_names_in_latex():
    assert nice("theta").latex() == r"\theta"
    assert nice("theta'").latex() == r"\dot{\theta}"
    assert nice("theta''").latex() == r"\ddot{\theta}"
    assert nice("k_theta").latex() == r"k_{\theta}"
    assert nice("F_L_bar").latex() == r"\bar{F}_{L}"
    assert nice("theta_bar").latex() == r"\bar{\theta}"
    assert nice("x0_2").latex() == r"x_{0,2}"
    assert nice("tip").latex() == r"\mathrm{tip}"


def test_symbol_names_covers_both_assumption_variants():
    class M:  # the attributes symbol_names reads
        states = (sym("theta"), sym("theta'"))
        inputs = (sym("F"),)
        unknowns = (sym("F_L"),)
        disturbances = ()
        outputs = (sym("y"),)
        parameters = ((sym("k_theta"), sp.Integer(30)),)
        coordinates = ((sym("theta"), 2),)
    names = rl.symbol_names(M)
    assert names[sym("theta''")] == r"\ddot{\theta}"
    assert names[sp.Symbol("F_L_bar")] == r"\bar{F}_{L}"
    assert names[sp.Symbol("F_L_bar", real=True)] == r"\bar{F}_{L}"
    assert names[sym("k_theta")] == r"k_{\theta}"
    e = sym("k_theta") * sp.sin(sym("theta"))
    assert sp.latex(e, symbol_names=names) == r"k_{\theta} \sin{\left(\theta \right)}"


def test_step_to_latex_labels_and_prose():
    th, thd = sym("theta"), sym("theta'")
    step = Step.of("Euler–Lagrange equation for theta", "d/dt ∂L/∂theta' − ∂L/∂theta = Q_theta",
                   Relation(sp.Symbol("∂L/∂theta'"), sym("m") * thd),
                   Relation(sp.Symbol("d/dt ∂L/∂theta'"), sym("m") * sym("theta''")),
                   Relation(sp.Symbol("G_y,F(s)"), 1 / (sp.Symbol("s") + 1)),
                   Relation(sp.Symbol("λ1"), sp.Float(-0.5) + sp.Float(0.25) * sp.I))
    tex = rl.step_to_latex(step)
    assert r"\frac{\partial L}{\partial \dot{\theta}} &= m \dot{\theta}" in tex
    assert r"\frac{d}{dt}\frac{\partial L}{\partial \dot{\theta}}" in tex
    assert r"G_{y F}(s)" in tex
    assert r"\lambda_{1}" in tex and r"\mathrm{j}" in tex
    # Prose: Greek names and primed names become math; Unicode becomes ASCII LaTeX.
    assert r"$\theta$" in tex and r"$Q_{\theta}$" in tex
    assert all(ord(ch) < 128 for ch in tex), [ch for ch in tex if ord(ch) >= 128]
    del th


def test_text_to_latex_escapes_and_literals():
    out = rl.text_to_latex("50 % of x_bar & `setpoint_rov.m`, δz = z − z̄, ẋ")
    assert r"50 \%" in out and r"\&" in out
    assert r"\texttt{setpoint\_rov.m}" in out
    assert r"$\delta z$" in out and r"$\bar{z}$" in out and r"$\dot{x}$" in out


def test_mathml_is_well_formed_with_accents_and_minus():
    e = -sym("F_L_bar") * sp.sin(sym("theta_bar")) / sym("M") + sym("theta'")
    ml = rml.expr_to_mathml(Relation(sym("theta''"), e))
    parseString("<math>" + ml.replace("&InvisibleTimes;", "&#8290;") + "</math>")
    assert '<mover accent="true">' in ml and ("θ" in ml or "&#952;" in ml)
    assert "<mo>-</mo>" not in ml and "−" in ml


def test_mathml_keeps_decaying_exponential_in_the_numerator():
    t = sp.Symbol("t")
    ml = rml.expr_to_mathml(sp.exp(-sp.Float(0.115) * t) * sp.cos(sp.Float(0.17) * t))
    assert "<mfrac>" not in ml


def test_wide_sum_breaks_into_rows_within_the_limit():
    xs = [sym(f"x{i}") * sp.sin(sym(f"theta{i}")) for i in range(12)]
    rs = rows(Relation(sym("y"), sp.Add(*xs)))
    assert len(rs) > 1
    assert rs[0].lhs == sym("y") and all(r.lhs is None for r in rs[1:])
    for r in rs:
        assert sum(width(t) for t in r.terms) <= LIMIT + 10
    assert sum(len(r.terms) for r in rs) == 12


def test_wide_matrix_entries_get_names():
    big = sp.Add(*[sym(f"a{i}") * sp.cos(sym(f"b{i}")) for i in range(8)])
    M = sp.ImmutableMatrix([[0, big], [1, 0]])
    rs = rows(Relation(sp.Symbol("A"), M))
    assert rs[0].terms[0][0, 1] == sp.Symbol("A_12")
    assert rs[1].lhs == sp.Symbol("A_12") and rs[1].note == "where"


def test_markdown_uses_dollar_math():
    md = rmd.step_to_markdown(Step.of("Solution", "Solved for F_bar:",
                                      Relation(sp.Symbol("F_bar"), sp.Integer(2))))
    assert r"$\bar{F}$" in md
    assert "$$\n\\begin{aligned}\n\\bar{F} &= 2" in md


@pytest.mark.slow
def test_a_transfer_function_that_is_zero_gets_a_sentence_not_a_bode_diagram():
    """u2 never reaches y: G(s) = 0 has no Bode form (log 0) and no zeros to draw."""
    from setpoint.analysis import analyze
    from setpoint.modelfile import model_from_text
    from setpoint.report.analysis_sections import transfer_section

    a = analyze(model_from_text('''
name = "Two lags, one measured"
[parameters]
a = 2
[model]
inputs = ["u1", "u2"]
equations = ["x1' = -a*x1 + u1", "x2' = -x2 + u2"]
outputs = ["y = x1"]
'''))
    sec = transfer_section(a, "s")
    by_title = {s.title: s for s in sec.subsections}
    zero = by_title["G(s) from u2 to y"]
    assert any("G(s) = 0" in getattr(b, "text", "") for b in zero.blocks)
    assert not any(getattr(b, "name", "").startswith("bode") for b in zero.blocks)
    assert any(getattr(b, "name", "") == "bode_G_y_u1" for b in by_title["G(s) from u1 to y"].blocks)


def test_the_parameter_table_shows_each_constant_as_a_number_that_fits_the_page():
    """A model's own constant is never rounding noise (5e-20 was shown as 0), the
    largest double is no ∞ after rounding to 10 digits, and a fraction of
    hundreds of digits (1e300*1e300 is exact) is shown as its number."""
    from setpoint.modelfile import model_from_text
    from setpoint.report.analysis_sections import model_section

    model = model_from_text('''
name = "Big and small constants"
[parameters]
tiny = "1/2e19"
top = "1.7976931348623157e308*1"
third = "(1e300*1e300 + 1)/(3e300*1e300)"
n = 9007199254740993
[model]
inputs = ["u"]
equations = ["x' = -n*x + tiny*top*third*u"]
outputs = ["y = x"]
''')
    table = [b for b in model_section(model).blocks if getattr(b, "caption", "") == "Parameters"]
    cells = {r[0].name: [rl.expr_to_latex(c) if isinstance(c, sp.Basic) else c for c in r[1:3]]
             for r in table[0].rows}
    assert cells == {"tiny": [r"\frac{1}{20000000000000000000}", r"5.0 \cdot 10^{-20}"],
                     "top": [r"1.797693135 \cdot 10^{308}", ""],
                     "third": ["0.3333333333", ""],
                     "n": ["9007199254740993", ""]}
