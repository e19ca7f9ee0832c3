"""Checked reading of documents setpoint stored itself (a sweep's plan).

A stored entry may be damaged (a crash, a full disk) or written by someone
else: every field is checked for its type and range before it is used, and a
wrong one refuses the whole entry (CacheError; the caller rebuilds it), never
a half-read plan that fails later, or a value converted into something else
(2.7 read as 2 references).
"""

from __future__ import annotations

import math

from .errors import CacheError


def bad(what: str) -> CacheError:
    return CacheError(f"stored plan: {what}")


def fields(doc, names, what: str) -> dict:
    """``doc`` is an object with (at least) these keys."""
    if not isinstance(doc, dict):
        raise bad(f"{what} is not an object")
    missing = [n for n in names if n not in doc]
    if missing:
        raise bad(f"{what} has no {', '.join(missing)}")
    return doc


def items(v, n: int | None, what: str) -> list:
    """A list (of ``n`` items if given)."""
    if not isinstance(v, list) or (n is not None and len(v) != n):
        raise bad(f"{what} is not a list" + (f" of {n}" if n is not None else ""))
    return v


def text(v, what: str) -> str:
    if not isinstance(v, str):
        raise bad(f"{what} is not a string")
    return v


def choice(v, options, what: str) -> str:
    if v not in options:
        raise bad(f"{what} is none of {', '.join(options)}")
    return v


def texts(v, what: str) -> tuple[str, ...]:
    return tuple(text(x, what) for x in items(v, None, what))


def number(v, what: str) -> float:
    """A finite number (JSON integer or float; not a boolean)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise bad(f"{what} is not a number")
    try:
        out = float(v)
    except OverflowError:
        raise bad(f"{what} is out of range") from None
    if not math.isfinite(out):
        raise bad(f"{what} is not finite")
    return out


def numbers(v, what: str) -> tuple[float, ...]:
    return tuple(number(x, what) for x in items(v, None, what))


def count(v, what: str) -> int:
    """A non-negative integer."""
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < 2**31:
        raise bad(f"{what} is not a count")
    return v


def optional(check, v, *args):
    """None, or ``check(v, *args)``."""
    return None if v is None else check(v, *args)


def named_numbers(v, what: str) -> dict[str, float]:
    if not isinstance(v, dict):
        raise bad(f"{what} is not an object")
    return {k: number(x, f"{what}.{k}") for k, x in v.items()}
