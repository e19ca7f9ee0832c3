"""The studio's one door to the linear layer and the verification.

Every number the page shows comes from here, and everything here is a call of
the library functions ``setpoint design`` itself uses: the loop is closed with
design.closed_loop.close (``loop`` here), the margins are closed_loop.margins (the lti
package's on the loop broken at the plant input), the linear and the nonlinear
steps are design.verify's linear_check / Nonlinear.check (the compiled
closed-loop simulation), the largest step is verify.max_step and the saved
document is workflow.design_controller's.  C(s) is an lti.TransferFunction, a
C(s) after a state feedback is lti.series.  When the linear layer moves, this
module is the one to change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import lti
from ..controller import Controller, inner_outer, unity
from ..design import closed_loop as loop, verify
from ..errors import DesignError, ModelError
from ..lti import TransferFunction

LOCUS_SPAN = 3.0          # the root locus from 10^-3 to 10^3 times the current gain
LOCUS_POINTS = 241
BODE_POINTS = 600


@dataclass(frozen=True)
class Shaped:
    """C(s) = gain·Π(s − zᵢ)/Π(s − pⱼ), the part of the controller the user edits;
    each complex root is listed with its conjugate."""

    zeros: tuple[complex, ...]
    poles: tuple[complex, ...]
    gain: float

    @staticmethod
    def of(tf: TransferFunction) -> "Shaped":
        return Shaped(tuple(tf.zeros), tuple(tf.poles), float(tf.gain))

    @staticmethod
    def unit() -> "Shaped":
        return Shaped((), (), 1.0)

    def tf(self) -> TransferFunction:
        return TransferFunction.zpk(self.zeros, self.poles, self.gain)

    def scaled(self, k: float) -> "Shaped":
        return Shaped(self.zeros, self.poles, self.gain * k)


def _series(shaped: Shaped, K0: Controller) -> Controller:
    """δu = C(s)·(K0(s)·[r; δy]): the edited C(s) after a fixed controller (state feedback)."""
    u = K0.outputs[0]
    after = lti.TransferFunction(shaped.tf().num, shaped.tf().den, input=u, output=u)
    return Controller(lti.series(K0.system, after.to_state_space()), K0.structure)


class Loop:
    """One model's loop: the plant, the requirements' specifications and the fixed part
    of the controller, from a first check (or design) as ``setpoint design`` makes it."""

    def __init__(self, model, analysis, start):
        self.model, self.analysis, self.start_design = model, analysis, start
        self.plant, self.specs = start.plant, start.specs
        self.output, self.input = start.output, start.input
        lin = analysis.linear
        self.ybar = float(lin.y_bar[list(lin.outputs).index(self.output)])
        self.tracking = self.specs.tracking
        self.disturbance = None if self.tracking else lin.disturbances[0]
        self.amplitude = float(start.nonlinear.amplitude)
        self._locus = None         # (roots, gain, locus) of the last root locus
        self._full = None          # the whole analysis, for a report
        if start.structure == "unity" and start.C is not None:
            self.kind, self.start = "unity", Shaped.of(start.C)
        elif start.structure == "inner-outer" and start.C is not None:
            self.kind, self.start = "inner-outer", Shaped.of(start.C)
        else:           # state feedback, or a state space: a C(s) after it, 1 to begin with
            self.kind, self.start = "series", Shaped.unit()

    @staticmethod
    def open(path: str) -> "Loop":
        """The model's [controller] checked, else the automatic design (no largest-step
        search: the page asks for it)."""
        from ..controller import from_model
        from ..design.designer import analysis_for_design, design
        from ..workflow import load_model
        model = load_model(path)
        analysis = analysis_for_design(model)
        spec = model.sections.controller
        K = (from_model(model, analysis.op.parameter_values)
             if spec is not None and spec.transfer_function is not None else None)
        if K is not None and getattr(K, "sample_time", None) is not None:
            raise ModelError("the model's [controller] is written in z: the studio shapes a "
                             "continuous C(s)", file=model.source,
                             hint="start the studio on a copy without the [controller] "
                                  "section, or with the controller written in s")
        start = design(analysis, controller=K, verify_nonlinear=False)
        if getattr(start, "hardware", None) is not None:
            # setpoint design verified the loop sampled, delayed or limited: the studio's
            # continuous figures would not be its figures
            raise ModelError("the model's hardware keys (sample_time, delay, [actuator], "
                             "[sensor]) make setpoint design verify the sampled or limited "
                             "loop, which the studio does not show: it shapes the continuous "
                             "loop", file=model.source,
                             hint="start the studio on a copy without those keys; check the "
                                  "result with setpoint design MODEL --controller \"C(s)\"")
        return Loop(model, analysis, start)

    # ------------------------------------------------------------ the controller
    def controller(self, shaped: Shaped) -> Controller:
        tf = shaped.tf()
        if self.kind == "unity":
            return unity(tf.num, tf.den, self.output, self.input)
        if self.kind == "inner-outer":
            Ci = self.start_design.Ci
            return inner_outer(tf.num, tf.den, Ci.num, Ci.den, self.output, self.input)
        return _series(shaped, self.start_design.controller)

    def inner(self) -> TransferFunction | None:
        return self.start_design.Ci if self.kind == "inner-outer" else None

    # ------------------------------------------------------------ linear views
    def views(self, shaped: Shaped) -> dict:
        """The loop's views: Bode of L(jω), margins, closed-loop poles, root locus."""
        K = self.controller(shaped)
        m = loop.margins(self.plant, K)
        w = loop.frequency_grid(self.plant, K, BODE_POINTS)
        L = loop.loop_response(self.plant, K, w)
        cl = loop.close(self.plant, K)
        return {"margins": m.to_json(), "bode": _bode(w, L),
                "closed_loop_poles": _roots(cl.poles),
                "stable": bool(cl.spectral_abscissa() < -1e-9),
                "locus": self.locus(shaped), "bandwidth": self._bandwidth(m)}

    def steps(self, shaped: Shaped, amplitude: float) -> dict:
        """The step (of the reference, or of the disturbance for a regulation) on the
        linear and on the nonlinear closed loop, judged as the verification judges."""
        K = self.controller(shaped)
        cl = loop.close(self.plant, K)
        lin = self._linear_check(K, cl, amplitude)
        if cl.spectral_abscissa() >= 0:
            return {"linear": None if lin is None else self._check(lin),
                    "nonlinear": _not_run(cl)}
        nl = self._nonlinear(K)
        if self.tracking:
            c = nl.check(amplitude)
        else:
            c = nl.check(amplitude, disturbance=self.disturbance, kind="disturbance")
        return {"linear": None if lin is None else self._check(lin),
                "nonlinear": self._check(c)}

    def _linear_check(self, K, cl, amplitude: float):
        if self.tracking:
            return verify.linear_check(self.plant, K, self.specs, amplitude)[0]
        if len(cl.inputs) <= 1 or cl.spectral_abscissa() >= -1e-9:
            return None
        return verify.linear_disturbance_check(cl, self.specs, amplitude)

    def _bandwidth(self, m) -> dict | None:
        bound = self.specs.limits.max_bandwidth
        if bound is None:
            return None
        return {"bound": bound, "crossover": _finite(m.highest_crossover),
                "holds": not (m.highest_crossover > bound)}

    def locus(self, shaped: Shaped) -> dict:
        """Closed-loop poles for the gain times 10^-3 … 10^3, each with its factor (relative
        to ``shaped.gain``).  A change of the gain alone keeps the locus: the last one is
        reused with its factors rescaled (a drag of the gain costs no eigenvalues)."""
        key = (shaped.zeros, shaped.poles)
        if self._locus is not None and self._locus[0] == key:
            r = self._locus[1] / shaped.gain
            if 0.1 < r < 10:             # the current gain still well inside the range
                return {**self._locus[2], "factor": self._locus[2]["factor"] * r}
        loc = self._locus_of(shaped)
        self._locus = (key, shaped.gain, loc)
        return loc

    def _locus_of(self, shaped: Shaped) -> dict:
        factors = np.logspace(-LOCUS_SPAN, LOCUS_SPAN, LOCUS_POINTS)
        A1 = loop.close(self.plant, self.controller(shaped)).A
        A2 = loop.close(self.plant, self.controller(shaped.scaled(2.0))).A
        Ah = loop.close(self.plant, self.controller(shaped.scaled(0.5))).A
        dA = A2 - A1
        # the closed-loop A is affine in the gain when the plant has no feedthrough
        # (the loop's algebraic part does not depend on it): eigenvalues of A1 + (k−1)·dA
        affine = np.allclose(A1 - 0.5 * dA, Ah, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(A1).max()))
        n = A1.shape[0]
        if affine:           # one batched eigenvalue call for every gain
            As = A1[None] + (factors - 1.0)[:, None, None] * dA[None]
        else:
            As = np.array([loop.close(self.plant, self.controller(shaped.scaled(k))).A
                           for k in factors]).reshape(factors.size, n, n)
        p = np.linalg.eigvals(As) if n else np.zeros((factors.size, 0), complex)
        return {"re": p.real.ravel(), "im": p.imag.ravel(), "factor": np.repeat(factors, n)}

    # ------------------------------------------------------------ nonlinear
    def _nonlinear(self, K: Controller) -> verify.Nonlinear:
        return verify.Nonlinear(self.analysis.op, K, self.specs, self.output, self.input,
                                self.ybar)

    def largest_step(self, shaped: Shaped, amplitude: float) -> dict:
        K = self.controller(shaped)
        cl = loop.close(self.plant, K)
        if cl.spectral_abscissa() >= 0:      # no step meets: no runs (see _not_run)
            return {"amplitude": 0.0, "failing": amplitude, "bound": None,
                    "reason": _not_run(cl)["skipped"], "runs": 0}
        nl = self._nonlinear(K)
        if self.tracking:
            s = verify.max_step(nl, amplitude, self.specs.limits.max_step, self.model)
        else:
            s = verify.max_step(nl, amplitude, None, self.model, disturbance=self.disturbance)
        return {"amplitude": s.amplitude, "failing": s.failing, "bound": s.bound,
                "reason": s.reason, "runs": s.runs}

    def _check(self, c: verify.Check) -> dict:
        reqs = verify.requirements_judged(c.figures, self.specs, tracking=self.tracking, ok=c.ok,
                                          message=c.message)
        return {**c.to_json(), "kind": c.kind,
                "requirements": [{"name": r.name, "holds": r.holds, "failure": r.failure}
                                 for r in reqs],
                "t": _list(c.t), "y": _list(c.y), "u": _list(c.u)}

    # ------------------------------------------------------------ the whole check
    def design(self, shaped: Shaped):
        """The controller checked as ``setpoint design --controller`` checks it."""
        from ..workflow import design_controller
        return design_controller(self.analysis, controller=self.controller(shaped))

    def report_design(self, shaped: Shaped):
        """As design(), on the whole analysis (the report writes the free evolution up
        too, which the designer's stages leave out): computed once, on first use."""
        from ..workflow import analyze, design_controller
        if self._full is None:
            self._full = analyze(self.model)
        return design_controller(self._full, controller=self.controller(shaped))

    def requirements(self) -> dict:
        sp_ = self.specs
        return {"settling_time": sp_.settling_time, "overshoot": sp_.overshoot,
                "band": sp_.band, "max_control": sp_.limits.max_control,
                "max_bandwidth": sp_.limits.max_bandwidth, "tracking": sp_.tracking}


