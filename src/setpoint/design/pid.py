"""PID controllers with a derivative filter: recognizing one, its parallel and
standard forms as MATLAB's ``pid`` and ``pidstd`` print them, and the PID family
the designer searches under ``--structure pid``.

    parallel (pid):     C(s) = Kp + Ki/s + Kd·s/(Tf·s + 1)          N = 1/Tf
    standard (pidstd):  C(s) = Kp·(1 + 1/(Ti·s) + Td·s/((Td/N)·s + 1))
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..controller import Controller, unity
from ..errors import DesignError


@dataclass(frozen=True)
class PIDForm:
    """The gains of a P, PI, PD or PID controller (Kd = 0: no derivative; Ki = 0: no
    integral; Tf = 0: no filter).  ``Ti``, ``Td``, ``N`` are the standard form's
    (inf / 0 / inf where a term is absent, as pidstd prints them)."""

    Kp: float
    Ki: float
    Kd: float
    Tf: float

    @property
    def N(self) -> float:
        return 1.0 / self.Tf if self.Tf > 0 else math.inf

    @property
    def Ti(self) -> float:
        return self.Kp / self.Ki if self.Ki else math.inf

    @property
    def Td(self) -> float:
        return self.Kd / self.Kp if self.Kp else math.nan

    @property
    def N_standard(self) -> float:
        """pidstd's N = Td/Tf (the derivative's filter in the standard form)."""
        return self.Td / self.Tf if self.Tf > 0 and self.Kd else math.inf

    @property
    def kind(self) -> str:
        return "P" + ("I" if self.Ki else "") + ("D" if self.Kd else "")

    def transfer(self) -> tuple[np.ndarray, np.ndarray]:
        """num, den of C(s) (descending powers)."""
        Tf = self.Tf
        if self.Ki and self.Kd:
            return (np.array([self.Kp * Tf + self.Kd, self.Kp + self.Ki * Tf, self.Ki]),
                    np.array([Tf, 1.0, 0.0]))
        if self.Ki:
            return np.array([self.Kp, self.Ki]), np.array([1.0, 0.0])
        if self.Kd:
            return np.array([self.Kp * Tf + self.Kd, self.Kp]), np.array([Tf, 1.0])
        return np.array([self.Kp]), np.array([1.0])

    def text(self) -> str:
        """Both forms, as MATLAB prints them."""
        g = lambda v: f"{v:.4g}"
        par = [f"Kp = {g(self.Kp)}"] + ([f"Ki = {g(self.Ki)}"] if self.Ki else []) + (
            [f"Kd = {g(self.Kd)}", f"Tf = {g(self.Tf)} (N = {g(self.N)})"] if self.Kd else [])
        std = [f"Kp = {g(self.Kp)}"] + ([f"Ti = {g(self.Ti)}"] if self.Ki else []) + (
            [f"Td = {g(self.Td)}", f"N = {g(self.N_standard)}"] if self.Kd else [])
        return (f"parallel (pid): C(s) = Kp + Ki/s + Kd·s/(Tf·s + 1), " + ", ".join(par)
                + f";  standard (pidstd): C(s) = Kp·(1 + 1/(Ti·s) + Td·s/((Td/N)·s + 1)), "
                + ", ".join(std))

    def to_json(self) -> dict:
        f = lambda v: float(v) if math.isfinite(v) else None
        return {"kind": self.kind,
                "parallel": {"Kp": self.Kp, "Ki": self.Ki, "Kd": self.Kd, "Tf": self.Tf,
                             "N": f(self.N)},
                "standard": {"Kp": self.Kp, "Ti": f(self.Ti), "Td": f(self.Td),
                             "N": f(self.N_standard)}}


def pid_form(num, den, tol: float = 1e-9) -> PIDForm | None:
    """The PID form of C(s) = num/den, or None when C is not a P, PI, PD or PID with a
    first-order derivative filter (den = s(s + 1/Tf), s, s + 1/Tf or 1)."""
    num = np.trim_zeros(np.asarray(num, float), "f")
    den = np.trim_zeros(np.asarray(den, float), "f")
    if den.size == 0 or num.size > den.size or den.size > 3:
        return None
    num, den = num / den[0], den / den[0]
    scale = max(1.0, float(np.max(np.abs(den))))
    integ = abs(den[-1]) <= tol * scale and den.size > 1
    b = np.concatenate([np.zeros(den.size - num.size), num])
    if den.size == 1:
        return PIDForm(float(b[0]), 0.0, 0.0, 0.0)
    if den.size == 2:
        if integ:                                   # (b1 s + b0)/s
            return PIDForm(float(b[0]), float(b[1]), 0.0, 0.0)
        a = float(den[1])                           # (b1 s + b0)/(s + a), a = 1/Tf
        if a <= 0:
            return None
        Tf = 1.0 / a
        Kp = float(b[1]) / a
        return PIDForm(Kp, 0.0, float(b[0]) * Tf - Kp * Tf, Tf)
    if not integ:
        return None
    a = float(den[1])                               # (b2 s² + b1 s + b0)/(s (s + a))
    if a <= 0:
        return None
    Tf = 1.0 / a
    Ki = float(b[2]) * Tf
    Kp = Tf * (float(b[1]) - float(b[2]) * Tf)
    Kd = float(b[0]) * Tf - Kp * Tf
    return PIDForm(Kp, Ki, Kd, Tf)


# ---------------------------------------------------------------- the family
# The derivative filter of the PID family: Tf = Td/N with N = 10 (pidstd's
# customary value), so the filter sits a decade above the derivative's corner.
N_FILTER = 10.0


class PIDFamily:
    """x = (ln Kp, ln Ti, ln Td) ↦ the unity-feedback PID on (output, input), the
    gain's sign fixed by the plant's (negative feedback), N = N_FILTER; with
    ``integral`` False a PD (x = (ln Kp, ln Td))."""

    def __init__(self, sign: float, output: str, input_: str, integral: bool = True):
        self.sign, self.output, self.input, self.integral = sign, output, input_, integral

    def form(self, x) -> PIDForm:
        x = np.asarray(x, float)
        if not np.all(np.isfinite(x)) or np.any(np.abs(x) > 40):
            raise DesignError("PID parameters out of range")
        Kp = self.sign * math.exp(x[0])
        Ti = math.exp(x[1]) if self.integral else math.inf
        Td = math.exp(x[-1])
        return PIDForm(Kp, Kp / Ti if self.integral else 0.0, Kp * Td, Td / N_FILTER)

    def __call__(self, x) -> Controller:
        num, den = self.form(x).transfer()
        return unity(num, den, self.output, self.input)

    def start(self, G, wc: float) -> np.ndarray:
        """A first guess at the crossover ω_c: |C·G| = 1 with Ti = 4/ω_c, Td = 1/(4ω_c)
        (a PID's classic corner placement around the crossover)."""
        Ti, Td = 4.0 / wc, 0.25 / wc
        probe = self.form([0.0, math.log(Ti), math.log(Td)] if self.integral
                          else [0.0, math.log(Td)])
        num, den = probe.transfer()
        s = 1j * wc
        L = np.polyval(num, s) / np.polyval(den, s) * G(s)
        Kp = 1.0 / max(abs(L), 1e-300)
        return np.array([math.log(Kp), math.log(Ti), math.log(Td)] if self.integral
                        else [math.log(Kp), math.log(Td)])
