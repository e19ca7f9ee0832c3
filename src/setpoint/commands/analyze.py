"""``setpoint analyze MODEL``: the whole symbolic analysis (exam items 1a–1f)."""

from __future__ import annotations

import math
import sys

import sympy as sp

from .. import ranges
from . import _simcli as cli
from ._analyze_summary import SUMMARY_STATES, heading, summary_report


def add_arguments(p) -> None:
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true",
                     help="print the setpoint.analysis/1 JSON document only")
    fmt.add_argument("--latex", action="store_true",
                     help="print every result as LaTeX, ready for a report")
    p.add_argument("--full", action="store_true",
                   help="every matrix, mode and polynomial in the terminal, also for a large "
                        "model (above 12 states the terminal gets a summary per section)")
    p.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                   help="override a fixed operating-point value (repeatable)")
    p.add_argument("--symbolic-budget", metavar="FACTOR", default=None,
                   type=cli.number_type(ranges.SYMBOLIC_BUDGET),
                   help="multiply every CPU-time limit of the closed forms (default 1: "
                        "the limits of setpoint.budget, sized for the model)")


def _pairs(items: list[str]) -> dict[str, float]:
    from ..errors import ModelError

    out = {}
    for item in items:
        if "=" not in item:
            raise ModelError(f"--fix expects NAME=VALUE, got {item!r}", hint="e.g. --fix theta=0.5")
        k, v = item.split("=", 1)
        hint = f"give a plain finite number, e.g. --fix {k.strip() or 'theta'}=0.785"
        if not k.strip():
            raise ModelError(f"--fix {item!r} has no name before '='", hint=hint)
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise ModelError(f"--fix {k}: {v!r} is not a number", hint=hint) from None
        if not math.isfinite(out[k.strip()]):
            raise ModelError(f"--fix {k}: {v.strip()} is not a finite number", hint=hint)
    return out


def run(args) -> int:
    import gc

    # Everything imported so far (SymPy's hundreds of thousands of objects) lives
    # until exit: keep the cyclic collector from re-scanning it on every full pass.
    gc.freeze()
    from ..analysis import analyze
    from ..budget import Budget
    from ..equilibrium import check_fixed
    from ..modelfile import load_model

    fixed = _pairs(args.fix)
    budget = Budget(scale=args.symbolic_budget) if args.symbolic_budget else None
    model = load_model(args.model, budget=budget)
    check_fixed(model, fixed, "--fix")      # before the symbolic work, named as typed
    result = analyze(model, fixed=fixed or None, budget=budget)
    if args.json:
        from ..jsonencode import dumps
        from ..jsonout import analysis_document

        from .._files import write_stdout
        write_stdout(dumps(analysis_document(result), indent=2) + "\n")
    elif args.latex:
        sys.stdout.write(latex_report(result))
    elif result.linear.n > SUMMARY_STATES and not args.full:
        sys.stdout.write(summary_report(result))
    else:
        sys.stdout.write(text_report(result))
    return 0


