"""The one numeric SISO transfer function: coefficients (descending powers, monic
denominator), its zeros, poles, zero-pole-gain gain K0, type, Bode gain and Bode
factors (1 + τs), (1 + 2ζs/ωn + s²/ωn²), s — what the analysis finds for G(s) and the
designer writes C(s) in."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from numbers import Real

import numpy as np

from ..errors import LinearSystemError, ModelError
from .roots import polynomial_roots, sorted_roots
from .timebase import CONTINUOUS, TimeBase

CANCEL_TOL = 1e-6    # relative distance at which a zero cancels a pole (minreal)


@dataclass(frozen=True)
class BodeFactor:
    role: str                 # "zero" or "pole"
    kind: str                 # "origin", "real", "complex"
    multiplicity: int
    root: complex
    tau: float | None = None  # 1 + τ s  (real)
    wn: float | None = None   # 1 + 2ζ s/ωn + s²/ωn²  (complex pair)
    zeta: float | None = None


def bode_factors(roots, role: str) -> list[BodeFactor]:
    """The factors of the time-constant form for ``roots`` (zeros or poles), each
    complex pair once (from its root with Im ≥ 0), repeated roots as multiplicities."""
    out: list[BodeFactor] = []
    seen: dict[complex, int] = {}
    firsts: dict[complex, complex] = {}
    for r in roots:
        if r.imag < 0:
            continue
        key = complex(round(r.real, 10), round(r.imag, 10))
        seen[key] = seen.get(key, 0) + 1
        firsts.setdefault(key, r)
    for key, k in seen.items():
        r = firsts[key]
        if r == 0:
            out.append(BodeFactor(role, "origin", k, r))
        elif r.imag == 0:
            out.append(BodeFactor(role, "real", k, r, tau=float(-1.0 / r.real)))
        else:
            wn = abs(r)
            out.append(BodeFactor(role, "complex", k, r, wn=float(wn), zeta=float(-r.real / wn)))
    return out


def _coefficients(c, what: str) -> np.ndarray:
    try:
        arr = np.atleast_1d(np.asarray(c, dtype=float))
    except (TypeError, ValueError):
        raise LinearSystemError(f"transfer-function {what} {c!r} is not a list of numbers") from None
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise LinearSystemError(f"transfer-function {what} must be finite numbers in one list "
                                f"(descending powers), got {c!r}")
    arr = np.trim_zeros(arr, "f")
    return arr if arr.size else np.array([0.0])


@dataclass(frozen=True)
class TransferFunction:
    """G = num/den from ``input`` to ``output``, coefficients in descending powers of s
    (or z), stored with a monic denominator.

    ``zeros``/``poles`` may be given when the caller knows them better than the roots
    of the coefficients (from eigenvalue problems of a state space); they must be the
    roots of ``num`` and ``den``.  Otherwise they are computed."""

    num: tuple[float, ...]
    den: tuple[float, ...]
    timebase: TimeBase = CONTINUOUS
    input: str = "u"
    output: str = "y"
    zeros: tuple[complex, ...] = field(default=None, compare=False)   # type: ignore[assignment]
    poles: tuple[complex, ...] = field(default=None, compare=False)   # type: ignore[assignment]

    def __post_init__(self):
        num, den = _coefficients(self.num, "numerator"), _coefficients(self.den, "denominator")
        if not np.any(den):
            raise LinearSystemError("transfer-function denominator is zero")
        num, den = num / den[0], den / den[0]
        object.__setattr__(self, "num", tuple(float(c) for c in num))
        object.__setattr__(self, "den", tuple(float(c) for c in den))
        zeros = self.zeros if self.zeros is not None else (
            polynomial_roots(num) if np.any(num) else [])
        poles = self.poles if self.poles is not None else polynomial_roots(den)
        object.__setattr__(self, "zeros", sorted_roots(zeros))
        object.__setattr__(self, "poles", sorted_roots(poles))

    # --------------------------------------------------------------- constructors
    @classmethod
    def zpk(cls, zeros, poles, gain: float, *, timebase: TimeBase = CONTINUOUS,
            input: str = "u", output: str = "y") -> "TransferFunction":
        """K0 ∏(s − zᵢ) / ∏(s − pᵢ) (complex roots in conjugate pairs)."""
        zeros, poles = [complex(z) for z in zeros], [complex(p) for p in poles]
        num = gain * np.real(np.poly(zeros)) if zeros else np.array([float(gain)])
        den = np.real(np.poly(poles)) if poles else np.array([1.0])
        return cls(tuple(num), tuple(den), timebase, input, output,
                   zeros=tuple(zeros) if gain else (), poles=tuple(poles))

    @classmethod
    def static(cls, gain: float, **kw) -> "TransferFunction":
        return cls((float(gain),), (1.0,), **kw)

    # ------------------------------------------------------------------- figures
    @property
    def gain(self) -> float:
        """K0, the gain of the zero-pole-gain form (the leading coefficient)."""
        return self.num[0]

    @property
    def order(self) -> int:
        return len(self.den) - 1

    @property
    def is_zero(self) -> bool:
        return not any(self.num)

    @property
    def proper(self) -> bool:
        return len(self.num) <= len(self.den)

    @property
    def _integrator(self) -> complex:
        return 1.0 if self.timebase.is_discrete else 0.0

    @property
    def type(self) -> int:
        """Poles at the origin (z = 1 when discrete) minus zeros there."""
        at = self._integrator
        return sum(p == at for p in self.poles) - sum(z == at for z in self.zeros)

    @property
    def bode_gain(self) -> float:
        """lim s→0 s^type G(s): the ratio of the lowest nonzero coefficients (for a
        discrete system lim z→1 (z − 1)^type G(z))."""
        if self.is_zero:
            return 0.0
        if self.timebase.is_discrete:
            return float(_at_one(self.num, self.zeros) / _at_one(self.den, self.poles))
        n = np.trim_zeros(np.asarray(self.num), "b")
        d = np.trim_zeros(np.asarray(self.den), "b")
        return float(n[-1] / d[-1])

    @cached_property
    def factors(self) -> tuple[BodeFactor, ...]:
        """The Bode factors of the zeros, then of the poles (continuous time only: the
        time-constant form has no meaning in z)."""
        if self.timebase.is_discrete:
            raise LinearSystemError("Bode factors of a discrete-time transfer function",
                                    hint="the time-constant form is for continuous time")
        return tuple(bode_factors(self.zeros, "zero") + bode_factors(self.poles, "pole"))

    @property
    def minimum_phase(self) -> bool:
        """No zero or pole in the right half plane (outside the unit circle when discrete)."""
        if self.timebase.is_discrete:
            return all(abs(r) <= 1 for r in self.zeros + self.poles)
        return all(r.real <= 0 for r in self.zeros + self.poles)

    def dc_gain(self) -> float:
        """G(0) (G(1) when discrete): inf for a pole there."""
        with np.errstate(divide="ignore", invalid="ignore"):
            v = self(complex(self._integrator))
        return float(v.real) if np.isfinite(v) else float("inf")

    # ------------------------------------------------------------------ values
    def __call__(self, s):
        """G at the point(s) s of the complex plane (a complex for a scalar)."""
        v = np.polyval(self.num, s) / np.polyval(self.den, s)
        return complex(v) if np.ndim(v) == 0 else v

    def frequency_response(self, w) -> np.ndarray:
        """G(jω) (G(e^{jω·dt}) when discrete) for each ω in rad/s."""
        return np.asarray(self(self.timebase.point(np.atleast_1d(w))))

    # ------------------------------------------------------------- connections
    def _other(self, o) -> "TransferFunction":
        if isinstance(o, Real):
            return TransferFunction.static(float(o), timebase=self.timebase,
                                           input=self.input, output=self.output)
        if not isinstance(o, TransferFunction):
            return NotImplemented
        self.timebase.require_same(o.timebase)
        return o

    def __mul__(self, o) -> "TransferFunction":
        """self·o: o first, then self (the input is o's, the output self's)."""
        o = self._other(o)
        if o is NotImplemented:
            return o
        return TransferFunction(tuple(np.polymul(self.num, o.num)),
                                tuple(np.polymul(self.den, o.den)), self.timebase,
                                o.input, self.output)

    def __rmul__(self, o) -> "TransferFunction":
        o = self._other(o)
        return o if o is NotImplemented else o * self

    def __add__(self, o) -> "TransferFunction":
        o = self._other(o)
        if o is NotImplemented:
            return o
        return TransferFunction(tuple(np.polyadd(np.polymul(self.num, o.den),
                                                 np.polymul(o.num, self.den))),
                                tuple(np.polymul(self.den, o.den)), self.timebase,
                                self.input, self.output)

    __radd__ = __add__

    def __neg__(self) -> "TransferFunction":
        return TransferFunction(tuple(-np.asarray(self.num)), self.den, self.timebase,
                                self.input, self.output, zeros=self.zeros, poles=self.poles)

    def __sub__(self, o) -> "TransferFunction":
        o = self._other(o)
        return o if o is NotImplemented else self + (-o)

    def feedback(self, h=1.0, sign: int = -1) -> "TransferFunction":
        """self / (1 − sign·self·h): the loop closed through h (negative feedback by
        default)."""
        h = self._other(h)
        num = np.polymul(self.num, h.den)
        den = np.polyadd(np.polymul(self.den, h.den), -sign * np.polymul(self.num, h.num))
        return TransferFunction(tuple(num), tuple(den), self.timebase, self.input, self.output)

    def minreal(self, tol: float = CANCEL_TOL) -> "TransferFunction":
        """The zeros that lie within tol (relative) of a pole cancelled with it."""
        zs, ps = list(self.zeros), list(self.poles)
        for z in list(zs):
            for p in ps:
                if abs(z - p) <= tol * max(1.0, abs(p)):
                    zs.remove(z)
                    ps.remove(p)
                    break
        return TransferFunction.zpk(zs, ps, self.gain, timebase=self.timebase,
                                    input=self.input, output=self.output)

    # ------------------------------------------------------------- conversions
    def to_state_space(self, states: tuple[str, ...] | None = None):
        """The controllable canonical realization (a proper G only)."""
        from .state_space import StateSpace
        A, B, C, D = canonical_realization(self.num, self.den)
        n = A.shape[0]
        return StateSpace(A, B, C, D, inputs=(self.input,), outputs=(self.output,),
                          states=states or tuple(f"x{i + 1}" for i in range(n)),
                          timebase=self.timebase)

    def to_control(self, name: str | None = None):
        """G as a python-control TransferFunction from ``input`` to ``output``."""
        from ..interop import transfer_function
        return transfer_function(self.num, self.den, input=self.input, output=self.output,
                                 name=name or f"{self.output}/{self.input}",
                                 dt=self.timebase.to_control_dt())


def _at_one(coeffs: np.ndarray, roots) -> complex:
    """∏ over the roots not at 1 of (1 − r), times the leading coefficient: the value at
    z = 1 with the factors (z − 1) left out."""
    v = complex(coeffs[0])
    for r in roots:
        if r != 1.0:
            v *= 1.0 - r
    return v.real


def canonical_realization(num, den) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Controllable canonical realization (A, B, C, D) of a proper SISO num/den."""
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if den.size == 0:
        raise ModelError("the transfer function's denominator is zero")
    if num.size == 0:
        num = np.array([0.0])
    if num.size > den.size:
        raise ModelError("the transfer function is improper (more zeros than poles)",
                         hint="add poles at high frequency, e.g. divide by (1 + s/100)")
    num, den = num / den[0], den / den[0]
    n = den.size - 1
    num = np.concatenate([np.zeros(den.size - num.size), num])
    d = num[0]
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[d]])
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = (num[1:] - d * den[1:]).reshape(1, n)
    return A, B, C, np.array([[d]])
