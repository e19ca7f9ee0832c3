"""``setpoint analyze`` of a large model in the terminal: each section a summary that
fits on a screen (sizes, the structure of A, the eigenvalues that matter, the
transfer functions' degrees, gains and dominant poles).  The full matrices, modes
and polynomials are in ``--full``, ``--json``, ``--latex`` and the report; an
80-state model's full text runs to megabytes."""

from __future__ import annotations

import numpy as np

# Above this many states the terminal gets the summary (unless --full).
SUMMARY_STATES = 12
LISTED = 8          # items a summary section lists before "… n more"


def heading(title: str) -> list[str]:
    """A section's title, underlined, after a blank line (both reports)."""
    return ["", title, "─" * len(title)]


def _more(n: int, what: str) -> str:
    return f"  … {n} more {what} (--full, --json or --latex for all)"


def summary_report(a) -> str:
    from .. import pretty as pp

    m, lin = a.model, a.linear
    out: list[str] = [f"{m.name} — {m.source}"]
    w = out.append

    def head(title: str) -> None:
        out.extend(heading(title))

    w(f"{lin.n} states, {len(lin.inputs)} input(s) ({', '.join(map(pp.name, lin.inputs))}), "
      f"{len(lin.outputs)} output(s) ({', '.join(map(pp.name, lin.outputs))}): a summary per "
      "section (--full for everything)")
    head("1. Equations of motion")
    for q, e in m.explicit[:LISTED]:
        w(f"  {pp.name(q.name)} = {_clip(pp.math(e))}")
    if len(m.explicit) > LISTED:
        w(_more(len(m.explicit) - LISTED, "equations"))
    head("2. Equilibrium")
    out += _equilibrium(a)
    head("3. Linearization (deviation variables δx = x − x̄, δu = u − ū)")
    out += _structure(lin)
    head("4. Free evolution")
    out += _eigenvalues(a.free, lin)
    head("5. Stability")
    w(f"  {a.free.stability}: {_clip(a.free.reason)}.")
    w(f"  the equilibrium is {'attractive' if a.free.attractive else 'not attractive'}.")
    head("6. Transfer functions")
    for g in a.transfer:
        out += _transfer(g)
    w("")
    return "\n".join(out)


def _clip(text: str, width: int = 160) -> str:
    return text if len(text) <= width else text[:width - 1] + "…"


def _equilibrium(a) -> list[str]:
    """The values, consecutive names with the same value and role on one line."""
    from .. import pretty as pp
    from ..expr import split_derivative

    op, m = a.op, a.model
    lines = [f"  {'closed form' if op.method == 'symbolic' else 'numeric search'}"
             + (f"; exact values recognized and checked by substitution ({len(op.recognized)})"
                if op.recognized else "")
             + f"; {len(op.solutions)} solution{'s' if len(op.solutions) != 1 else ''}"]
    fixed = dict(m.sections.operating.fixed)
    groups: list[tuple[list[str], str, str]] = []
    for n, v in op.numeric:
        if split_derivative(n)[1]:
            continue
        tag = ("free" if n in op.free else "solved" if n in op.solved else
               "fixed" if n in fixed else "at rest")
        text = pp.number(v, 10)
        if groups and groups[-1][1:] == (text, tag):
            groups[-1][0].append(n)
        else:
            groups.append(([n], text, tag))
    for names, text, tag in groups[:LISTED]:
        shown = (pp.name(names[0] + "_bar") if len(names) == 1 else
                 f"{pp.name(names[0] + '_bar')} … {pp.name(names[-1] + '_bar')} ({len(names)})")
        lines.append(f"  {shown} = {text}  ({tag})")
    if len(groups) > LISTED:
        lines.append(_more(len(groups) - LISTED, "values"))
    return lines


def _structure(lin) -> list[str]:
    """Sizes and sparsity of A, B, C, D; the coupled blocks of A."""
    from .. import pretty as pp
    from ..linearize import _largest_block

    A = np.asarray(lin.A)
    n = A.shape[0]
    nz = int(np.count_nonzero(A))
    rows, cols = np.nonzero(A)
    band = int(np.max(np.abs(rows - cols))) if nz else 0
    lines = [f"  A: {n}×{n}, {nz} nonzero ({100 * nz / max(n * n, 1):.1f} %), entries up to "
             f"{band} off the diagonal, largest coupled block {_largest_block(A)} states"]
    half = n // 2
    if n % 2 == 0 and half and np.array_equal(A[:half, half:], np.eye(half)) \
            and not np.any(A[:half, :half]):
        lines.append(f"  second-order form A = [0 I; K D] with K, D {half}×{half} "
                     f"(K: {np.count_nonzero(A[half:, :half])} nonzero, "
                     f"D: {np.count_nonzero(A[half:, half:])} nonzero)")
    for label, M, rn, cn in (("B", lin.B, lin.states, lin.inputs),
                             ("C", lin.C, lin.outputs, lin.states),
                             ("D", lin.D, lin.outputs, lin.inputs)):
        M = np.asarray(M)
        entries = [f"{pp.name(rn[i])},{pp.name(cn[j])}: {pp.number(M[i, j])}"
                   for i, j in zip(*np.nonzero(M))]
        lines.append(f"  {label}: {M.shape[0]}×{M.shape[1]}, "
                     + (", ".join(entries[:LISTED]) if entries else "zero")
                     + (f", … {len(entries) - LISTED} more" if len(entries) > LISTED else ""))
    return lines


def _eigenvalues(free, lin) -> list[str]:
    from .. import pretty as pp

    eig = sorted(free.eigenvalues, key=lambda e: -e.value.real)
    lines = [f"  {sum(e.algebraic for e in eig)} eigenvalues ({len(eig)} distinct); "
             f"largest real part {pp.number(eig[0].value.real) if eig else '—'}"]
    if lin.closed_forms_skipped():
        lines.append(f"  det(λI − A) in the parameters: not computed "
                     f"({lin.closed_forms_skipped()})")
    shown = ", ".join(pp.complex_number(e.value) + (f" (×{e.algebraic})" if e.algebraic > 1
                                                    else "") for e in eig[:LISTED])
    lines.append(f"  slowest: {shown}")
    if len(eig) > LISTED:
        lines.append(f"  fastest: {pp.complex_number(eig[-1].value)}; "
                     + _more(len(eig) - LISTED, "eigenvalues and every mode").strip())
    return lines


def _transfer(g) -> list[str]:
    from .. import pretty as pp

    poles = sorted(g.poles, key=lambda p: -p.real)
    rhp = sum(1 for z in g.zeros if z.real > 0)
    lines = [f"  {pp.name(g.output)}/{pp.name(g.input)}"
             + ("  (disturbance)" if g.kind == "disturbance" else "") + ":",
             f"    degrees {len(g.num) - 1}/{len(g.den) - 1}, K0 = {pp.number(g.gain, 8)}, "
             f"type {max(g.type, 0)}, Bode gain = {pp.number(g.bode_gain, 8)}, "
             f"{'minimum phase' if g.minimum_phase else 'non-minimum phase'}",
             f"    zeros: {len(g.zeros)}" + (f" ({rhp} in the right half-plane)" if rhp else ""),
             "    dominant poles: " + (", ".join(pp.complex_number(p) for p in poles[:LISTED])
                                       or "none")
             + (f", … {len(poles) - LISTED} more" if len(poles) > LISTED else "")]
    return lines
