"""Stabilizing an unstable plant (exam item 2b): an inner loop C_i(s) on the
measured output, or observer-based state feedback with integral action.

Inner loop: δu = v − C_i(s)·δy.  First a lead/PD C_i = k(1 + s/a)/(1 + s/(10a))
searched to put every inner pole left of −σ (σ = the largest unstable pole:
its mirror image), which is what a student does on the root locus; when no
such lead exists (e.g. an unstable pole with a right-half-plane zero) the
observer-based compensator of a minimal realization, C_i = K(sI − A + BK + LC)⁻¹L
with K, L from Riccati equations, which stabilizes any minimal plant.

State feedback: the whole plant (every measured output, so hidden modes such
as the cart–pole's cart are observed), an integrator on the tracking error
ξ̇ = r − δy, δu = −K x̂ − k_i ξ from an LQR on the augmented system, and a
Luenberger/Kalman observer x̂̇ = A x̂ + B δu + L(δy_m − C x̂).  Two numbers
(control and observer weights) are left to the refinement.
"""

from __future__ import annotations

import math

import numpy as np

from ..controller import Controller, controller_states
from ..lti import StateSpace
from ..errors import DesignError
from ..steps import Step
from ..lti import TransferFunction


def _abscissa(G: TransferFunction, Ci: TransferFunction) -> float:
    r = np.roots(np.polyadd(np.polymul(G.den, Ci.den), np.polymul(G.num, Ci.num)))
    return float(np.max(r.real)) if r.size else -math.inf


def _lead(k, a) -> TransferFunction:
    return TransferFunction(np.array([k / a, k]), np.array([1.0 / (10 * a), 1.0]))


def _lqr(A, B, Q, R):
    from scipy.linalg import solve_continuous_are
    P = solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def observer_compensator(G: TransferFunction, weight: float = 1e-2) -> TransferFunction:
    """C_i(s) = K (sI − A + BK + LC)⁻¹ L on the controllable canonical realization."""
    from ..lti.transfer_function import canonical_realization
    A, B, C, D = canonical_realization(G.num, G.den)
    n = A.shape[0]
    K = _lqr(A, B, weight * C.T @ C + 1e-6 * np.eye(n), np.eye(1))
    L = _lqr(A.T, C.T, weight * B @ B.T + 1e-6 * np.eye(n), np.eye(1)).T
    Ak = A - B @ K - L @ C + L @ D @ K
    # transfer K (sI − Ak)^{-1} L via det identities
    den = np.real(np.poly(Ak))
    num = np.real(np.poly(Ak - L @ K)) - den
    return TransferFunction(num, den)


def inner_loop(G: TransferFunction) -> tuple[TransferFunction, TransferFunction, list[Step]]:
    from scipy.optimize import minimize

    unstable = [p for p in G.poles if p.real > 1e-9 or (abs(p.real) <= 1e-9 and p != 0)]
    if not unstable:
        raise DesignError("the plant needs no inner loop")
    sigma = max(abs(p) for p in unstable)
    best = None
    for sign in (1.0, -1.0):
        for a0 in (sigma / 2, sigma, 2 * sigma):
            def f(x, sign=sign):
                k, a = sign * math.exp(x[0]), math.exp(x[1])
                ab = _abscissa(G, _lead(k, a))
                return max(ab + sigma, 0.0) + 1e-3 * x[0] ** 2 / 100 + (10 if ab >= 0 else 0)
            k0 = sigma ** 2 / max(abs(G.bode_gain), 1e-12) * 2
            r = minimize(f, [math.log(k0), math.log(a0)], method="Nelder-Mead",
                         options={"maxfev": 300, "xatol": 1e-4, "fatol": 1e-6})
            k, a = sign * math.exp(r.x[0]), math.exp(r.x[1])
            ab = _abscissa(G, _lead(k, a))
            if best is None or ab < best[0]:
                best = (ab, _lead(k, a))
    if best[0] < -0.2 * sigma:
        Ci = best[1]
        how = (f"a lead in the feedback path, C_i(s) = k(1 + s/a)/(1 + s/(10a)), with k and a "
               f"chosen on the root locus so every inner pole lies left of Re s = {best[0]:.4g} "
               f"(the unstable pole {sigma:.4g} mirrored into the left half plane)")
    else:
        Ci = observer_compensator(G)
        ab = _abscissa(G, Ci)
        if ab >= 0:
            raise DesignError("no inner loop stabilizes the plant",
                              hint="the plant may not be stabilizable from this output")
        how = ("no lead stabilizes it, so C_i is the observer-based compensator "
               "K(sI − A + BK + LC)⁻¹L of a minimal realization (K, L from Riccati equations)")
    Gi = G.feedback(Ci).minreal()
    text = (f"G(s) has unstable pole(s) {', '.join(f'{p:.4g}' for p in unstable)}: the inner loop "
            f"uses {how}. G_i = G/(1 + C_i G) has poles "
            + ", ".join(f"{p:.4g}" for p in Gi.poles) + " and zeros "
            + (", ".join(f"{z:.4g}" for z in Gi.zeros) or "none") + ".")
    return Ci, Gi, [Step.of("Inner stabilizing loop C_i(s) (exam 2b)", text)]


