"""Linear controllers in deviation variables, as one state-space system.

Whatever the structure (unity feedback C(s), an inner loop Ci(s) on the same
output, state feedback with an observer and integral action), the controller
is K(s) from [r; δy] to δu:  ẋk = Ak xk + Bk [r; δy],  δu = Ck xk + Dk [r; δy].
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import sympy as sp

from .errors import LinearSystemError, ModelError
from .lti import CONTINUOUS, StateSpace, TimeBase, TransferFunction, read_only
from .lti.transfer_function import canonical_realization

S = sp.Symbol("s")


@dataclass(frozen=True, eq=False)
class Controller:
    """K from [r; δy] to δu: an lti.StateSpace (``system``; its time base says whether it
    runs continuously or every sample time), the structure it was built in, and C(s)
    (and the inner Ci(s)) as transfer functions when it has them."""

    system: StateSpace
    structure: str = "unity"    # "unity", "inner-outer", "state-feedback" or "state-space"
    transfer_function: TransferFunction | None = None         # C(s): e = r − δy → δu
    inner_transfer_function: TransferFunction | None = None   # Ci(s): δy → δu (inner-outer)

    def __post_init__(self):
        if not isinstance(self.system, StateSpace):
            raise ModelError(f"a controller holds an lti.StateSpace, got "
                             f"{type(self.system).__name__}")

    @property
    def inputs(self) -> tuple[str, ...]:
        """"r" (one per controlled output) then the measured outputs."""
        return self.system.inputs

    @property
    def outputs(self) -> tuple[str, ...]:
        """The manipulated inputs (δu)."""
        return self.system.outputs

    @property
    def order(self) -> int:
        return self.system.n

    @property
    def sample_time(self) -> float | None:
        """None: continuous (ẋ = A x + B v); Ts: x[k+1] = A x[k] + B v[k] every Ts."""
        return self.system.timebase.dt

    @property
    def discrete(self) -> bool:
        return self.system.timebase.is_discrete

    def scaled(self, k: float) -> "Controller":
        """k·K (the root locus's loop gain): the same states, outputs scaled."""
        sys_ = self.system
        return Controller(replace(sys_, C=k * sys_.C, D=k * sys_.D), self.structure)

    def to_control(self):
        """K(s) as a python-control StateSpace from [r; δy] (``inputs``) to δu
        (``outputs``), the names kept: ``K[0, 1]`` is the feedback path."""
        return self.system.to_control(name=f"K ({self.structure})")

    def to_json(self) -> dict:
        k = self.system
        return {"A": k.A.tolist(), "B": k.B.tolist(), "C": k.C.tolist(),
                "D": k.D.tolist(), "inputs": list(k.inputs), "outputs": list(k.outputs),
                "sample_time": k.timebase.dt}

    @staticmethod
    def from_json(doc: dict) -> "Controller":
        try:
            inputs, outputs = tuple(doc["inputs"]), tuple(doc["outputs"])
            n = len(doc["A"])
            A = read_only(doc["A"], (n, n))
            B = read_only(doc["B"], (n, len(inputs)))
            C = read_only(doc["C"], (len(outputs), n))
            D = read_only(doc["D"], (len(outputs), len(inputs)))
            ts = doc.get("sample_time")
            tb = CONTINUOUS if ts is None else TimeBase(float(ts))
            return Controller(StateSpace(A, B, C, D, inputs, outputs, controller_states(n), tb),
                              "state-space")
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(f"bad controller document: {exc}",
                             hint="give the 'controller' object of `setpoint design --json`") from None


def controller_states(n: int) -> tuple[str, ...]:
    """The names of a controller's n states (python-control's, when it had none)."""
    return tuple(f"xk{i + 1}" for i in range(n))


def check_fits(model, K: Controller, path: str | None = None) -> None:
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


def unity(num, den, output: str = "y", input: str = "u",
          timebase: TimeBase = CONTINUOUS) -> Controller:
    """δu = C(s)·(r − δy)."""
    C_tf = TransferFunction(num, den, timebase, input="e", output=input)
    A, B, C, D = canonical_realization(C_tf.num, C_tf.den)
    return Controller(StateSpace(A, np.hstack([B, -B]), C, np.hstack([D, -D]), ("r", output),
                                 (input,), controller_states(A.shape[0]), timebase), "unity", C_tf)


def inner_outer(num, den, inum, iden, output: str = "y", input: str = "u",
                timebase: TimeBase = CONTINUOUS) -> Controller:
    """δu = v − Ci(s)·δy,  v = C(s)·(r − δy)."""
    C_tf = TransferFunction(num, den, timebase, input="e", output=input)
    Ci_tf = TransferFunction(inum, iden, timebase, input=output, output=input)
    A1, B1, C1, D1 = canonical_realization(C_tf.num, C_tf.den)
    A2, B2, C2, D2 = canonical_realization(Ci_tf.num, Ci_tf.den)
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.block([[A1, np.zeros((n1, n2))], [np.zeros((n2, n1)), A2]])
    B = np.block([[B1, -B1], [np.zeros((n2, 1)), B2]])
    C = np.hstack([C1, -C2])
    D = np.hstack([D1, -D1 - D2])
    return Controller(StateSpace(A, B, C, D, ("r", output), (input,), controller_states(n1 + n2),
                                 timebase), "inner-outer", C_tf, Ci_tf)


def from_model(model, parameters: dict[sp.Symbol, float] | None = None) -> Controller:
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
    tb = TimeBase(spec.sample_time) if spec.discrete else CONTINUOUS
    num, den = rational_coefficients(spec.transfer_function.xreplace(in_s), values)
    if spec.inner_transfer_function is not None and spec.inner_transfer_function != 0:
        inum, iden = rational_coefficients(spec.inner_transfer_function.xreplace(in_s), values)
        return inner_outer(num, den, inum, iden, output, input_, tb)
    return unity(num, den, output, input_, tb)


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
                  ) -> Controller:
    """setpoint's controller from what a user has: a Controller (as it is), a
    Design (its controller), a ``setpoint design --json`` document or its "controller"
    object, a transfer function in s as text, or a python-control or SciPy LTI object.

    A single-input single-output C(s) (text, a transfer function, a SISO state space)
    closes the loop in unity feedback, δu = C(s)·(r − δy), on the model's controlled
    output and manipulated input (``loop_signals``).  A python-control StateSpace
    whose inputs are named ``r`` and measured outputs and whose outputs are model
    inputs is the whole K(s) from [r; δy] to δu."""
    if isinstance(obj, Controller):
        return obj
    if isinstance(getattr(obj, "controller", None), Controller):
        return obj.controller                             # a Design
    if isinstance(obj, dict):
        doc = obj.get("controller", obj) if "schema" in obj else obj
        if doc is None:
            raise ModelError("the design document has no controller (the design found none)")
        return Controller.from_json(doc)
    if model is None:
        raise ModelError(f"a {type(obj).__name__} needs the model to know which signals it "
                         "connects", hint="pass the model (or use a setpoint function that has it)")
    output, input_ = loop_signals(model)
    if isinstance(obj, str):
        num, den = transfer_function_from_text(obj, model, parameters)
        return unity(num, den, output, input_)
    return _from_lti(obj, output, input_)


