"""The one quoting function of each language that model text can reach.

A model file is data, and people share model files: its free text (the name,
the description, units, the file's own name) must never become code in the
C source, the MATLAB/Octave script, Markdown/HTML, LaTeX, the terminal or a
file name.  Every writer routes model text through the function here for its
language; tests/test_quoting.py attacks each one.  Identifiers are already
letters, digits and ``_`` (expr.check_identifier), so only free text and
numbers need care.
"""

from __future__ import annotations

import math
import re
from fractions import Fraction

from ..errors import ModelError

# ------------------------------------------------------------------ C
# A C comment closes at "*/" (also split by a backslash-newline, which C
# splices first, or by the trigraph ??/ for a backslash), so model text in the
# generated source keeps only characters that can form none of them.
_C_UNSAFE = re.compile(r"[^A-Za-z0-9 _.,:=+\-()]+")


def c_comment(text: str, limit: int = 80) -> str:
    """``/* text */`` with the text reduced to letters, digits and `` _.,:=+-()``."""
    safe = " ".join(_C_UNSAFE.sub(" ", text).split())[:limit]
    return f"/* {safe} */"


def c_double(value: int | float | Fraction) -> str:
    """A number as a C double literal, correctly rounded (an integer literal of
    2**64 or more would wrap in C; ``p.0/q.0`` would round twice).

    repr always carries a '.' or an exponent, so C reads a double; a negative
    one is parenthesized (``x - -1.0`` would be ``x--1.0``)."""
    x = finite_double(value)
    text = repr(x)
    return f"({text})" if text.startswith("-") else text


def finite_double(value: int | float | Fraction) -> float:
    """The double nearest to the exact value (the number every other language
    is given: Python divides int / int correctly rounded); a value no double
    holds is a ModelError, never inf or nan in generated code."""
    if isinstance(value, float):
        x = float(value)              # a NumPy float's repr is "np.float64(...)"
    else:
        q = Fraction(value)
        try:
            x = q.numerator / q.denominator
        except OverflowError:
            x = math.inf
    if not math.isfinite(x):
        shown = f"{float(value)!r}" if isinstance(value, float) else _short(Fraction(value))
        raise ModelError(f"the constant {shown} is not a finite double (about ±1.8e308 at most)",
                         hint="rescale the model (other units) so its constants stay finite")
    return x


def _short(q: Fraction) -> str:
    s = str(q)
    return s if len(s) <= 40 else f"{s[:20]}...({len(s)} characters)"


# ------------------------------------------------------------------ plain text
# What a terminal acts on (ESC and CSI sequences, BEL, backspace, NUL, C1
# controls), what ends a line somewhere (\n, \r, \v, \f, U+0085, U+2028,
# U+2029) and what reorders or hides text on screen (bidi marks, overrides and
# isolates, zero-width characters, tag characters).
_ANSI = re.compile(r"\x1b(?:\[[0-?]*[ -/]*[@-~]?|\][^\x07\x1b]*(?:\x07|\x1b\\)?|[ -/]*[0-~]?)"
                   r"|\x9b[0-?]*[ -/]*[@-~]?")
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u180e\u200b-\u200f\u2028-\u202e"
                      "\u2060-\u206f\ufeff\ufff9-\ufffb\U000e0000-\U000e007f]")
_CONTROL_OR_SPACE = re.compile(_CONTROL.pattern[:-1] + r"\s]+")


def one_line(text: str) -> str:
    """``text`` on one line with nothing but printable characters: each run of
    whitespace, control or invisible characters (an ANSI sequence whole) is
    one space."""
    return _CONTROL_OR_SPACE.sub(" ", _ANSI.sub(" ", text)).strip()


def _flat(text: str) -> str:
    """Each control or invisible character, line break and tab a space, in place:
    for a piece of prose between others (nothing stripped or merged)."""
    return _CONTROL.sub(" ", _ANSI.sub(" ", text)).replace("\n", " ").replace("\t", " ")


def terminal_text(text: str) -> str:
    """Text for a terminal: ANSI sequences and control or invisible characters
    removed, line feeds and tabs kept (cli.main filters all it writes)."""
    return _CONTROL.sub("", _ANSI.sub("", text)) if _MAYBE.search(text) else text


_MAYBE = re.compile(_CONTROL.pattern[:-1] + "\x1b]")


# ------------------------------------------------------------------ MATLAB / Octave
def matlab_comment(text: str) -> str:
    """``% text`` on one line: no character that ends the comment (any line
    break) and no line of its own that opens or closes a block comment."""
    return "% " + one_line(text)


def matlab_double(value: int | float | Fraction) -> str:
    """A number as a MATLAB/Octave literal of its correctly rounded double (the
    one C and NumPy use): the shortest text that reads back as that double
    (repr, without a trailing ``.0``: MATLAB's numbers are doubles), never
    ``p/q`` (both overflow past 1.8e308, and integers of 2**53 or more round
    before the division).  A negative value keeps its bare sign: callers that
    put it after an operator parenthesize it (a matrix literal must not)."""
    text = repr(finite_double(value))
    return text[:-2] if text.endswith(".0") else text


def matlab_string(text: str) -> str:
    """``text`` as a MATLAB/Octave single-quoted char literal for display (disp,
    title, legend, labels; never a format string): quotes doubled, on one line.
    Single-quoted literals read no backslash escapes in MATLAB or Octave."""
    return "'" + one_line(text).replace("'", "''") + "'"


# ------------------------------------------------------------------ file names
def file_stem(text: str, limit: int = 60) -> str:
    """A file name (without its extension) from model text: letters, digits and
    ``_`` only (no separator, no dot, no leading dash, nothing a shell, a
    terminal or LaTeX's \\includegraphics reads), at most ``limit`` characters.
    It is also a MATLAB identifier once prefixed by a letter."""
    return re.sub(r"[^A-Za-z0-9_]+", "_", text).strip("_")[:limit] or "model"


