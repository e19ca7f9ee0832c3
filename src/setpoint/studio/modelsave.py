"""Writing the controller back into the model file, the rest of it untouched.

Only the ``transfer_function`` (and ``inner_transfer_function``) lines of the
file's ``[controller]`` table are replaced; every other line, comments included,
is kept byte for byte.  The value is an expression of the model format's own
syntax (docs/reference/model-format.md, ``[controller] transfer_function``),
written with ``repr`` of each double so it reads back to the same number, and
quoted by render.quote.toml_string.  The new text is checked before it is
written: TOML that reads back to the old document with just those keys changed,
and a model that loads.  The file is replaced atomically, and only when it is
still what the studio read (a file edited meanwhile is not overwritten).
"""

from __future__ import annotations

import hashlib
import os
import re
import tomllib
from pathlib import Path

from ..lti import TransferFunction
from ..errors import ModelError
from ..render.quote import toml_string

KEYS = ("transfer_function", "inner_transfer_function")
_HEADER = re.compile(r"^\s*\[\s*controller\s*\]\s*(#.*)?$")
_ANY_HEADER = re.compile(r"^\s*\[")
_KEY = re.compile(r"^(\s*)(\"?)(" + "|".join(KEYS) + r")\2\s*=\s*")


class SaveError(ModelError):
    """The controller cannot be written into this model file (nothing was written)."""


def _num(v: float) -> str:
    return repr(float(v))


def _factor(r: complex) -> str:
    if r == 0:
        return "s"
    if r.imag != 0:
        b, c = -2.0 * r.real, abs(r) ** 2
        return f"(s^2 {'+' if b >= 0 else '-'} {_num(abs(b))}*s + {_num(c)})"
    return f"(s {'+' if r.real <= 0 else '-'} {_num(abs(r.real))})"


def _product(roots) -> list[str]:
    return [_factor(r) for r in roots if r.imag >= 0]


def transfer_text(tf: TransferFunction) -> str:
    """k*(s + a)*(s^2 + b*s + c)/((s + d)*s): C(s) in the model format's syntax."""
    num = [_num(tf.gain)] + _product(tf.zeros)
    den = _product(tf.poles)
    text = "*".join(num)
    if den:
        text += "/" + (den[0] if len(den) == 1 else "(" + "*".join(den) + ")")
    return text


def polynomial_text(tf: TransferFunction) -> str:
    """num/den as polynomials in s (an inner loop the studio does not edit)."""
    def poly(c):
        n = len(c) - 1
        return "(" + " + ".join(f"{_num(v)}*s^{n - i}" if n - i else _num(v)
                                for i, v in enumerate(c)) + ")"
    return f"{poly(tf.num)}/{poly(tf.den)}"


def _value_end(line: str, start: int) -> tuple[int, str | None]:
    """Where the TOML string beginning at ``start`` ends on this line (index past it),
    or (-1, delimiter) when it is a multi-line string continuing below."""
    for delim in ('"""', "'''"):
        if line.startswith(delim, start):
            end = line.find(delim, start + 3)
            return (end + 3, None) if end >= 0 else (-1, delim)
    q = line[start:start + 1]
    if q not in ('"', "'"):
        raise SaveError("[controller]: the transfer function is not a string on its line",
                        hint="write it as transfer_function = \"...\"")
    i = start + 1
    while i < len(line):
        if q == '"' and line[i] == "\\":
            i += 2
            continue
        if line[i] == q:
            return i + 1, None
        i += 1
    raise SaveError("[controller]: an unterminated string")


def _table(lines: list[str]) -> tuple[int, dict[str, tuple[int, int, str]], int]:
    """(header line, {key: (first line, last line, text kept after the value)}, end)."""
    head = next((i for i, l in enumerate(lines) if _HEADER.match(l)), -1)
    found: dict[str, tuple[int, int, str]] = {}
    if head < 0:
        return head, found, len(lines)
    i, open_delim = head + 1, None
    while i < len(lines):
        line = lines[i]
        if _ANY_HEADER.match(line):
            break
        m = _KEY.match(line)
        if m:
            end, open_delim = _value_end(line, m.end())
            first = i
            while open_delim is not None:        # a multi-line string: find its close
                i += 1
                if i == len(lines):
                    raise SaveError("[controller]: an unterminated multi-line string")
                close = lines[i].find(open_delim)
                if close >= 0:
                    end, open_delim = close + 3, None
            found[m.group(3)] = (first, i, lines[i][end:])
        i += 1
    return head, found, i