def _from_lti(sys, output: str, input_: str) -> Controller:
    """A python-control or SciPy LTI object (continuous time) as a Controller."""
    dt = getattr(sys, "dt", None)       # python-control: 0 continuous; SciPy: None
    if dt is not None and dt is not False and dt != 0:
        raise ModelError(f"a discrete-time controller (dt = {dt}) cannot close the "
                         "continuous loop", hint="give a continuous-time controller (dt = 0)")
    if not all(hasattr(sys, k) for k in ("A", "B", "C", "D")) and not hasattr(sys, "to_ss") \
            and hasattr(sys, "num") and hasattr(sys, "den"):   # python-control TransferFunction
        num, den = sys.num, sys.den
        if len(num) != 1 or len(num[0]) != 1:
            raise ModelError("a MIMO transfer function as the controller",
                             hint="give K(s) as a python-control StateSpace with named "
                                  "inputs (r and the measured outputs) and outputs")
        return unity(np.asarray(num[0][0], float), np.asarray(den[0][0], float), output, input_)
    try:
        k = StateSpace.from_lti(sys)
    except LinearSystemError:
        raise ModelError(f"cannot use a {type(sys).__module__}.{type(sys).__name__} as a "
                         "controller", hint="give a Controller, a transfer function in s "
                                            "as text, or a python-control/SciPy LTI object") from None
    n = k.n
    if k.D.shape == (1, 1):
        return Controller(StateSpace(k.A, np.hstack([k.B, -k.B]), k.C, np.hstack([k.D, -k.D]),
                                     ("r", output), (input_,), controller_states(n)), "state-space")
    m, p = k.D.shape
    ins = tuple(getattr(sys, "input_labels", ()) or ())
    outs = tuple(getattr(sys, "output_labels", ()) or ())
    if len(ins) != p or len(outs) != m or not ins or ins[0] != "r":
        raise ModelError(f"a {m}×{p} controller needs its signals named: inputs r and the "
                         "measured outputs, outputs the plant inputs",
                         hint="control.ss(A, B, C, D, inputs=['r', 'theta', 'z'], "
                              "outputs=['F'])")
    return Controller(StateSpace(k.A, k.B, k.C, k.D, ins, outs, controller_states(n)), "state-space")
