"""The one state-space type: ẋ = A x + B u, y = C x + D u (x[k+1] = ... when discrete),
with named inputs, outputs and states, a time base and per-channel delays."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import LinearSystemError
from .arrays import read_only
from .roots import cleaned_roots
from .timebase import CONTINUOUS, TimeBase, timebase_of
from .transfer_function import TransferFunction

# Above this many states the roots of det(sI − A)'s coefficients are noise (an
# 80-state chain of masses: "poles" at +0.76 ± 3.6j for a stable A, 56 zeros of 78):
# poles and zeros come from eigenvalue problems of the state space instead.
LARGE_STATES = 12


def _names(given, n: int, prefix: str, what: str) -> tuple[str, ...]:
    if given is None:
        return tuple(f"{prefix}{i + 1}" for i in range(n))
    names = tuple(str(v) for v in given)
    if len(names) != n:
        raise LinearSystemError(f"{len(names)} {what} names {names} for {n} {what}")
    return names


def _delays(given, n: int, what: str) -> tuple[float, ...]:
    if given is None:
        return (0.0,) * n
    d = tuple(float(v) for v in given)
    if len(d) != n or not all(np.isfinite(v) and v >= 0 for v in d):
        raise LinearSystemError(f"{what} must be {n} finite delays ≥ 0 s, got {given!r}")
    return d


@dataclass(frozen=True, eq=False)
class StateSpace:
    """A linear time-invariant system with named signals.  The matrices are read-only
    float arrays; ``input_delay``/``output_delay`` are seconds per channel (a delay
    acts before the input enters, after the output leaves)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple[str, ...] = None          # type: ignore[assignment]
    outputs: tuple[str, ...] = None         # type: ignore[assignment]
    states: tuple[str, ...] = None          # type: ignore[assignment]
    timebase: TimeBase = CONTINUOUS
    input_delay: tuple[float, ...] = None   # type: ignore[assignment]
    output_delay: tuple[float, ...] = None  # type: ignore[assignment]

    def __post_init__(self):
        mats = {}
        for k in "ABCD":
            try:
                mats[k] = np.atleast_2d(np.asarray(getattr(self, k), dtype=float))
            except (TypeError, ValueError):
                raise LinearSystemError(f"state-space {k} is not a matrix of numbers") from None
        n = mats["A"].shape[0] if mats["A"].size else 0
        p, m = mats["D"].shape
        expected = {"A": (n, n), "B": (n, m), "C": (p, n), "D": (p, m)}
        for k, shape in expected.items():
            M = mats[k]
            if M.size == 0:
                M = M.reshape(shape) if 0 in shape else M
            if M.shape != shape:
                raise LinearSystemError(f"state-space {k} has shape {M.shape}, expected {shape} "
                                        f"for {n} states, {m} inputs, {p} outputs")
            if not np.all(np.isfinite(M)):
                raise LinearSystemError(f"state-space {k} has non-finite entries",
                                        values={"matrix": k})
            object.__setattr__(self, k, read_only(M))
        object.__setattr__(self, "inputs", _names(self.inputs, m, "u", "inputs"))
        object.__setattr__(self, "outputs", _names(self.outputs, p, "y", "outputs"))
        object.__setattr__(self, "states", _names(self.states, n, "x", "states"))
        for what in ("inputs", "outputs"):
            names = getattr(self, what)
            if len(set(names)) != len(names):
                raise LinearSystemError(f"state-space {what} {names} repeat a name")
        if not isinstance(self.timebase, TimeBase):
            raise LinearSystemError(f"timebase must be a TimeBase, got {self.timebase!r}")
        object.__setattr__(self, "input_delay", _delays(self.input_delay, m, "input_delay"))
        object.__setattr__(self, "output_delay", _delays(self.output_delay, p, "output_delay"))

    def __eq__(self, other) -> bool:
        """Equal matrices, names, time base and delays (exactly)."""
        return isinstance(other, StateSpace) and self.to_json() == other.to_json()

    __hash__ = None   # type: ignore[assignment]   (mutable-looking content: like a list)

    # ------------------------------------------------------------------ sizes
    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @property
    def has_delay(self) -> bool:
        return any(self.input_delay) or any(self.output_delay)

    # ---------------------------------------------------------------- figures
    @property
    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A) if self.n else np.zeros(0, complex)

    def spectral_abscissa(self) -> float:
        """The slowest decay rate: the largest real part of a pole; discrete,
        ln(max abs(p))/dt, the same rate of the sampled system (negative: stable), so one
        test serves both (−inf without poles)."""
        p = self.poles
        if not p.size:
            return -np.inf
        if self.timebase.is_discrete:
            r = float(np.max(np.abs(p)))
            return float(np.log(r) / self.timebase.dt) if r > 0 else -np.inf
        return float(np.max(p.real))

    def dc_gain(self) -> np.ndarray:
        """The steady-state gain, p × m: D − C A⁻¹ B (D + C (I − A)⁻¹ B when discrete).
        LinearSystemError when a pole sits at s = 0 (z = 1)."""
        if not self.n:
            return self.D.copy()
        M = np.eye(self.n) - self.A if self.timebase.is_discrete else -self.A
        try:
            X = np.linalg.solve(M, self.B)
        except np.linalg.LinAlgError:
            raise LinearSystemError("no DC gain: a pole at " +
                                    ("z = 1" if self.timebase.is_discrete else "s = 0")) from None
        return self.C @ X + self.D

    def frequency_response(self, w) -> np.ndarray:
        """C (λI − A)⁻¹ B + D at λ = jω (e^{jω·dt} when discrete), delays included as
        e^{−jωτ}: shape (len(w), outputs, inputs)."""
        w = np.atleast_1d(np.asarray(w, float))
        lam = self.timebase.point(w)
        n = self.n
        if n == 0:
            G = np.broadcast_to(self.D.astype(complex), (w.size,) + self.D.shape).copy()
        else:
            M = lam[:, None, None] * np.eye(n)[None] - self.A[None]
            X = np.linalg.solve(M, np.broadcast_to(self.B.astype(complex), (w.size,) + self.B.shape))
            G = np.einsum("pn,wnm->wpm", self.C, X) + self.D[None]
        if self.has_delay:
            G = (G * np.exp(-1j * w[:, None, None] * np.asarray(self.output_delay)[None, :, None])
                 * np.exp(-1j * w[:, None, None] * np.asarray(self.input_delay)[None, None, :]))
        return G

    # --------------------------------------------------------------- by name
    def _index(self, names, have: tuple[str, ...], what: str) -> list[int]:
        if names is None:
            return list(range(len(have)))
        if isinstance(names, str):
            names = (names,)
        missing = [v for v in names if v not in have]
        if missing:
            raise LinearSystemError(f"the system has no {what} {', '.join(map(repr, missing))}",
                                    symbol=missing[0], hint=f"{what}s: {', '.join(have)}")
        return [have.index(v) for v in names]

    def subsystem(self, outputs=None, inputs=None) -> "StateSpace":
        """The channels from ``inputs`` to ``outputs`` (names, in the order given; all
        when None), every state kept."""
        i = self._index(outputs, self.outputs, "output")
        j = self._index(inputs, self.inputs, "input")
        return StateSpace(self.A, self.B[:, j], self.C[i, :], self.D[np.ix_(i, j)],
                          tuple(self.inputs[k] for k in j), tuple(self.outputs[k] for k in i),
                          self.states, self.timebase,
                          tuple(self.input_delay[k] for k in j),
                          tuple(self.output_delay[k] for k in i))

    def renamed(self, *, inputs=None, outputs=None, states=None) -> "StateSpace":
        """The same system with new signal names (those given)."""
        return dataclasses.replace(self, inputs=tuple(inputs or self.inputs),
                                   outputs=tuple(outputs or self.outputs),
                                   states=tuple(states or self.states))

    def __neg__(self) -> "StateSpace":
        return dataclasses.replace(self, C=-self.C, D=-self.D)

    def transfer_function(self, output: str, input: str) -> TransferFunction:
        """The numeric G(s) from ``input`` to ``output`` (every pole of A kept: call
        ``minreal`` for the lowest terms).  Delays have no rational form: refused."""
        (i,), (j,) = self._index(output, self.outputs, "output"), \
            self._index(input, self.inputs, "input")
        if self.input_delay[j] or self.output_delay[i]:
            raise LinearSystemError(f"the channel {input} → {output} has a delay, which no "
                                    "rational transfer function holds",
                                    hint="approximate it (Padé) or use frequency_response")
        b, c, d = self.B[:, j], self.C[i, :], float(self.D[i, j])
        pair = siso_pair(self.A, b, c, d) if self.n > LARGE_STATES else None
        if pair is not None:
            num, den, zeros, poles = pair
            return TransferFunction(tuple(num), tuple(den), self.timebase, input, output,
                                    zeros=tuple(zeros) if np.any(num) else (),
                                    poles=tuple(poles))
        num, den = siso_coefficients(self.A, b, c, d)
        return TransferFunction(tuple(num), tuple(den), self.timebase, input, output)

    # ------------------------------------------------------------- conversions
    def to_control(self, name: str | None = None):
        """This system as a python-control StateSpace, the signal names kept."""
        from ..interop import state_space
        if self.has_delay:
            raise LinearSystemError("python-control's StateSpace holds no delays",
                                    hint="approximate them (control.pade) first")
        return state_space(self.A, self.B, self.C, self.D, inputs=self.inputs,
                           outputs=self.outputs, states=self.states, name=name,
                           dt=self.timebase.to_control_dt())

    @classmethod
    def from_lti(cls, sys, *, inputs=None, outputs=None) -> "StateSpace":
        """A python-control StateSpace or TransferFunction, or a SciPy LTI object, as a
        StateSpace (python-control's signal and state names kept)."""
        return _from_lti(cls, sys, inputs, outputs)

    from_control = from_lti

    def to_json(self) -> dict:
        return {"A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "D": self.D.tolist(), "inputs": list(self.inputs),
                "outputs": list(self.outputs), "states": list(self.states),
                "dt": self.timebase.dt, "input_delay_s": list(self.input_delay),
                "output_delay_s": list(self.output_delay)}

    @classmethod
    def from_json(cls, doc: dict) -> "StateSpace":
        try:
            return cls(doc["A"], doc["B"], doc["C"], doc["D"], tuple(doc["inputs"]),
                       tuple(doc["outputs"]), tuple(doc["states"]), timebase_of(doc.get("dt")),
                       tuple(doc.get("input_delay_s") or ()) or None,
                       tuple(doc.get("output_delay_s") or ()) or None)
        except (KeyError, TypeError) as exc:
            raise LinearSystemError(f"bad state-space document: {exc}") from None