class StateFeedback:
    """Builder x = (log ρ_c, log ρ_o) → Controller from [r; δy_m] to δu."""

    def __init__(self, plant, tracking: bool, speed: float):
        self.plant, self.tracking = plant, tracking
        self.g = g = plant.subsystem(inputs=plant.inputs[:1])   # the manipulated input alone
        A, B, C = g.A, g.B, g.C
        n = A.shape[0]
        c = C[:1]                                                 # the controlled output
        if tracking:
            self.Aa = np.block([[A, np.zeros((n, 1))], [-c, np.zeros((1, 1))]])
            self.Ba = np.vstack([B, [[0.0]]])
        else:
            self.Aa, self.Ba = A, B
        self.c = c
        # Scale so the weights are dimensionless around the target speed.
        self.speed = speed
        self.x0 = (0.0, math.log(100.0))
        self._check()

    def _check(self):
        A, B, C = self.g.A, self.g.B, self.g.C
        n = A.shape[0]
        for lam in np.linalg.eigvals(A):
            if lam.real >= -1e-9:
                M = np.hstack([lam * np.eye(n) - A, B])
                if np.linalg.matrix_rank(M, 1e-8) < n:
                    raise DesignError(f"the mode at {lam:.4g} is not controllable from the input",
                                      hint="no controller can move it")
                O = np.vstack([lam * np.eye(n) - A, C])
                if np.linalg.matrix_rank(O, 1e-8) < n:
                    raise DesignError(
                        f"the mode at {lam:.4g} cannot be seen from the measured outputs "
                        f"{', '.join(self.plant.outputs)}: no controller on these outputs is "
                        f"internally stable", hint="add an output that measures it "
                        "(e.g. the cart position of a cart-pole) to [model] outputs")

    def gains(self, x):
        rc, ro = math.exp(x[0]), math.exp(x[1])
        Aa, Ba = self.Aa, self.Ba
        na = Aa.shape[0]
        n = self.plant.n
        w = self.speed
        Q = 1e-8 * np.eye(na)
        # every measured output is weighted (the cart position of a cart-pole too):
        # weighting only the controlled one leaves the others' modes nearly uncontrolled
        Cm = self.g.C
        Q[:n, :n] += rc * (self.c.T @ self.c + 0.1 * Cm.T @ Cm)
        if self.tracking:
            Q[n, n] += rc * w ** 2
        K = _lqr(Aa, Ba, Q, np.eye(1))
        A, B, C = self.g.A, self.g.B, self.g.C
        V = np.eye(C.shape[0])
        W = ro * rc * (B @ B.T) + 1e-8 * np.eye(n)
        L = _lqr(A.T, C.T, W, V).T
        return K, L

    def __call__(self, x) -> Controller:
        K, L = self.gains(x)
        A, B, C, D = self.g.A, self.g.B, self.g.C, self.g.D
        n, p = A.shape[0], C.shape[0]
        Kx = K[:, :n]
        # x̂' = A x̂ + B u + L(y − C x̂ − D u), u = −Kx x̂ − ki ξ
        if self.tracking:
            ki = K[:, n:]
            Ak = np.block([[A - L @ C - (B - L @ D) @ Kx, -(B - L @ D) @ ki],
                           [np.zeros((1, n)), np.zeros((1, 1))]])
            Bk = np.block([[np.zeros((n, 1)), L], [np.ones((1, 1)), -np.eye(p)[[0]]]])
            Ck = np.hstack([-Kx, -ki])
        else:
            Ak = A - L @ C - (B - L @ D) @ Kx
            Bk = np.hstack([np.zeros((n, 1)), L])
            Ck = -Kx
        Dk = np.zeros((1, 1 + p))
        return Controller(StateSpace(Ak, Bk, Ck, Dk, ("r",) + tuple(self.plant.outputs),
                                     self.g.inputs, controller_states(Ak.shape[0])),
                          "state-feedback")
