"""Linear controllers in deviation variables, as one state-space system.

Whatever the structure (unity feedback C(s), an inner loop Ci(s) on the same
output, state feedback with an observer and integral action), the controller
is K(s) from [r; δy] to δu:  ẋk = Ak xk + Bk [r; δy],  δu = Ck xk + Dk [r; δy].
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import sympy as sp

from .errors import ModelError
from .lti.arrays import read_only
from .lti.transfer_function import canonical_realization

S = sp.Symbol("s")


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
    # None: continuous (ẋ = A x + B v); Ts: discrete, x[k+1] = A x[k] + B v[k] every Ts,
    # and num/den are then C(z)
    sample_time: float | None = None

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
        ts = self.sample_time
        if ts is not None and not (isinstance(ts, (int, float)) and 0 < ts < float("inf")):
            raise ValueError(f"controller sample time must be a positive number, got {ts!r}")

    @property
    def discrete(self) -> bool:
        return self.sample_time is not None

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def to_control(self):
        """K(s) as a python-control StateSpace from [r; δy] (``inputs``) to δu
        (``outputs``), the names kept: ``K[0, 1]`` is the feedback path."""
        from .interop import state_space
        return state_space(self.A, self.B, self.C, self.D, inputs=self.inputs,
                           outputs=self.outputs, name=f"K ({self.structure})",
                           dt=self.sample_time or 0)

    def to_json(self) -> dict:
        return {"A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "D": self.D.tolist(), "inputs": list(self.inputs), "outputs": list(self.outputs),
                "sample_time": self.sample_time}

    @staticmethod
    def from_json(doc: dict) -> "LinearController":
        try:
            inputs, outputs = tuple(doc["inputs"]), tuple(doc["outputs"])
            n = len(doc["A"])
            A = read_only(doc["A"], (n, n))
            B = read_only(doc["B"], (n, len(inputs)))
            C = read_only(doc["C"], (len(outputs), n))
            D = read_only(doc["D"], (len(outputs), len(inputs)))
            ts = doc.get("sample_time")
            ts = None if ts is None else float(ts)
            return LinearController(A, B, C, D, inputs, outputs, "state-space", sample_time=ts)
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(f"bad controller document: {exc}",
                             hint="give the 'controller' object of `setpoint design --json`") from None


def check_fits(model, K: LinearController, path: str | None = None) -> None:
    """A controller from another model (or renamed signals) is refused by name:
    a measured signal the model lacks would otherwise be taken for a reference."""
    ins, outs = model.input_names, model.output_names
    for name in K.outputs:
        if name not in ins:
            raise ModelError(f"the controller drives {name!r}, which is not an input of "
                             f"{model.name}", file=path, symbol=name,
                             hint=f"inputs: {', '.join(ins)}; was it designed for another "
                                  "model?")
    for name in K.inputs[1:]:
        if name not in outs:
            raise ModelError(f"the controller measures {name!r}, which is not an output of "
                             f"{model.name}", file=path, symbol=name,
                             hint=f"outputs: {', '.join(outs)}; was it designed for another "
                                  "model?")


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
    A, B, C, D = canonical_realization(num, den)
    nden = np.asarray(den, float)
    return LinearController(
        read_only(A), read_only(np.hstack([B, -B])), read_only(C), read_only(np.hstack([D, -D])),
        ("r", output), (input,), "unity",
        tuple(np.asarray(num, float) / nden[np.flatnonzero(nden)[0]]),
        tuple(nden / nden[np.flatnonzero(nden)[0]]))


def inner_outer(num, den, inum, iden, output: str = "y", input: str = "u") -> LinearController:
    """δu = v − Ci(s)·δy,  v = C(s)·(r − δy)."""
    A1, B1, C1, D1 = canonical_realization(num, den)
    A2, B2, C2, D2 = canonical_realization(inum, iden)
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.block([[A1, np.zeros((n1, n2))], [np.zeros((n2, n1)), A2]])
    B = np.block([[B1, -B1], [np.zeros((n2, 1)), B2]])
    C = np.hstack([C1, -C2])
    D = np.hstack([D1, -D1 - D2])
    return LinearController(read_only(A), read_only(B), read_only(C), read_only(D), ("r", output),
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
    output, input_ = loop_signals(model)
    # C(z) has the same realization as C(s) (a ratio of polynomials in one variable)
    in_s = {sp.Symbol("z"): S} if spec.discrete else {}
    num, den = rational_coefficients(spec.transfer_function.xreplace(in_s), values)
    if spec.inner_transfer_function is not None and spec.inner_transfer_function != 0:
        inum, iden = rational_coefficients(spec.inner_transfer_function.xreplace(in_s), values)
        K = inner_outer(num, den, inum, iden, output, input_)
    else:
        K = unity(num, den, output, input_)
    return replace(K, sample_time=spec.sample_time) if spec.discrete else K


# ---------------------------------------------------------------- conversions
def loop_signals(model) -> tuple[str, str]:
    """(controlled output, manipulated input): requirements.output/input, else the
    model's first output and input."""
    req = model.sections.requirements
    return ((req.output if req and req.output else model.output_names[0]),
            (req.input if req and req.input else model.input_names[0]))