def _from_lti(cls, sys, inputs, outputs) -> StateSpace:
    tb = timebase_of(getattr(sys, "dt", None))
    if all(hasattr(sys, k) for k in ("A", "B", "C", "D")):
        ss = sys
    elif hasattr(sys, "to_ss"):                     # scipy.signal TransferFunction, ZPK
        ss = sys.to_ss()
    elif hasattr(sys, "num") and hasattr(sys, "den"):   # python-control TransferFunction
        num, den = sys.num, sys.den
        if len(num) != 1 or len(num[0]) != 1:
            raise LinearSystemError("a MIMO transfer function: give it as a state space",
                                    hint="control.ss(G) with named inputs and outputs")
        ins = inputs or tuple(getattr(sys, "input_labels", ()) or ("u",))
        outs = outputs or tuple(getattr(sys, "output_labels", ()) or ("y",))
        return TransferFunction(tuple(np.asarray(num[0][0], float)),
                                tuple(np.asarray(den[0][0], float)), tb, ins[0],
                                outs[0]).to_state_space()
    else:
        raise LinearSystemError(f"cannot read a {type(sys).__module__}.{type(sys).__name__} "
                                "as a linear system",
                                hint="give a python-control or SciPy LTI object")
    A, B, C, D = (np.atleast_2d(np.asarray(getattr(ss, k), float)) for k in "ABCD")
    n = A.shape[0] if A.size else 0
    p, m = D.shape
    states = tuple(getattr(sys, "state_labels", ()) or ()) or None
    return cls(A.reshape(n, n), B.reshape(n, m), C.reshape(p, n), D,
               inputs or (tuple(getattr(sys, "input_labels", ()) or ()) or None),
               outputs or (tuple(getattr(sys, "output_labels", ()) or ()) or None),
               states if states and len(states) == n else None, tb)


