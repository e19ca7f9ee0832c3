"""Fourth batch of cross-check plants: `setpoint analyze --json` and `setpoint simulate
--json` against references computed here without setpoint's code.

Sources of the reference values (nothing below imports setpoint):
- the equations of motion are written again by hand as SymPy expressions (the
  elastic pendulum's Euler–Lagrange equations derived on paper, see _spring_pendulum);
- equilibria: closed forms by hand, numpy.roots (tunnel diode's quintic) or
  scipy.optimize.brentq (the servo's transcendental speed equation);
- A, B, C, D: SymPy jacobians of those hand-written expressions at that equilibrium;
- eigenvalues: numpy; stability verdicts: by hand, confirmed on the eigenvalues;
- transfer functions: poles = eig(A) (every channel here is minimal, which the
  reference asserts), zeros = finite generalized eigenvalues of the Rosenbrock
  pencil [[A, b], [c, d]], gain from d or the first Markov parameter c A^k b, Bode
  gain G(0) = d − c A⁻¹ b; several channels also by hand in closed form;
- free evolution: scipy.linalg.expm(A t);
- trajectories: scipy solve_ivp DOP853 (rtol 1e-12, atol 1e-13), split at the input
  steps, the closed loop with a controller realized here (controllable canonical
  form of the [controller] transfer function).

Plant files: tests/plants/.  What they stress: a Lagrangian with a
state-dependent Rayleigh function and a state-dependent generalized force, 2×2 MIMO
with a feedthrough output nonlinear in states and both inputs; a repeated damped
complex pair with one Jordan chain (modes t·e^{σt}cos ωt); a triple real eigenvalue
with one Jordan chain (t²·e^{λt}) and a disturbance; complex zeros at known wn, ζ
(tuned absorber) with an unknown preload and a double zero at the origin; a quintic
with three equilibria and a guess picking the saddle; a transcendental equilibrium
and a closed loop whose second (unmeasured) output has feedthrough of the controlled
input.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from .test_sim_crosscheck import reference as _dop853  # noqa: E402
import scipy.linalg
import scipy.optimize
import sympy as sp

pytestmark = pytest.mark.slow      # every plant is analysed and simulated through the CLI

ROOT = Path(__file__).resolve().parents[1]
PLANTS = ROOT / "tests" / "plants"
TOL = ["--rtol", "1e-10", "--atol", "1e-12"]
RTOL = 1e-7          # linear quantities
SIM_REL = 2e-7       # trajectories, relative to each signal's size


def run_cli(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    return subprocess.run([sys.executable, "-m", "setpoint", *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=300)


def H(x):
    """step(): 1 from 0 on (docs/reference/model-format.md, simulation inputs)."""
    return 1.0 if x >= 0 else 0.0


def S(name):
    return sp.Symbol(name, real=True)


@dataclass
class Ref:
    """A plant written by hand: state derivatives and outputs as SymPy expressions."""
    name: str                                # the model's name
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    f: dict[str, sp.Expr]                    # state -> derivative
    h: dict[str, sp.Expr]                    # output -> expression
    eq: dict[str, float]                     # the equilibrium used (states, inputs, unknowns, ...)
    stability: str
    disturbances: list[str] = field(default_factory=list)
    equilibria: tuple[int, ...] = (1,)

    def sym(self, n):
        return S(n)

    def lin(self, wrt_in=None):
        ins = wrt_in if wrt_in is not None else self.inputs
        x = [S(n) for n in self.states]
        u = [S(n) for n in ins]
        F = sp.Matrix([self.f[n] for n in self.states])
        Hm = sp.Matrix([self.h[n] for n in self.outputs])
        sub = {S(k): v for k, v in self.eq.items()}
        sub.update({S(n): 0.0 for n in self.states if n not in self.eq})

        def num(M):
            return np.array(M.subs(sub).evalf(30).tolist(), dtype=float).reshape(M.shape)
        return (num(F.jacobian(x)), num(F.jacobian(u)) if u else np.zeros((len(x), 0)),
                num(Hm.jacobian(x)), num(Hm.jacobian(u)) if u else np.zeros((len(self.outputs), 0)))

    def y_bar(self):
        sub = {S(k): v for k, v in self.eq.items()}
        sub.update({S(n): 0.0 for n in self.states if n not in self.eq})
        return {n: float(self.h[n].subs(sub).evalf(30)) for n in self.outputs}

    def rhs(self, inputs: dict):
        """inputs: name -> python function of t (missing ones held at the equilibrium)."""
        x = [S(n) for n in self.states]
        names = self.inputs + self.disturbances
        u = [S(n) for n in names]
        f = sp.lambdify([x, u], [self.f[n] for n in self.states], "math")
        fns = [inputs.get(n, (lambda v: (lambda t: v))(self.eq[n])) for n in names]
        return lambda t, xx: f(list(xx), [g(t) for g in fns]), fns

    def outputs_of(self, X, t, fns):
        x = [S(n) for n in self.states]
        u = [S(n) for n in self.inputs + self.disturbances]
        h = sp.lambdify([x, u], [self.h[n] for n in self.outputs], "math")
        return {n: np.array([h(list(X[k]), [g(tt) for g in fns])[i] for k, tt in enumerate(t)])
                for i, n in enumerate(self.outputs)}


# --- the plants, by hand -------------------------------------------------------------

def _spring_pendulum():
    m, g, L0, w_r, zeta = 0.5, 9.81, 1.2, 6.0, 0.1
    k = m * w_r ** 2                        # 18
    c = 2 * zeta * math.sqrt(k * m)         # 0.6
    r, th, rd, thd, F, tau = map(S, ["r", "theta", "r'", "theta'", "F", "tau"])
    # On paper: T = m(r'² + r²θ'²)/2, V = k(r−L0)²/2 − m g r cosθ, R = c(r'² + r²θ'²)/2,
    # Q_r = F, Q_θ = τ cosθ.  Euler–Lagrange:
    #   m r'' − m r θ'² + k(r − L0) − m g cosθ + c r' = F
    #   m r² θ'' + 2 m r r' θ' + m g r sinθ + c r² θ' = τ cosθ
    f = {"r": rd, "theta": thd,
         "r'": (F - c * rd - k * (r - L0) + m * g * sp.cos(th)) / m + r * thd ** 2,
         "theta'": (tau * sp.cos(th) - m * g * r * sp.sin(th) - c * r ** 2 * thd
                    - 2 * m * r * rd * thd) / (m * r ** 2)}
    h = {"x_tip": r * sp.sin(th), "pull": k * (r - L0) - F * sp.cos(th) ** 2 + tau ** 2 / 10}
    # at rest: k(r − L0) = F + m g cosθ, τ cosθ = m g r sinθ
    th0, F0 = 0.5, 1.0
    r0 = L0 + (F0 + m * g * math.cos(th0)) / k
    eq = {"r": r0, "theta": th0, "F": F0, "tau": m * g * r0 * math.tan(th0)}
    return Ref("Elastic pendulum with drag", ["r", "theta", "r'", "theta'"], ["F", "tau"],
               ["x_tip", "pull"], f, h, eq, "asymptotically stable")


def _twin_resonators():
    m, k, c, kc = 2.0, 8.0, 0.8, 3.0
    q1, q2, d1, d2, u = map(S, ["q1", "q2", "q1'", "q2'", "u"])
    f = {"q1": d1, "q2": d2, "q1'": (u - c * d1 - k * q1) / m,
         "q2'": (kc * sp.sin(q1) - c * d2 - k * q2) / m}      # 2ζ wn m = c, wn² m = k
    h = {"y": q2, "z": d1 + q2}
    eq = {"q1": 4 / k, "q2": kc * math.sin(4 / k) / k, "u": 4.0}
    return Ref("Twin resonators", ["q1", "q2", "q1'", "q2'"], ["u"], ["y", "z"], f, h, eq,
               "asymptotically stable")


def _tank_cascade3():
    A, a = 0.5, 0.2
    h1, h2, h3, q, w = map(S, ["h1", "h2", "h3", "q", "w"])
    f = {"h1": (q - a * sp.sqrt(h1)) / A, "h2": (a * sp.sqrt(h1) + w - a * sp.sqrt(h2)) / A,
         "h3": (a * sp.sqrt(h2) - a * sp.sqrt(h3)) / A}
    h = {"out": a * sp.sqrt(h3), "level": h1 + h2 + h3}
    # h3 = 1 ⇒ a√h2 = a√h3 ⇒ h2 = 1, likewise h1 = 1, q = a
    eq = {"h1": 1.0, "h2": 1.0, "h3": 1.0, "q": a, "w": 0.0}
    return Ref("Three tanks", ["h1", "h2", "h3"], ["q"], ["out", "level"], f, h, eq,
               "asymptotically stable", disturbances=["w"])


def _absorber():
    m1, m2, k1, eps, c1, k2, c2, g = 1.0, 0.25, 40.0, 0.5, 0.5, 9.0, 0.3, 9.81
    x1, x2, v1, v2, F, G, P = map(S, ["x1", "x2", "x1'", "x2'", "F", "G", "P"])
    T = k2 * (x2 - x1) + c2 * (v2 - v1)
    f = {"x1": v1, "x2": v2, "x1'": (F + P - k1 * (x1 + eps * x1 ** 3) - c1 * v1 + T) / m1,
         "x2'": (G - T - m2 * g) / m2}
    h = {"y1": x1, "y2": k2 * (x2 - x1)}
    # at rest with F = G = 0: k2 (x2 − x1) = −m2 g, P = k1(x1 + ε x1³) + m2 g
    x10 = 0.2
    eq = {"x1": x10, "x2": x10 - m2 * g / k2, "F": 0.0, "G": 0.0,
          "P": k1 * (x10 + eps * x10 ** 3) + m2 * g}
    return Ref("Tuned absorber", ["x1", "x2", "x1'", "x2'"], ["F", "G"], ["y1", "y2"], f, h,
               eq, "asymptotically stable")


TD = [83.72, -226.31, 229.62, -103.79, 17.76, 0.0]   # Khalil Ex. 2.1, h(v), descending


def _tunnel_diode():
    C, L, R, u0 = 2.0, 5.0, 1.5, 1.2
    v, i, u = map(S, ["v", "i", "u"])
    hv = sum(cf * v ** (5 - n) for n, cf in enumerate(TD))
    f = {"v": (-hv + i) / C, "i": (-v - R * i + u) / L}
    h = {"y": i, "p": u * i}
    # i = (u − v)/R and h(v) = i: a quintic, three real roots (Khalil: v ≈ 0.063, 0.285, 0.884)
    roots = np.roots(np.polyadd(TD, [1 / R, -u0 / R]))
    real = sorted(float(z.real) for z in roots if abs(z.imag) < 1e-9)
    assert len(real) == 3
    v0 = min(real, key=lambda z: abs(z - 0.3))          # the guess v = 0.3
    eq = {"v": v0, "i": (u0 - v0) / R, "u": u0}
    return Ref("Tunnel diode", ["v", "i"], ["u"], ["y", "p"], f, h, eq, "unstable",
               equilibria=(1, 3))


SERVO = dict(J=0.02, b=0.01, Tc=0.3, ws=2.0, cf=0.0004, Kt=0.1, Ke=0.1, R=2.0, L=0.5)


def _servo_friction():
    p = SERVO
    w, i, V = map(S, ["w", "i", "V"])
    f = {"w": (p["Kt"] * i - p["b"] * w - p["Tc"] * sp.tanh(w / p["ws"]) - p["cf"] * w * sp.Abs(w)) / p["J"],
         "i": (V - p["R"] * i - p["Ke"] * w) / p["L"]}
    h = {"speed": w, "power": V * i}
    # i = (V − Ke w)/R; Kt i = b w + Tc tanh(w/ws) + cf w|w|: left side falls, right
    # side rises with w, one root, bracketed in [0, V/Ke]
    V0 = 12.0
    g = lambda s: (p["Kt"] * (V0 - p["Ke"] * s) / p["R"] - p["b"] * s
                   - p["Tc"] * math.tanh(s / p["ws"]) - p["cf"] * s * abs(s))
    w0 = scipy.optimize.brentq(g, 0.0, V0 / p["Ke"], xtol=1e-15, rtol=1e-15)
    eq = {"w": w0, "i": (V0 - p["Ke"] * w0) / p["R"], "V": V0}
    return Ref("Servo with friction", ["w", "i"], ["V"], ["speed", "power"], f, h, eq,
               "asymptotically stable")


CASES = {"spring_pendulum": _spring_pendulum, "twin_resonators": _twin_resonators,
         "tank_cascade3": _tank_cascade3, "absorber": _absorber,
         "tunnel_diode": _tunnel_diode, "servo_friction": _servo_friction}


# --- the CLI runs, two at a time --------------------------------------------------------

SIMS = {
    # name: (plant, extra arguments)
    "spring": ("spring_pendulum", ["--initial", "theta=0.6", "--initial", "r'=0.3",
                                   "--input", "F=1 + 0.5*step(t - 2)",
                                   "--input", "tau=4 + 0.3*sin(3*t)*step(t - 1)",
                                   "--t-final", "6", "--points", "31"]),
    "twin": ("twin_resonators", []),                         # the model's [simulation]
    "tank": ("tank_cascade3", ["--input", "q=0.2 + 0.1*step(t - 5) - 0.05*step(t - 20)",
                               "--input", "w=0.02*step(t - 10)", "--initial", "h2=1.5"]),
    "absorber": ("absorber", ["--input", "G=0.5*sin(4*t)", "--initial", "x1'=1",
                              "--points", "26"]),
    "diode": ("tunnel_diode", ["--initial", "v=0.29", "--t-final", "25", "--points", "51"]),
    "servo_cl": ("servo_friction", ["--closed-loop"]),
    "servo_lin": ("servo_friction", ["--closed-loop", "--linear", "--points", "31"]),
}


@pytest.fixture(scope="module")
def runs():
    pool = ThreadPoolExecutor(max_workers=2)
    futures = {}
    for n in CASES:
        futures[n] = pool.submit(run_cli, "analyze", PLANTS / f"{n}.toml", "--json")
    for key, (plant, extra) in SIMS.items():
        futures["sim:" + key] = pool.submit(run_cli, "simulate", PLANTS / f"{plant}.toml",
                                            "--json", *TOL, *extra)
    yield futures
    pool.shutdown(cancel_futures=True)


def _doc(runs, key):
    res = runs[key].result()
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    return json.loads(res.stdout)


# --- reference linear algebra ------------------------------------------------------------

def _c(z):
    assert isinstance(z, list) and len(z) == 2 and all(isinstance(v, float) for v in z), z
    return complex(*z)


def close_sets(got, want, tol):
    """Multisets of complex numbers equal within tol (relative to 1 + |z|)."""
    got, want = list(got), list(want)
    assert len(got) == len(want), (got, want)
    for w in want:
        k = min(range(len(got)), key=lambda j: abs(got[j] - w))
        assert abs(got[k] - w) <= tol * (1 + abs(w)), (got, want)
        got.pop(k)


def zeros_of(A, b, c, d):
    """Invariant zeros: finite generalized eigenvalues of [[A, b], [c, d]] − s [[I, 0], [0, 0]]."""
    n = A.shape[0]
    M = np.block([[A, b.reshape(n, 1)], [c.reshape(1, n), np.array([[d]])]])
    N = np.zeros((n + 1, n + 1))
    N[:n, :n] = np.eye(n)
    ev = scipy.linalg.eigvals(M, N)
    return [complex(z) for z in ev if np.isfinite(z) and abs(z) < 1e8]


def channel(A, b, c, d):
    """Poles, zeros, K0 and G(0) of one minimal SISO channel."""
    n = A.shape[0]
    poles = list(np.linalg.eigvals(A))
    zeros = zeros_of(A, b, c, d)
    if abs(d) > 1e-14:
        K0 = d
        assert len(zeros) == n
    else:
        k, v = 0, b.copy()
        while abs(c @ v) < 1e-12 * np.linalg.norm(c) * np.linalg.norm(v) * max(1, np.linalg.norm(A)) ** k:
            v, k = A @ v, k + 1
            assert k < n
        K0 = float(c @ v)
        assert len(zeros) == n - k - 1, (zeros, k)
    # minimal: no zero on a pole (else the reference would have to cancel)
    for z in zeros:
        assert min(abs(z - p) for p in poles) > 1e-3
    G0 = d - c @ np.linalg.solve(A, b) if min(abs(p) for p in poles) > 1e-9 else None
    return poles, zeros, K0, G0


def mode_matrix(doc, t):
    """e^{At} from the document's modes: Σ coefficient·t^power·e^{σt}·{1, cos ωt, sin ωt}."""
    n = len(doc["states"])
    E = np.zeros((n, n))
    for m in doc["modes"]:
        lam = _c(m["eigenvalue"])
        base = t ** m["power"] * math.exp(lam.real * t)
        trig = {"exp": 1.0, "cos": math.cos(abs(lam.imag) * t),
                "sin": math.sin(abs(lam.imag) * t)}[m["kind"]]
        E += base * trig * np.asarray(m["coefficient"], float)
    return E