# ------------------------------------------------------------------ Markdown, HTML
# Backslash-escaped (CommonMark escapes any ASCII punctuation): inline HTML,
# links and images, emphasis, code, math ($ for KaTeX/MathJax), headings,
# strike-through, entities.  A table cell's | is the cell writer's.
_MD_SPECIAL = re.compile(r"([\\`*_\[\]<>&$~#!{}])")


def markdown_text(text: str) -> str:
    """A piece of prose for Markdown: on one line (a line break could start a
    block: an HTML block, a heading, a fence) and every metacharacter escaped."""
    return _MD_SPECIAL.sub(r"\\\1", _flat(text))


def markdown_code(text: str) -> str:
    """An inline code span: literal inside, on one line, delimited by a run of
    backticks longer than any in the text."""
    text = _flat(text)
    fence = "`" * (max((len(r) for r in re.findall("`+", text)), default=0) + 1)
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return f"{fence}{pad}{text}{pad}{fence}"


def markdown_block(text: str, language: str = "") -> str:
    """A fenced code block whose fence no line of the text can close."""
    text = _CONTROL.sub(" ", _ANSI.sub(" ", text))
    fence = "`" * max(3, max((len(r) for r in re.findall("`+", text)), default=0) + 1)
    return f"{fence}{markdown_text(language).replace(' ', '')}\n{text}\n{fence}\n"


def html_text(text: str) -> str:
    """Text for HTML content or a quoted attribute: & < > " ' escaped, control
    and invisible characters a space (line feeds kept, for <pre>)."""
    import html
    return html.escape(_CONTROL.sub(" ", _ANSI.sub(" ", text)), quote=True)


# ------------------------------------------------------------------ TOML
def toml_string(text: str) -> str:
    """A TOML basic string, quotes included: backslash and double quote escaped, every
    control character (line breaks, tab, DEL, C1, U+2028/9) as \\uXXXX, so the value stays on
    its line and reads back (tomllib) as ``text``."""
    out = []
    for ch in text:
        if ch in ('"', "\\"):
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or 0x7f <= ord(ch) <= 0x9f or ch in "\u2028\u2029":
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


# ------------------------------------------------------------------ LaTeX
_LATEX = {
    "−": "-", "–": r"\textendash{}", "—": r"\textemdash{}", "’": "'", "‘": "`", "“": "``", "”": "''",
    "…": r"\dots{}", "·": r"\ensuremath{\cdot}", "→": r"\ensuremath{\to}",
    "≤": r"\ensuremath{\le}", "≥": r"\ensuremath{\ge}", "≈": r"\ensuremath{\approx}",
    "±": r"\ensuremath{\pm}", "×": r"\ensuremath{\times}", "∂": r"\ensuremath{\partial}",
    "∞": r"\ensuremath{\infty}", "√": r"\ensuremath{\surd}", "°": r"\ensuremath{^\circ}",
    "∈": r"\ensuremath{\in}",
    "≠": r"\ensuremath{\ne}", "%": r"\%", "&": r"\&", "#": r"\#", "_": r"\_",
    "$": r"\$", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\^{}",
    "\\": r"\textbackslash{}", "²": r"\ensuremath{^2}", "³": r"\ensuremath{^3}",
    "é": r"\'e", "è": r"\`e", "à": r"\`a", "ò": r"\`o", "ù": r"\`u", "ì": r"\`i",
    "∏": r"\ensuremath{\prod}", "Σ": r"\ensuremath{\sum}", "∑": r"\ensuremath{\sum}",
    "○": r"\ensuremath{\circ}", "≳": r"\ensuremath{\gtrsim}", "≲": r"\ensuremath{\lesssim}",
    "⁻": r"\ensuremath{^-}", "¹": r"\ensuremath{^1}", "∠": r"\ensuremath{\angle}",
    "\u0301": "", "\u0300": "",
    "\u00a0": "~", "\u2009": r"\,", "ζ": r"\ensuremath{\zeta}", "ω": r"\ensuremath{\omega}",
    # OT1 has no < > | " (they print as ¡ ¿ — ”)
    "<": r"\textless{}", ">": r"\textgreater{}", "|": r"\textbar{}", '"': r"\textquotedbl{}",
}


def latex_text(text: str) -> str:
    """A piece of prose for pdflatex: every special character (\\ { } $ & # ^ _ %
    ~, so no \\input, \\write18 or ^^5c) as a command, control characters and line
    breaks as spaces (a blank line ends a \\section's argument), a Greek letter
    as its \\ensuremath command, any other non-ASCII character as ?."""
    import unicodedata

    from .names import GREEK_BY_CHAR
    res = []
    for ch in _flat(text):
        if ch in _LATEX:
            res.append(_LATEX[ch])
        elif ord(ch) < 128:
            res.append(ch)
        elif unicodedata.combining(ch):
            continue      # a stray combining accent (those of a name are handled with it)
        else:
            name = GREEK_BY_CHAR.get(ch)
            res.append(r"\ensuremath{\%s}" % name if name else "?")
    # --controller, not an en dash (mapped characters never produce "--").
    return "".join(res).replace("--", "-{}-")


# ------------------------------------------------------------------ matplotlib
# Titles, labels and legends carry model names and units: as plain text, never
# mathtext (a unit "$\frac{$" was a ParseSyntaxException) nor LaTeX (a user's
# matplotlibrc with text.usetex would hand them to latex).
PLOT_TEXT = {"text.parse_math": False, "text.usetex": False}
