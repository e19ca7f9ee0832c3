"""Steps as Markdown with ``$...$`` math (Jupyter, GitLab, GitHub and MkDocs
with KaTeX/MathJax render it); the LaTeX is the one ``render.latex`` writes."""

from __future__ import annotations

import unicodedata

from ..steps import Step
from .latex import math_to_latex, math_tokens
from .quote import markdown_code, markdown_text


def text_to_markdown(text: str) -> str:
    out = []
    for kind, chunk in math_tokens(text.replace("⁽ⁿ⁾", "^{(n)}")):
        if kind == "math":
            out.append("$" + chunk + "$")
        elif kind == "code":
            out.append(markdown_code(chunk))
        else:
            out.append(markdown_text(unicodedata.normalize("NFC", chunk).replace("^{(n)}", "⁽ⁿ⁾")))
    return "".join(out)


def math_to_markdown(item) -> str:
    return "$$\n\\begin{aligned}\n" + math_to_latex(item) + "\n\\end{aligned}\n$$"


def step_to_markdown(step: Step, level: int = 4) -> str:
    out = ["#" * level + " " + text_to_markdown(step.title), ""]
    if step.text:
        out += [text_to_markdown(step.text), ""]
    for m in step.math:
        out += [math_to_markdown(m), ""]
    return "\n".join(out)
