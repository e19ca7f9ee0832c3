"""Linear controllers in deviation variables, as one state-space system.

Whatever the structure (unity feedback C(s), an inner loop Ci(s) on the same
output, state feedback with an observer and integral action), the controller
is K(s) from [r; δy] to δu:  ẋk = Ak xk + Bk [r; δy],  δu = Ck xk + Dk [r; δy].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from .errors import ModelError

S = sp.Symbol("s")


def _frozen(a, shape=None) -> np.ndarray:
    arr = np.array(a, dtype=float)
    if shape is not None:
        arr = arr.reshape(shape)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class LinearController:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple[str, ...]     # "r" (one per controlled output) then the measured outputs
    outputs: tuple[str, ...]    # the manipulated inputs (δu)
    structure: str = "unity"    # "unity", "inner-outer" or "state-feedback"
    num: tuple[float, ...] | None = None     # C(s) when structure is "unity"
    den: tuple[float, ...] | None = None
    inner_num: tuple[float, ...] | None = None
    inner_den: tuple[float, ...] | None = None

    def __post_init__(self):
        n = self.A.shape[0]
        m, p = len(self.inputs), len(self.outputs)
        shapes = {"A": (n, n), "B": (n, m), "C": (p, n), "D": (p, m)}
        for name, shape in shapes.items():
            got = getattr(self, name).shape
            if got != shape:
                raise ValueError(f"controller {name} has shape {got}, expected {shape} "
                                 f"for {n} states, inputs {self.inputs}, outputs {self.outputs}")
        for name in shapes:
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"controller {name} has non-finite entries")

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def to_json(self) -> dict:
        return {"A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "D": self.D.tolist(), "inputs": list(self.inputs), "outputs": list(self.outputs)}

    @staticmethod
    def from_json(doc: dict) -> "LinearController":
        try:
            inputs, outputs = tuple(doc["inputs"]), tuple(doc["outputs"])
            n = len(doc["A"])
            A = _frozen(doc["A"], (n, n))
            B = _frozen(doc["B"], (n, len(inputs)))
            C = _frozen(doc["C"], (len(outputs), n))
            D = _frozen(doc["D"], (len(outputs), len(inputs)))
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(f"bad controller document: {exc}",
                             hint="give the 'controller' object of `setpoint design --json`") from None
        return LinearController(A, B, C, D, inputs, outputs, "state-space")


def tf_to_ss(num, den) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Controllable canonical realization of a proper SISO num/den (descending)."""
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if den.size == 0:
        raise ModelError("controller denominator is zero")
    if num.size == 0:
        num = np.array([0.0])
    if num.size > den.size:
        raise ModelError("the controller is improper (more zeros than poles)",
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


def rational_coefficients(expr: sp.Expr, values: dict[sp.Symbol, float]) -> tuple[np.ndarray, np.ndarray]:
    """num, den coefficients (descending) of a rational function of s."""
    # numbers for symbols: xreplace is the same substitution as subs, ~6x faster
    e = sp.together(expr.xreplace(values))
    num, den = sp.fraction(e)
    free = (num.free_symbols | den.free_symbols) - {S}
    if free:
        raise ModelError(f"controller uses {', '.join(sorted(map(str, free)))}, which has no value")
    pn = np.array([float(c) for c in sp.Poly(sp.expand(num), S).all_coeffs()])
    pd = np.array([float(c) for c in sp.Poly(sp.expand(den), S).all_coeffs()])
    return pn, pd


def unity(num, den, output: str = "y", input: str = "u") -> LinearController:
    """δu = C(s)·(r − δy)."""
    A, B, C, D = tf_to_ss(num, den)
    nden = np.asarray(den, float)
    return LinearController(
        _frozen(A), _frozen(np.hstack([B, -B])), _frozen(C), _frozen(np.hstack([D, -D])),
        ("r", output), (input,), "unity",
        tuple(np.asarray(num, float) / nden[np.flatnonzero(nden)[0]]),
        tuple(nden / nden[np.flatnonzero(nden)[0]]))


def inner_outer(num, den, inum, iden, output: str = "y", input: str = "u") -> LinearController:
    """δu = v − Ci(s)·δy,  v = C(s)·(r − δy)."""
    A1, B1, C1, D1 = tf_to_ss(num, den)
    A2, B2, C2, D2 = tf_to_ss(inum, iden)
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.block([[A1, np.zeros((n1, n2))], [np.zeros((n2, n1)), A2]])
    B = np.block([[B1, -B1], [np.zeros((n2, 1)), B2]])
    C = np.hstack([C1, -C2])
    D = np.hstack([D1, -D1 - D2])
    return LinearController(_frozen(A), _frozen(B), _frozen(C), _frozen(D), ("r", output),
                            (input,), "inner-outer",
                            tuple(map(float, num)), tuple(map(float, den)),
                            tuple(map(float, inum)), tuple(map(float, iden)))


def from_model(model, parameters: dict[sp.Symbol, float] | None = None) -> LinearController:
    """The controller of the model's [controller] section, for its first input and the
    controlled output (requirements.output, or the first output)."""
    spec = model.sections.controller
    if spec is None or spec.transfer_function is None:
        raise ModelError("the model has no [controller] section", file=model.source,
                         hint="add [controller] transfer_function = \"...\", "
                              "or pass --controller FILE")
    values = parameters if parameters is not None else model.numeric_parameters()
    req = model.sections.requirements
    output = (req.output if req and req.output else model.output_names[0])
    input_ = (req.input if req and req.input else model.input_names[0])
    num, den = rational_coefficients(spec.transfer_function, values)
    if spec.inner_transfer_function is not None and spec.inner_transfer_function != 0:
        inum, iden = rational_coefficients(spec.inner_transfer_function, values)
        return inner_outer(num, den, inum, iden, output, input_)
    return unity(num, den, output, input_)