def transfer_function_from_text(text: str, model=None,
                                parameters: dict[sp.Symbol, float] | None = None
                                ) -> tuple[np.ndarray, np.ndarray]:
    """num, den of a transfer function in s written as text ("12*(s+0.5)/(s*(s+5))"),
    through setpoint's whitelist parser (never eval or sympify); the model's
    parameters may appear, at ``parameters`` (default their nominal values)."""
    from . import expr as ex
    from .budget import DEFAULT
    known = {p.name: p for p, _ in (model.parameters if model is not None else ())}
    known["s"] = S

    def resolve(name: str, order: int, col: int):
        if order or name not in known:
            guess = ex.suggest(name, known)
            raise ex.ExpressionError(
                f"{name}{chr(39) * order!s}: not s or a parameter (column {col})", column=col,
                symbol=name, hint=(f"did you mean {guess!r}? " if guess else "")
                + "a transfer function in s, e.g. \"12*(s + 0.5)/(s*(s + 5))\"")
        return known[name]
    expr = ex.parse(text, resolve)
    values = parameters if parameters is not None else (
        model.numeric_parameters() if model is not None else {})
    with DEFAULT.limit("controller", "expanding the controller's transfer function"):
        return rational_coefficients(expr, values)


def as_controller(obj, model=None, parameters: dict[sp.Symbol, float] | None = None
                  ) -> LinearController:
    """setpoint's controller from what a user has: a LinearController (as it is), a
    Design (its controller), a ``setpoint design --json`` document or its "controller"
    object, a transfer function in s as text, or a python-control or SciPy LTI object.

    A single-input single-output C(s) (text, a transfer function, a SISO state space)
    closes the loop in unity feedback, δu = C(s)·(r − δy), on the model's controlled
    output and manipulated input (``loop_signals``).  A python-control StateSpace
    whose inputs are named ``r`` and measured outputs and whose outputs are model
    inputs is the whole K(s) from [r; δy] to δu."""
    if isinstance(obj, LinearController):
        return obj
    if isinstance(getattr(obj, "controller", None), LinearController):
        return obj.controller                             # a Design
    if isinstance(obj, dict):
        doc = obj.get("controller", obj) if "schema" in obj else obj
        if doc is None:
            raise ModelError("the design document has no controller (the design found none)")
        return LinearController.from_json(doc)
    if model is None:
        raise ModelError(f"a {type(obj).__name__} needs the model to know which signals it "
                         "connects", hint="pass the model (or use a setpoint function that has it)")
    output, input_ = loop_signals(model)
    if isinstance(obj, str):
        num, den = transfer_function_from_text(obj, model, parameters)
        return unity(num, den, output, input_)
    return _from_lti(obj, output, input_)


def _from_lti(sys, output: str, input_: str) -> LinearController:
    """A python-control or SciPy LTI object (continuous time) as a LinearController."""
    dt = getattr(sys, "dt", None)       # python-control: 0 continuous; SciPy: None
    if dt is not None and dt is not False and dt != 0:
        raise ModelError(f"a discrete-time controller (dt = {dt}) cannot close the "
                         "continuous loop", hint="give a continuous-time controller (dt = 0)")
    if all(hasattr(sys, k) for k in ("A", "B", "C", "D")):
        A, B, C, D = (np.atleast_2d(np.asarray(getattr(sys, k), float)) for k in "ABCD")
    elif hasattr(sys, "to_ss"):                    # scipy.signal TransferFunction, ZPK
        ss = sys.to_ss()
        A, B, C, D = (np.atleast_2d(np.asarray(getattr(ss, k), float)) for k in "ABCD")
    elif hasattr(sys, "num") and hasattr(sys, "den"):   # python-control TransferFunction
        num, den = sys.num, sys.den
        if len(num) != 1 or len(num[0]) != 1:
            raise ModelError("a MIMO transfer function as the controller",
                             hint="give K(s) as a python-control StateSpace with named "
                                  "inputs (r and the measured outputs) and outputs")
        return unity(np.asarray(num[0][0], float), np.asarray(den[0][0], float), output, input_)
    else:
        raise ModelError(f"cannot use a {type(sys).__module__}.{type(sys).__name__} as a "
                         "controller", hint="give a LinearController, a transfer function in s "
                                            "as text, or a python-control/SciPy LTI object")
    n = A.shape[0] if A.size else 0
    A = A.reshape(n, n)
    m, p = D.shape
    if (m, p) == (1, 1):
        B, C = B.reshape(n, 1), C.reshape(1, n)
        return LinearController(read_only(A), read_only(np.hstack([B, -B])), read_only(C),
                                read_only(np.hstack([D, -D])), ("r", output), (input_,),
                                "state-space")
    ins = tuple(getattr(sys, "input_labels", ()) or ())
    outs = tuple(getattr(sys, "output_labels", ()) or ())
    if len(ins) != p or len(outs) != m or not ins or ins[0] != "r":
        raise ModelError(f"a {m}×{p} controller needs its signals named: inputs r and the "
                         "measured outputs, outputs the plant inputs",
                         hint="control.ss(A, B, C, D, inputs=['r', 'theta', 'z'], "
                              "outputs=['F'])")
    return LinearController(read_only(A), read_only(B.reshape(n, p)), read_only(C.reshape(m, n)),
                            read_only(D), ins, outs, "state-space")