# ------------------------------------------------------ one channel's coefficients
def siso_pair(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float):
    """(num, den, zeros, poles) of c·(sI − A)⁻¹·b + d: the poles are A's eigenvalues,
    the zeros the finite generalized eigenvalues of the Rosenbrock pencil
    ([A b; c d], [I 0; 0 0]) — as many as the relative degree leaves — and the
    leading coefficient the first nonzero Markov parameter (d, c·b, c·A·b, ...).
    None when the pencil is singular (a mode neither reachable nor seen), for the
    coefficient route to handle."""
    from scipy.linalg import eigvals
    n = A.shape[0]
    poles = list(np.linalg.eigvals(A))
    k0, rel = (d, 0) if d != 0 else (0.0, None)
    v = b.astype(float)
    for k in range(n if rel is None else 0):
        m = float(c @ v)
        if abs(m) > 1e-12 * np.linalg.norm(c) * np.linalg.norm(v):
            k0, rel = m, k + 1
            break
        v = A @ v
    den = np.real(np.poly(poles))
    if rel is None:
        return np.array([0.0]), den, [], poles
    M = np.block([[A, b[:, None]], [c[None, :], np.array([[d]])]])
    N = np.zeros_like(M)
    N[:n, :n] = np.eye(n)
    w = eigvals(M, N)
    if np.isnan(w).any():
        return None
    size = np.where(np.isfinite(w), np.abs(w), np.inf)
    zeros = [complex(w[i]) for i in np.argsort(size)[:n - rel]]
    if not all(np.isfinite(z) for z in zeros):
        return None
    zeros, poles = cleaned_roots(zeros), cleaned_roots(poles)
    num = k0 * np.real(np.poly(zeros)) if zeros else np.array([k0])
    return num, den, zeros, poles


def siso_coefficients(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float):
    """num, den of c·(sI − A)⁻¹·b + d by the determinant lemma:
    c·adj(sI−A)·b = det(sI−A+bc) − det(sI−A)."""
    den = np.real(np.poly(A)) if A.size else np.array([1.0])
    if A.size:
        moved = np.real(np.poly(A - np.outer(b, c)))
        num = moved - den
        # Each coefficient is a difference of two rounded ones: below their rounding
        # level it is 0.  An exact s³ factor came back as 1e-12 trailing terms, i.e.
        # three zeros at ~1e-4 (one in the RHP: "non-minimum phase") and a Bode
        # gain of 1e-15 instead of 0 with the wrong power of s.
        num = np.where(np.abs(num) <= 1e-10 * np.maximum(np.abs(moved), np.abs(den)), 0.0, num)
    else:
        num = np.array([0.0])
    num = num + d * den
    return num, den
