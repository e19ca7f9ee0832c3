"""The public JSON documents (``docs/reference/json-output.md``), schema 1; every one
under the one policy for numbers that are not finite (``jsonencode.finite``: null)."""

from __future__ import annotations

from . import expr as ex
from .analysis import Analysis
from .jsonencode import finite


def _f(v: float) -> float:
    v = float(v)
    return 0.0 if v == 0 else v        # −0.0 reads as 0.0


def cplx(z: complex) -> list[float]:
    return [_f(z.real), _f(z.imag)]


def sorted_complex(values) -> list[list[float]]:
    return [cplx(z) for z in sorted((complex(v) for v in values), key=lambda z: (z.real, z.imag))]


def matrix(M) -> list[list[float]]:
    return [[_f(v) for v in row] for row in M]


def analysis_document(a: Analysis) -> dict:
    lin, op, free = a.linear, a.op, a.free
    doc = {
        "schema": "setpoint.analysis/1",
        "model": a.model.name,
        "time_unit": a.model.time_unit or "s",     # of every time, and of the "_s" keys
        "states": list(lin.states),
        "inputs": list(lin.inputs),
        "outputs": list(lin.outputs),
        "disturbances": list(lin.disturbances),
        "equilibrium": {k: _f(v) for k, v in op.numeric},
        "equilibrium_symbolic": {k: ex.to_text(v) for k, v in op.symbolic},
        "free": list(op.free),
        "equilibria_found": len(op.solutions),
        "equilibria": [{k: _f(v) for k, v in s.numeric} for s in op.solutions],
        "equilibrium_method": op.method,
        "A": matrix(lin.A), "B": matrix(lin.B), "C": matrix(lin.C), "D": matrix(lin.D),
        "eigenvalues": sorted_complex(free.eigenvalue_list),
        "stability": free.stability,
        "stability_reason": free.reason,
        "attractive": free.attractive,
        "transfer_functions": [],
        # disturbance → output pairs, kept apart so transfer_functions is exactly
        # one entry per (input, output) pair as the schema says
        "disturbance_transfer_functions": [],
    }
    if lin.disturbances:
        doc["E"] = matrix(lin.E)
        doc["F"] = matrix(lin.F)
    doc["modes"] = [{"eigenvalue": cplx(m.eigenvalue), "power": m.power, "kind": m.kind,
                     "mode": m.describe(), "coefficient": matrix(m.coefficient)}
                    for m in free.modes]
    for g in a.transfer:
        key = "transfer_functions" if g.kind == "input" else "disturbance_transfer_functions"
        doc[key].append({
            "input": g.input, "output": g.output, "kind": g.kind,
            "num": [_f(c) for c in g.num], "den": [_f(c) for c in g.den],
            "zeros": sorted_complex(g.zeros), "poles": sorted_complex(g.poles),
            "gain": _f(g.gain),
            # The spec's type counts poles at the origin; zeros there make the Bode
            # form's s^-h with h < 0, given under bode_form, and lim s^0·G = 0.
            "type": max(g.type, 0), "bode_gain": _f(g.bode_gain) if g.type >= 0 else 0.0,
            "bode_form": {"gain": _f(g.bode_gain), "h": g.type},
            "minimum_phase": g.minimum_phase,
            "hidden_modes": sorted_complex(g.cancelled),
            "bode_factors": [
                {"role": f.role, "kind": f.kind, "multiplicity": f.multiplicity,
                 "root": cplx(f.root),
                 **({"tau": _f(f.tau)} if f.tau is not None else {}),
                 **({"wn": _f(f.wn), "zeta": _f(f.zeta)} if f.wn is not None else {})}
                for f in g.factors],
            "delay_s": g.delay,
            "symbolic": None if g.num_sym is None else
            {"num": ex.to_text(g.num_sym), "den": ex.to_text(g.den_sym)},
            # Why "symbolic" is null (a time limit, an oversized closed form).
            **({"symbolic_note": g.symbolic_note} if g.num_sym is None and g.symbolic_note
               else {}),
        })
    return finite(doc)


# ------------------------------------------------------------- simulation runs
def _samples(a) -> list:
    return [float(v) for v in a]


def simulation_document(sim) -> dict:
    """``setpoint simulate --json`` (schema setpoint.simulation/1) of a
    setpoint.results.Simulation."""
    run = sim.trajectory
    doc = {
        "schema": "setpoint.simulation/1",
        "model": sim.model.name,
        "time_unit": sim.model.time_unit or "s",
        "closed_loop": sim.closed_loop,
        "ok": run.ok,
        "message": run.message,
        "failed_at": run.failed_at,
        "t": _samples(run.t),
        "states": {k: _samples(v) for k, v in run.states.items()},
        "inputs": {k: _samples(v) for k, v in run.inputs.items()},
        "outputs": {k: _samples(v) for k, v in run.outputs.items()},
        "parameters": run.parameters,
        "backend": sim.backend,
    }
    if sim.closed_loop:
        doc["reference"] = sim.reference
        doc["controller_states"] = [_samples(v) for v in run.controller_states]
        doc["step"] = dict(sim.figures)    # an undefined figure (NaN) is null
    return finite(doc)


def phase_document(portrait, files: list | None = None) -> dict:
    """``setpoint phase --json`` (schema setpoint.phase/1) of a
    setpoint.results.PhasePortrait; ``files``: where each plane's figure went."""
    import numpy as np
    files = list(files) if files is not None else [None] * len(portrait.planes)
    doc = {"schema": "setpoint.phase/1", "model": portrait.model.name,
           "time_unit": portrait.model.time_unit or "s", "inputs": portrait.inputs,
           "t_final": portrait.t_final,
           "planes": [{"axes": list(pl.axes), "file": None if f is None else str(f),
                       "equilibria": [list(map(float, e)) for e in pl.equilibria],
                       "isolated": pl.isolated}
                      for pl, f in zip(portrait.planes, files)],
           "runs": [{"initial": s, "ok": r.ok, "failed_at": r.failed_at,
                     "range": {k: [float(np.min(v)), float(np.max(v))]
                               for k, v in r.states.items()} if len(r.t) else {}}
                    for s, r in zip(portrait.starts, portrait.runs)]}
    return finite(doc)     # a run that blew up ranges over ±inf: null