def sorted_by_re_im(zs):
    return all((a.real, a.imag) <= (b.real + 1e-9, b.imag + 1e-9) or
               abs(a.real - b.real) < 1e-9 and a.imag <= b.imag + 1e-9
               for a, b in zip(zs, zs[1:]))


# --- the general check, per plant ------------------------------------------------------

@pytest.mark.parametrize("name", sorted(CASES))
def test_analysis_matches_reference(name, runs):
    ref = CASES[name]()
    doc = _doc(runs, name)
    # schema (docs/reference/json-output.md)
    for key in ("schema", "model", "states", "inputs", "outputs", "equilibrium", "free",
                "equilibria_found", "A", "B", "C", "D", "eigenvalues", "stability",
                "transfer_functions"):
        assert key in doc, key
    assert doc["schema"] == "setpoint.analysis/1" and doc["model"] == ref.name
    assert doc["states"] == ref.states and doc["inputs"] == ref.inputs
    assert doc["outputs"] == ref.outputs
    assert doc["free"] == []
    assert doc["equilibria_found"] in ref.equilibria
    # equilibrium: every state, input, unknown and disturbance
    for k, v in ref.eq.items():
        assert doc["equilibrium"][k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
    for n in ref.states:
        assert n in doc["equilibrium"] or n.endswith("'"), n
    # A, B, C, D
    A, B, C, D = ref.lin()
    for key, M in zip("ABCD", (A, B, C, D)):
        got = np.asarray(doc[key], float)
        assert got.shape == M.shape, key
        np.testing.assert_allclose(got, M, rtol=RTOL, atol=RTOL * (1 + np.abs(M).max()),
                                   err_msg=key)
    # eigenvalues: sorted, with multiplicities; the verdict
    eig = [_c(z) for z in doc["eigenvalues"]]
    assert sorted_by_re_im(eig), eig
    want = np.linalg.eigvals(A)
    close_sets(eig, want, 1e-5)          # defective (Jordan) eigenvalues: ~ε^(1/k) spread
    assert doc["stability"] == ref.stability
    assert (ref.stability == "asymptotically stable") == bool(max(want.real) < 0)
    assert (ref.stability == "unstable") == bool(max(want.real) > 0)
    # free evolution against expm
    for t in (0.3, 1.7, 4.0):
        np.testing.assert_allclose(mode_matrix(doc, t), scipy.linalg.expm(A * t),
                                   rtol=1e-6, atol=1e-7 * max(1, np.abs(scipy.linalg.expm(A * t)).max()),
                                   err_msg=f"e^(At) at t={t}")
    # transfer functions: one per (input, output) pair
    tfs = {(g["input"], g["output"]): g for g in doc["transfer_functions"]}
    assert len(doc["transfer_functions"]) == len(tfs) == len(ref.inputs) * len(ref.outputs)
    for j, u in enumerate(ref.inputs):
        for i, y in enumerate(ref.outputs):
            g = tfs[(u, y)]
            poles, zeros, K0, G0 = channel(A, B[:, j], C[i], D[i, j])
            gp, gz = [_c(z) for z in g["poles"]], [_c(z) for z in g["zeros"]]
            assert sorted_by_re_im(gp) and sorted_by_re_im(gz)
            close_sets(gp, poles, 1e-5)
            close_sets(gz, zeros, 1e-5)
            assert g["den"][0] == 1.0, "den is monic"
            assert g["gain"] == pytest.approx(K0, rel=1e-7)
            np.testing.assert_allclose(g["den"], np.real(np.poly(poles)), rtol=1e-6, atol=1e-9)
            np.testing.assert_allclose(g["num"], K0 * np.real(np.poly(zeros)) if zeros else [K0],
                                       rtol=1e-6, atol=1e-9 * max(1, abs(K0)))
            assert g["type"] == 0
            assert g["bode_gain"] == pytest.approx(G0, rel=1e-7, abs=1e-12)
            assert g["hidden_modes"] == []
            # Bode factors: every zero and pole as real (τ = −1/p) or complex (wn, ζ)
            for role, roots in (("zero", zeros), ("pole", poles)):
                facs = [fa for fa in g["bode_factors"] if fa["role"] == role]
                assert sum(fa["multiplicity"] * (2 if fa["kind"] == "complex" else 1)
                           for fa in facs) == len(roots)
                for fa in facs:
                    z = _c(fa["root"])
                    mult = sum(1 for r in roots if abs(r - z) < 1e-4 * (1 + abs(z)))
                    assert mult == fa["multiplicity"], (role, fa, roots)
                    if fa["kind"] == "complex":
                        assert z.imag > 0
                        assert fa["wn"] == pytest.approx(abs(z), rel=1e-9)
                        assert fa["zeta"] == pytest.approx(-z.real / abs(z), rel=1e-9, abs=1e-12)
                    elif fa["kind"] == "real":
                        assert fa["tau"] == pytest.approx(-1 / z.real, rel=1e-9)


# --- plant-specific claims, values by hand --------------------------------------------

def _factor(g, role, kind):
    return [fa for fa in g["bode_factors"] if fa["role"] == role and fa["kind"] == kind]


def test_spring_pendulum_feedthrough_and_drag(runs):
    doc = _doc(runs, "spring_pendulum")
    # D of pull = k(r − L0) − F cos²θ + τ²/10: [−cos²θ̄, τ̄/5], x_tip none
    ref = _spring_pendulum()
    tau0 = ref.eq["tau"]
    np.testing.assert_allclose(doc["D"], [[0, 0], [-math.cos(0.5) ** 2, tau0 / 5]], rtol=1e-12,
                               atol=1e-14)
    # drag c(r'² + r²θ'²)/2 with m = 0.5, c = 0.6: every eigenvalue has Re = −c/(2m) = −0.6
    for z in doc["eigenvalues"]:
        assert z[0] == pytest.approx(-0.6, rel=1e-9)
    # biproper pull channels: as many zeros as poles
    for g in doc["transfer_functions"]:
        if g["output"] == "pull":
            assert len(g["num"]) == len(g["den"]) == 5


def test_twin_resonators_jordan_pair(runs):
    doc = _doc(runs, "twin_resonators")
    lam = complex(-0.2, math.sqrt(4 - 0.04))           # wn = 2, ζ = 0.1, twice
    close_sets([_c(z) for z in doc["eigenvalues"]], [lam, lam, lam.conjugate(), lam.conjugate()],
               1e-7)
    kinds = sorted((m["power"], m["kind"]) for m in doc["modes"])
    assert kinds == [(0, "cos"), (0, "sin"), (1, "cos"), (1, "sin")]
    g = {t["output"]: t for t in doc["transfer_functions"]}
    # y/u = kc cos(q̄1)/m² / (s² + 0.4 s + 4)²  (by hand)
    K = 3 * math.cos(0.5) / 4
    assert g["y"]["num"] == pytest.approx([K], rel=1e-9)
    np.testing.assert_allclose(g["y"]["den"], np.polymul([1, 0.4, 4], [1, 0.4, 4]), rtol=1e-9)
    assert g["y"]["bode_gain"] == pytest.approx(K / 16, rel=1e-9)
    (pole,) = _factor(g["y"], "pole", "complex")
    assert pole["multiplicity"] == 2
    assert pole["wn"] == pytest.approx(2.0, rel=1e-7) and pole["zeta"] == pytest.approx(0.1, rel=1e-6)
    # z/u = [s(s² + 0.4 s + 4)/m + K]/(s² + 0.4 s + 4)²: zeros of s³ + 0.4 s² + 4 s + 2K
    close_sets([_c(z) for z in g["z"]["zeros"]], np.roots([1, 0.4, 4, 2 * K]), 1e-8)
    assert g["z"]["gain"] == pytest.approx(0.5, rel=1e-9)


def test_three_tanks_triple_pole_and_disturbance(runs):
    doc = _doc(runs, "tank_cascade3")
    kinds = sorted((m["power"], m["kind"]) for m in doc["modes"])
    assert kinds == [(0, "exp"), (1, "exp"), (2, "exp")]
    # by hand: each tank 2/(s + 0.2) resp. 0.2/(s + 0.2); out = 0.1 δh3
    g = {t["output"]: t for t in doc["transfer_functions"]}
    assert g["out"]["num"] == pytest.approx([0.008], rel=1e-9)
    np.testing.assert_allclose(g["out"]["den"], [1, 0.6, 0.12, 0.008], rtol=1e-9)
    assert g["out"]["bode_gain"] == pytest.approx(1.0, rel=1e-9)   # flow in = flow out
    (pole,) = _factor(g["out"], "pole", "real")
    assert pole["multiplicity"] == 3 and pole["tau"] == pytest.approx(5.0, rel=1e-7)
    # level = 2(s² + 0.6 s + 0.12)/(s + 0.2)³: wn = √0.12, ζ = 0.3/√0.12
    (zero,) = _factor(g["level"], "zero", "complex")
    assert zero["wn"] == pytest.approx(math.sqrt(0.12), rel=1e-9)
    assert zero["zeta"] == pytest.approx(0.3 / math.sqrt(0.12), rel=1e-9)
    assert g["level"]["bode_gain"] == pytest.approx(30.0, rel=1e-9)
    # disturbance w (into tank 2): out/w = 0.04/(s + 0.2)², tank 1 is hidden
    d = {t["output"]: t for t in doc["disturbance_transfer_functions"]}
    assert d["out"]["input"] == "w"
    assert d["out"]["num"] == pytest.approx([0.04], rel=1e-9)
    np.testing.assert_allclose(d["out"]["den"], [1, 0.4, 0.04], rtol=1e-9)
    close_sets([_c(z) for z in d["out"]["hidden_modes"]], [-0.2], 1e-7)
    # level/w = 2(s + 0.4)/(s + 0.2)²
    close_sets([_c(z) for z in d["level"]["zeros"]], [-0.4], 1e-9)
    assert d["level"]["bode_gain"] == pytest.approx(20.0, rel=1e-9)


def test_absorber_complex_zeros_and_origin_zeros(runs):
    doc = _doc(runs, "absorber")
    g = {(t["input"], t["output"]): t for t in doc["transfer_functions"]}
    # y1/F = (m2 s² + c2 s + k2)/Δ: the absorber's own wn = √(k2/m2) = 6, ζ = c2/(2√(k2 m2)) = 0.1
    (z,) = _factor(g[("F", "y1")], "zero", "complex")
    assert z["wn"] == pytest.approx(6.0, rel=1e-9) and z["zeta"] == pytest.approx(0.1, rel=1e-9)
    # y2/G = k2 (m1 s² + c1 s + k1')/Δ with k1' = k1 (1 + 3 ε x̄1²) = 42.4
    (z,) = _factor(g[("G", "y2")], "zero", "complex")
    assert z["wn"] == pytest.approx(math.sqrt(42.4), rel=1e-9)
    assert z["zeta"] == pytest.approx(0.5 / (2 * math.sqrt(42.4)), rel=1e-9)
    # y2/F = −k2 m2 s²/Δ: a double zero at the origin, G(0) = 0, Bode form μ s² with
    # μ = −k2 m2/Δ(0) = −m2/k1' (Δ(0) = k1' k2)
    t = g[("F", "y2")]
    assert t["bode_gain"] == 0.0 and t["type"] == 0
    assert t["bode_form"]["h"] == -2
    assert t["bode_form"]["gain"] == pytest.approx(-0.25 / 42.4, rel=1e-9)
    (z,) = _factor(t, "zero", "origin")
    assert z["multiplicity"] == 2
    # y1/G = (c2 s + k2)/Δ: one real zero at −k2/c2 = −30, K0 = c2/(m1 m2)
    (z,) = _factor(g[("G", "y1")], "zero", "real")
    assert z["tau"] == pytest.approx(0.3 / 9, rel=1e-9)
    assert g[("G", "y1")]["gain"] == pytest.approx(1.2, rel=1e-9)


def test_tunnel_diode_guess_picks_the_saddle(runs):
    doc = _doc(runs, "tunnel_diode")
    roots = np.roots(np.polyadd(TD, [1 / 1.5, -1.2 / 1.5]))
    real = sorted(float(z.real) for z in roots if abs(z.imag) < 1e-9)
    assert doc["equilibrium"]["v"] == pytest.approx(real[1], rel=1e-9)
    if doc["equilibria_found"] == 3:
        assert sorted(e["v"] for e in doc["equilibria"]) == pytest.approx(real, rel=1e-9)
    # a saddle: one eigenvalue each side
    ev = sorted(z[0] for z in doc["eigenvalues"])
    assert ev[0] < 0 < ev[1] and all(z[1] == 0 for z in doc["eigenvalues"])
    # p = u·i: D = ī
    g = {t["output"]: t for t in doc["transfer_functions"]}
    assert doc["D"] == [[0.0], [pytest.approx((1.2 - real[1]) / 1.5, rel=1e-12)]]
    assert g["p"]["gain"] == pytest.approx((1.2 - real[1]) / 1.5, rel=1e-9)
    # i/u = (C s + h'(v̄))/((C s + h'(v̄))(L s + R) + 1): zero at −h'(v̄)/C, in the right
    # half plane on the negative-resistance branch (h' < 0): non-minimum phase
    hp = np.polyval(np.polyder(TD), real[1])
    assert hp < 0
    close_sets([_c(z) for z in g["y"]["zeros"]], [-hp / 2.0], 1e-9)
    assert g["y"]["minimum_phase"] is False


def test_servo_numeric_equilibrium(runs):
    doc = _doc(runs, "servo_friction")
    assert doc["equilibrium_method"] == "numeric"


# --- simulate --json against solve_ivp ----------------------------------------------------

def reference(rhs, x0, t, breaks=()):
    """The simulation cross-check's DOP853 reference (segments between input steps, left
    limits inside them), at tighter tolerances."""
    return _dop853(rhs, x0, t, breaks, rtol=1e-12, atol=1e-13)


def assert_close(actual, expected, what):
    a, e = np.asarray(actual, float), np.asarray(expected, float)
    assert a.shape == e.shape, f"{what}: shape {a.shape} != {e.shape}"
    scale = max(float(np.max(np.abs(e))), 1e-3)
    err = float(np.max(np.abs(a - e))) / scale
    assert err < SIM_REL, f"{what}: relative error {err:.2e}"


def check_run(doc, ref, X, t, fns, closed_loop=False):
    assert doc["schema"] == "setpoint.simulation/1" and doc["ok"] is True
    assert doc["model"] == ref.name and doc["closed_loop"] is closed_loop
    np.testing.assert_allclose(doc["t"], t, rtol=0, atol=1e-12)
    assert list(doc["states"])[:len(ref.states)] == ref.states
    for k, n in enumerate(ref.states):
        assert_close(doc["states"][n], X[:, k], n)
    for n, g in zip(ref.inputs, fns):
        assert_close(doc["inputs"][n], [g(tt) for tt in t], n)
    Y = ref.outputs_of(X, t, fns)
    for n in ref.outputs:
        assert_close(doc["outputs"][n], Y[n], n)


def _x0(ref, **given):
    return [given.get(n, ref.eq.get(n, 0.0)) for n in ref.states]


def test_simulate_spring_pendulum(runs):
    ref = _spring_pendulum()
    fns = {"F": lambda t: 1 + 0.5 * H(t - 2),
           "tau": lambda t: 4 + 0.3 * math.sin(3 * t) * H(t - 1)}
    rhs, fl = ref.rhs(fns)
    t = np.linspace(0, 6, 31)
    X = reference(rhs, _x0(ref, theta=0.6, **{"r'": 0.3}), t, breaks=(1, 2))
    check_run(_doc(runs, "sim:spring"), ref, X, t, fl)


def test_simulate_twin_from_the_model_file(runs):
    # [simulation]: t_final 10, 101 points, q1 = 0.2 by name (the rest at the operating
    # point), u = 4 + 2 step(t − 3)
    ref = _twin_resonators()
    fns = {"u": lambda t: 4 + 2 * H(t - 3)}
    rhs, fl = ref.rhs(fns)
    t = np.linspace(0, 10, 101)
    X = reference(rhs, _x0(ref, q1=0.2), t, breaks=(3,))
    check_run(_doc(runs, "sim:twin"), ref, X, t, fl)


def test_simulate_tanks_with_a_disturbance_input(runs):
    ref = _tank_cascade3()
    fns = {"q": lambda t: 0.2 + 0.1 * H(t - 5) - 0.05 * H(t - 20),
           "w": lambda t: 0.02 * H(t - 10)}
    rhs, fl = ref.rhs(fns)
    t = np.linspace(0, 40, 81)
    X = reference(rhs, _x0(ref, h2=1.5), t, breaks=(5, 10, 20))
    doc = _doc(runs, "sim:tank")
    check_run(doc, ref, X, t, fl)
    if "w" in doc["inputs"]:         # a disturbance given with --input (not required)
        assert_close(doc["inputs"]["w"], [fl[1](tt) for tt in t], "w")


def test_simulate_absorber_with_the_unknown_preload(runs):
    ref = _absorber()
    fns = {"G": lambda t: 0.5 * math.sin(4 * t)}
    ref.f = {k: v.subs(S("P"), ref.eq["P"]) for k, v in ref.f.items()}   # P from the operating point
    rhs, fl = ref.rhs(fns)
    t = np.linspace(0, 5, 26)
    X = reference(rhs, _x0(ref, **{"x1'": 1.0}), t)
    check_run(_doc(runs, "sim:absorber"), ref, X, t, fl)


def test_simulate_tunnel_diode_leaves_the_saddle(runs):
    ref = _tunnel_diode()
    rhs, fl = ref.rhs({})
    t = np.linspace(0, 25, 51)
    X = reference(rhs, _x0(ref, v=0.29), t)
    doc = _doc(runs, "sim:diode")
    check_run(doc, ref, X, t, fl)
    # v = 0.29 > v̄2: it goes to the upper stable equilibrium (Khalil's Q3, v ≈ 0.884)
    assert doc["states"]["v"][-1] == pytest.approx(0.884, abs=2e-3)


def _servo_closed_loop(linear: bool):
    """C(s) = 0.8(1 + 0.5 s)/(s(1 + 0.05 s)) = (8 s + 16)/(s² + 20 s), controllable
    canonical form; e = r − δspeed, r = 5 (requirements.reference) from t = 0, the
    plant and the controller start at the operating point and at 0."""
    ref = _servo_friction()
    wbar, ibar, Vbar = ref.eq["w"], ref.eq["i"], ref.eq["V"]
    A, B, C, D = ref.lin()
    x = [S("w"), S("i")]
    f = sp.lambdify([x, [S("V")]], [ref.f["w"], ref.f["i"]], "math")

    def rhs(t, z):
        w, i, c1, c2 = z
        e = 5.0 - (w - wbar)
        V = Vbar + 16 * c1 + 8 * c2
        if linear:
            dx = A @ np.array([w - wbar, i - ibar]) + B[:, 0] * (V - Vbar)
        else:
            dx = f([w, i], [V])
        return [dx[0], dx[1], c2, -20 * c2 + e]
    return ref, rhs, (A, B, C, D)


@pytest.mark.parametrize("linear", [False, True])
def test_simulate_servo_closed_loop(runs, linear):
    ref, rhs, (A, B, C, D) = _servo_closed_loop(linear)
    doc = _doc(runs, "sim:servo_lin" if linear else "sim:servo_cl")
    t = np.linspace(0, 3, 31 if linear else 61)
    Z = reference(rhs, [ref.eq["w"], ref.eq["i"], 0, 0], t)
    X = Z[:, :2]
    V = ref.eq["V"] + 16 * Z[:, 2] + 8 * Z[:, 3]
    assert doc["closed_loop"] is True and doc["reference"] == 5.0
    np.testing.assert_allclose(doc["t"], t, rtol=0, atol=1e-12)
    assert_close(doc["states"]["w"], X[:, 0], "w")
    assert_close(doc["states"]["i"], X[:, 1], "i")
    assert_close(doc["inputs"]["V"], V, "V")
    assert_close(doc["outputs"]["speed"], X[:, 0], "speed")
    if linear:     # ȳ + C δx + D δu
        ybar = ref.y_bar()["power"]
        power = ybar + (X - [ref.eq["w"], ref.eq["i"]]) @ C[1] + D[1, 0] * (V - ref.eq["V"])
    else:          # the unmeasured output has feedthrough of the controlled input: V·i
        power = V * X[:, 1]
    assert_close(doc["outputs"]["power"], power, "power")


def test_a_measured_output_with_feedthrough_is_still_refused(tmp_path):
    # the other side of the servo run above: when the controller *measures* the output
    # that depends on the controlled input (power = V·i), δu = C(s)(r − δy(u)) is an
    # algebraic loop and the closed loop is refused with the output named
    text = (PLANTS / "servo_friction.toml").read_text().replace(
        'outputs = ["speed = w", "power = V*i"]', 'outputs = ["power = V*i", "speed = w"]')
    assert 'outputs = ["power = V*i"' in text
    path = tmp_path / "servo_power_loop.toml"
    path.write_text(text)
    res = run_cli("simulate", path, "--json", "--closed-loop", "--points", "5")
    assert res.returncode != 0 and "Traceback" not in res.stderr
    assert "algebraic loop" in res.stderr and "'power'" in res.stderr
    assert res.stdout == ""