def with_controller(text: str, values: dict[str, str | None]) -> str:
    """``text`` with [controller]'s keys set to ``values`` (None: the key removed)."""
    try:
        before = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SaveError(f"the model file is no longer valid TOML: {exc}") from None
    lines = text.split("\n")                 # TOML's line ends only (not U+2028, \f, ...)
    lines = [l + "\n" for l in lines[:-1]] + ([lines[-1]] if lines[-1] else [])
    head, found, end = _table(lines)
    if head < 0 and "controller" in before:
        raise SaveError("the model's controller is not written as a [controller] table",
                        hint="write it as a [controller] table with transfer_function = \"...\"")
    nl = "\r\n" if text.endswith("\r\n") else "\n"
    if head < 0:
        if lines and not lines[-1].endswith(("\n", "\r")):
            lines[-1] += nl
        lines += [nl, "[controller]" + nl]
        head, end = len(lines) - 1, len(lines)
    edits = []
    for key in KEYS:
        if key not in values:
            continue
        new = values[key]
        if key in found:
            first, last, rest = found[key]
            keep = rest if rest.strip() else nl
            edits.append((first, last, [] if new is None else
                          [f"{key} = {toml_string(new)}{keep}"]))
        elif new is not None:
            edits.append((head + 1, head, [f"{key} = {toml_string(new)}{nl}"]))
    for first, last, repl in sorted(edits, key=lambda e: e[0], reverse=True):
        lines[first:last + 1] = repl
    out = "".join(lines)
    try:
        after = tomllib.loads(out)
    except tomllib.TOMLDecodeError:      # a key this line scan missed ('transfer_function')
        raise SaveError("the edit of [controller] would not be valid TOML",
                        hint="write the key as transfer_function = \"...\" (bare, on its "
                             "own line), or copy the transfer function by hand") from None
    _check_same_but(before, after, values)
    return out


def _check_same_but(before: dict, after: dict, values: dict[str, str | None]) -> None:
    ctl = {k: v for k, v in before.get("controller", {}).items()}
    for k, v in values.items():
        if v is None:
            ctl.pop(k, None)
        else:
            ctl[k] = v
    expected = {**before, "controller": ctl}
    if after != expected:
        raise SaveError("the edit of [controller] would change more than the controller",
                        hint="the file's [controller] is written in a way the studio does "
                             "not edit; copy the transfer function by hand")


def digest(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def save(path: str | Path, loaded_digest: str, values: dict[str, str | None]) -> str:
    """Rewrite the model file's [controller]; the new text.  Refused (SaveError) when
    the file changed since it was read or the result is not a model that loads."""
    from .._files import write_atomic
    from ..modelfile import model_from_text
    # the file a symlink names (the rename would replace the link and leave the file)
    p = Path(path).resolve()
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SaveError(f"{path} cannot be read back ({type(exc).__name__}); not written",
                        file=str(path), hint="restart the studio on the file") from None
    # the rename would replace a read-only file (root included: no write bit at all)
    if not p.stat().st_mode & 0o222 or not os.access(p, os.W_OK):
        raise SaveError(f"{path} is read-only; not overwritten", file=str(path),
                        hint=f"make it writable (chmod u+w {path}) if the studio may save it")
    if digest(text) != loaded_digest:
        raise SaveError(f"{p} changed on disk since the studio read it; not overwritten",
                        file=str(p), hint="restart the studio on the file to edit it")
    out = with_controller(text, values)
    model_from_text(out, str(p))           # the model still loads (raises if not)
    mode = p.stat().st_mode & 0o7777
    write_atomic(p, out, force=True)       # the file the studio was started on, asked to
    os.chmod(p, mode)
    return out