def _not_run(cl) -> dict:
    """The nonlinear step left out: the linearization of the closed loop at the
    operating point has a pole with Re ≥ 0, so (Lyapunov's indirect method) the
    nonlinear loop's equilibrium is not asymptotically stable either, and its run
    would only grow until the integrator gives up (5 million steps: 10-20 s on the
    ROV, 50 s with 24 integrators in C(s), with the page waiting; the largest-step
    search ran two).  ``setpoint design`` runs it and reports the failure."""
    p = max(np.asarray(cl.poles, complex), key=lambda z: z.real)
    return {"skipped": f"not run: the linear closed loop is unstable (pole at {p:.4g}), so "
                       "the nonlinear one is unstable at the operating point too",
            "meets": False, "kind": "nonlinear", "requirements": [],
            "t": np.zeros(0), "y": np.zeros(0), "u": np.zeros(0)}


def _finite(v) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


def _list(a) -> np.ndarray:
    """A sampled signal, as doubles (the server sends arrays as binary: NaN marks a gap)."""
    return np.zeros(0) if a is None else np.asarray(a, float)


def _roots(r) -> list[list[float]]:
    return [[float(z.real), float(z.imag)] for z in np.asarray(r, complex)]


def _bode(w, L) -> dict:
    if not np.all(np.isfinite(L)) or np.any(L == 0):
        raise DesignError("the loop's frequency response is zero or not finite on the grid",
                          hint="move the pole or zero off the imaginary axis")
    return {"w": np.asarray(w, float), "mag_db": 20 * np.log10(np.abs(L)),
            "phase_deg": np.degrees(np.unwrap(np.angle(L))), "re": L.real, "im": L.imag}
