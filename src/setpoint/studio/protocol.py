"""The messages the page sends, read as data and checked before anything runs.

A message is a JSON object ``{"controller": {"zeros": [[re, im], ...], "poles": [...],
"gain": k}, "amplitude": a}``.  A root with im > 0 stands for its conjugate pair
(the page lists each pair once), a root with im < 0 is refused.  Anything else —
not JSON, too large, nested, a string where a number goes, NaN, 1e308, a
thousand poles, a key nobody asked for — is a MessageError, which the server
answers with a 400 and its text; nothing is computed and nothing is written.
"""

from __future__ import annotations

import json
import math

from ..errors import ModelError
from .engine import Shaped

MAX_BYTES = 65_536
MAX_ROOTS = 24             # per list: a controller of order 24 is far past any hand design
MAX_MAGNITUDE = 1e9        # |root| and |gain|: beyond that the state space is meaningless
MAX_AMPLITUDE = 1e9


class MessageError(ModelError):
    """A request the studio cannot act on (malformed or out of range)."""


def _number(v, what: str, *, low: float = -math.inf, high: float = math.inf) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise MessageError(f"{what} must be a number, got {type(v).__name__}")
    x = float(v)
    if not math.isfinite(x) or not low <= x <= high:
        raise MessageError(f"{what} must be a finite number in [{low:g}, {high:g}], got {x!r}")
    return x


def _object(v, what: str, keys: set[str], required: set[str]) -> dict:
    if not isinstance(v, dict):
        raise MessageError(f"{what} must be a JSON object")
    unknown = set(v) - keys
    if unknown:
        raise MessageError(f"{what}: unknown key {sorted(map(str, unknown))[0]!r}",
                           hint="keys: " + ", ".join(sorted(keys)))
    missing = required - set(v)
    if missing:
        raise MessageError(f"{what}: missing {sorted(missing)[0]!r}")
    return v


def _roots(v, what: str) -> tuple[complex, ...]:
    if not isinstance(v, list):
        raise MessageError(f"{what} must be a list of [re, im] pairs")
    if len(v) > MAX_ROOTS:
        raise MessageError(f"{what}: {len(v)} roots; at most {MAX_ROOTS}")
    out: list[complex] = []
    for i, r in enumerate(v):
        if not isinstance(r, list) or len(r) != 2:
            raise MessageError(f"{what}[{i}] must be [re, im]")
        re = _number(r[0], f"{what}[{i}] re", low=-MAX_MAGNITUDE, high=MAX_MAGNITUDE)
        im = _number(r[1], f"{what}[{i}] im", low=0.0, high=MAX_MAGNITUDE)
        out += [complex(re, 0.0)] if im == 0 else [complex(re, im), complex(re, -im)]
    return tuple(out)


def shaped(v) -> Shaped:
    """C(s) of a message's "controller" object."""
    doc = _object(v, "controller", {"zeros", "poles", "gain"}, {"zeros", "poles", "gain"})
    zeros, poles = _roots(doc["zeros"], "zeros"), _roots(doc["poles"], "poles")
    if len(zeros) > len(poles):
        raise MessageError(f"C(s) has {len(zeros)} zeros and {len(poles)} poles: it is improper",
                           hint="add a pole far beyond the crossover, or remove a zero")
    gain = _number(doc["gain"], "gain", low=-MAX_MAGNITUDE, high=MAX_MAGNITUDE)
    if gain == 0:
        raise MessageError("the gain is 0: the loop is open", hint="give a gain other than 0")
    return Shaped(zeros, poles, gain)


def request(body: bytes, *, amplitude: bool = True) -> tuple[Shaped, float | None]:
    """(C(s), step amplitude) of a request body."""
    if len(body) > MAX_BYTES:
        raise MessageError(f"the message has {len(body)} bytes; at most {MAX_BYTES}")
    try:
        doc = json.loads(body.decode("utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise MessageError(f"the message is not JSON: {type(exc).__name__}") from None
    doc = _object(doc, "the message", {"controller", "amplitude"},
                  {"controller"} | ({"amplitude"} if amplitude else set()))
    a = None
    if "amplitude" in doc:
        a = _number(doc["amplitude"], "amplitude", low=-MAX_AMPLITUDE, high=MAX_AMPLITUDE)
        if a == 0:
            raise MessageError("the step amplitude is 0", hint="give a step other than 0")
    return shaped(doc["controller"]), a


def _no_constant(name: str):
    raise MessageError(f"{name} is not a number the studio takes")


def controller_json(s: Shaped) -> dict:
    """The page's form of C(s): each conjugate pair once (im > 0)."""
    def half(roots):
        return [[float(r.real), float(abs(r.imag))] for r in roots if r.imag >= 0]
    return {"zeros": half(s.zeros), "poles": half(s.poles), "gain": float(s.gain)}