def text_report(a) -> str:
    from .. import pretty as pp
    from ..expr import split_derivative
    from ..transfer import bode_expression

    m, op, lin, free = a.model, a.op, a.linear, a.free
    out: list[str] = []
    w = out.append

    def head(title: str) -> None:
        out.extend(heading(title))

    w(f"{m.name} — {m.source}")
    if m.description:
        w(m.description)
    w(f"states x = ({', '.join(pp.name(s) for s in lin.states)}),  "
      f"inputs u = ({', '.join(pp.name(s) for s in lin.inputs)}),  "
      f"outputs y = ({', '.join(pp.name(s) for s in lin.outputs)})"
      + (f",  disturbances w = ({', '.join(pp.name(s) for s in lin.disturbances)})"
         if lin.disturbances else ""))

    head("1. Equations of motion" + (" (Euler–Lagrange)" if m.form == "lagrangian" else ""))
    if m.form == "lagrangian":
        for step in m.steps:
            if step.title.startswith("Euler–Lagrange"):
                rel = step.math[-1]
                w(f"  {pp.math(rel.lhs)} = {pp.math(rel.rhs)}")
    w("  solved for the highest derivatives:")
    for q, e in m.explicit:
        w(f"  {pp.name(q.name)} = {pp.math(e)}")
    for o, e in zip(m.outputs, m.h):
        w(f"  {pp.name(o.name)} = {pp.math(e)}")

    head("2. Equilibrium")
    w(f"  {'closed form' if op.method == 'symbolic' else 'numeric search (no closed form found)'}"
      + ("; the values are exact (recognized, and checked by substitution)"
         if op.recognized else "")
      + f"; {len(op.solutions)} solution{'s' if len(op.solutions) != 1 else ''}"
      + (f", using #{op.chosen + 1}" if len(op.solutions) > 1 else ""))
    exact = op.exact
    for n, v in op.numeric:
        if split_derivative(n)[1]:
            continue
        sym_text = pp.math(exact[n])
        num_text = pp.number(v, 10)
        fixed_here = n in dict(m.sections.operating.fixed)
        tag = (("  (free: does not appear at rest; set to its fixed value)" if fixed_here else
                "  (free: does not appear at rest)") if n in op.free else "")
        tag = tag or ("  (solved)" if n in op.solved else "  (fixed)" if n in
                      dict(m.sections.operating.fixed) else
                      "  (input not fixed: at rest)" if n in m.input_names else "")
        if sym_text.replace("−", "-") == num_text.replace("−", "-") or sym_text == pp.number(v):
            w(f"  {pp.name(n + '_bar')} = {num_text}{tag}")
        else:
            w(f"  {pp.name(n + '_bar')} = {sym_text} = {num_text}{tag}")
    if len(op.solutions) > 1:
        w("  all equilibria:")
        for i, s in enumerate(op.solutions, 1):
            w(f"   #{i}: " + ", ".join(f"{pp.name(k)} = {pp.number(v)}" for k, v in s.numeric))

    head("3. Linearization (deviation variables δx = x − x̄, δu = u − ū)")
    for label, M in (("A", lin.A_sym), ("B", lin.B_sym), ("C", lin.C_sym), ("D", lin.D_sym)):
        rows = [", ".join(pp.math(e) for e in M.row(i)) for i in range(M.rows)]
        w(f"  {label} = [" + ";  ".join(rows) + "]")
    if lin.bar_values:
        w("  with " + ", ".join(f"{pp.name(b.name)} = {pp.math(v)}" for b, v in lin.bar_values))
    at = [(label, lin.at_point(M), M) for label, M in
          (("A", lin.A_sym), ("B", lin.B_sym), ("C", lin.C_sym), ("D", lin.D_sym))]
    if any(P != M for _, P, M in at):
        w("  at the operating point:")
        for label, P, _ in at:
            rows = [", ".join(pp.math(e) for e in P.row(i)) for i in range(P.rows)]
            w(f"  {label} = [" + ";  ".join(rows) + "]")
    for label, M in (("A", lin.A), ("B", lin.B), ("C", lin.C), ("D", lin.D)) + (
            (("E", lin.E), ("F", lin.F)) if lin.disturbances else ()):
        w(f"  {label} =")
        w(pp.matrix(M, indent="    ", digits=8))

    head("4. Free evolution x(t) = e^{At}·x0 = M(A, x0)·m(t)")
    if free.characteristic_polynomial is not None:
        w(f"  det(λI − A) = {pp.math(free.characteristic_polynomial)}")
    elif lin.closed_forms_skipped():
        w(f"  det(λI − A) in the parameters: not computed ({lin.closed_forms_skipped()})")
    if free.symbolic_eigenvalues:
        for i, e in enumerate(free.symbolic_eigenvalues, 1):
            w(f"  λ{i} = {pp.math(e)}")
    w("  eigenvalues: " + ", ".join(
        pp.complex_number(e.value) + (f" (×{e.algebraic}, index {e.index})" if e.algebraic > 1 else "")
        for e in free.eigenvalues))
    x0 = sp.Matrix([sp.Symbol(f"{split_derivative(s)[0]}_0" + "'" * split_derivative(s)[1])
                    for s in lin.states])
    w("  modes m(t) = (" + ", ".join(_mode(md) for md in free.modes) + ")")
    w("  M(A, x0), one column per mode, x0 = (" + ", ".join(pp.name(str(v)) for v in x0) + "):")
    x0_names = [pp.name(str(v)) for v in x0]
    for k, md in enumerate(free.modes, 1):
        entries = [pp.linear_combination(row, x0_names) for row in md.coefficient.round(10)]
        w(f"    m{k}(t) = {_mode(md):<28} ↦ (" + ",  ".join(entries) + ")")

    head("5. Stability")
    w(f"  {free.stability}: {free.reason}.")
    w(f"  the equilibrium is {'attractive' if free.attractive else 'not attractive'}.")
    for k, md in enumerate(free.modes, 1):
        w(f"    m{k}(t) = {_mode(md)}: {md.behaviour()}")

    head("6. Transfer functions")
    for g in a.transfer:
        w(f"  {pp.name(g.output)}/{pp.name(g.input)}"
          + ("  (disturbance)" if g.kind == "disturbance" else "") + ":")
        if g.num_sym is not None:
            s_var = sp.Symbol("s")
            w(f"    G(s) = {pp.ratio_symbolic(g.num_sym, g.den_sym, s_var)}"
              + (f" · e^(−{pp.number(g.delay)}·s)" if g.delay else ""))
        elif g.symbolic_note:
            w(f"    G(s) in the parameters: not computed ({g.symbolic_note})")
        w(f"    G(s) = ({pp.polynomial(g.num)}) / ({pp.polynomial(g.den)})"
          + (f" · e^(−{pp.number(g.delay)}·s)" if g.delay else ""))
        if g.delay:
            w(f"    dead time {pp.number(g.delay)} {m.time_unit} ([model] delay): margins and "
              "Bode with the exact e^(−jωT); the zeros and poles below are the rational part's")
        w("    zeros: " + (", ".join(pp.complex_number(z) + (" (RHP)" if z.real > 0 else "")
                                    for z in g.zeros) or "none"))
        w("    poles: " + (", ".join(pp.complex_number(p) + (" (RHP)" if p.real > 0 else "")
                                    for p in g.poles) or "none"))
        if g.type >= 0:
            w(f"    K0 = {pp.number(g.gain, 8)},  type {g.type},  Bode gain = {pp.number(g.bode_gain, 8)}")
        else:
            w(f"    K0 = {pp.number(g.gain, 8)},  type 0 with {-g.type} zero(s) at the origin: "
              f"G(s) ≈ {pp.number(g.bode_gain, 8)}·s{'' if g.type == -1 else str(-g.type).translate(pp.SUPERSCRIPT)} at low frequency")
        w(f"    Bode form: {pp.bode(bode_expression(g))}")
        for f in g.factors:
            if f.kind == "real":
                w(f"      {f.role} {pp.number(f.root.real)}: τ = {pp.number(f.tau)} {m.time_unit}"
                  + (f" (×{f.multiplicity})" if f.multiplicity > 1 else ""))
            elif f.kind == "complex":
                w(f"      {f.role}s {pp.complex_number(f.root)} and conjugate: "
                  f"ωn = {pp.number(f.wn)} rad/{m.time_unit}, ζ = {pp.number(f.zeta)}")
        w(f"    {'minimum phase' if g.minimum_phase else 'non-minimum phase'}"
          + ("" if g.minimum_phase else ": " + ", ".join(
              (["zero in the right half-plane"] if any(z.real > 0 for z in g.zeros) else [])
              + (["pole in the right half-plane"] if any(p.real > 0 for p in g.poles) else []))))
        if g.cancelled:
            w("    hidden modes (not poles of this G(s): pole–zero cancellation, "
              "uncontrollable or unobservable): " + ", ".join(pp.complex_number(z) for z in g.cancelled))
    w("")
    return "\n".join(out)


def latex_report(a) -> str:
    """Every derivation step of the analysis as a LaTeX fragment (needs amsmath)."""
    from ..render.latex import step_to_latex, text_to_latex
    from ..render.quote import one_line

    m = a.model
    # a line break in the file's name would end the comment
    parts = [f"% setpoint analyze --latex {one_line(m.source)}: paste into a document with \\usepackage{{amsmath}}",
             f"\\section*{{{text_to_latex(m.name)}}}"]
    groups = (("Equations of motion", m.steps), ("Equilibrium", a.op.steps),
              ("Linearization", a.linear.steps), ("Free evolution and stability", a.free.steps),
              ("Transfer functions", tuple(s for g in a.transfer for s in g.steps)))
    for title, steps in groups:
        parts.append(f"\\subsection*{{{title}}}")
        parts.extend(step_to_latex(step) for step in steps)
    return "\n\n".join(parts) + "\n"


def _mode(md) -> str:
    """A mode as the text report shows it (typographic minus; JSON keeps ASCII)."""
    return md.describe().replace("-", "−")
