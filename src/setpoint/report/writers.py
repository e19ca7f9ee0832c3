"""The three writers: one self-contained HTML file, LaTeX for pdflatex, Markdown."""

from __future__ import annotations

import re

import sympy as sp

from ..render import latex as rl
from ..render import markdown as rmd
from ..render import mathml as rml
from ..render.quote import html_text, latex_text, markdown_block, markdown_text, one_line
from ..steps import Step
from .document import Code, Document, Figure, Math, Note, Para, Section, Table

# ---------------------------------------------------------------- HTML
CSS = """
body{font-family:"DejaVu Serif",Georgia,serif;max-width:52em;margin:2em auto;padding:0 1.2em;
 line-height:1.45;color:#1b1b1b;font-size:16px}
h1{font-size:1.7em;margin-bottom:.1em} h2{font-size:1.35em;border-bottom:1px solid #ccc;
 margin-top:2em;padding-bottom:.15em} h3{font-size:1.15em;margin-top:1.6em} h4{font-size:1em;margin:1.2em 0 .3em}
.subtitle{color:#555;margin-top:0}
.item{color:#777;font-weight:normal;font-size:.8em;margin-left:.5em}
math{font-size:1.08em} math[display=block]{margin:.55em 0;overflow-x:auto;overflow-y:hidden}
mtable.rows mtd.l{text-align:right;padding:.18em 0} mtable.rows mtd.r{text-align:left;padding:.18em 0}
table.data{border-collapse:collapse;margin:.8em auto;font-size:.95em}
table.data th,table.data td{border-bottom:1px solid #ddd;padding:.3em .7em;text-align:left;vertical-align:middle}
table.data th{border-bottom:2px solid #888} table.data caption{caption-side:top;font-style:italic;margin-bottom:.3em}
figure{margin:1.2em 0;text-align:center} figure svg{max-width:100%;height:auto}
figcaption{font-size:.92em;color:#333;margin-top:.2em}
.note{background:#fff6e0;border-left:4px solid #e0a000;padding:.5em .8em;margin:1em 0}
pre{background:#f6f6f6;padding:.8em;overflow-x:auto;font-size:.85em;line-height:1.3}
nav ol{columns:2;font-size:.95em}
"""


def _cell_html(c) -> str:
    if isinstance(c, tuple):
        return ", ".join(_cell_html(x) for x in c)
    if isinstance(c, sp.Basic):
        return rml.inline(c)
    return rml.text_to_html(str(c))


def _block_html(b, level: int) -> str:
    if isinstance(b, Step):
        return rml.step_to_html(b, level=min(level + 1, 6))
    if isinstance(b, Para):
        return f"<p>{rml.text_to_html(b.text)}</p>"
    if isinstance(b, Note):
        return f'<p class="note">{rml.text_to_html(b.text)}</p>'
    if isinstance(b, Math):
        return "\n".join(rml.math_to_html(m) for m in b.items)
    if isinstance(b, Table):
        head = "".join(f"<th>{_cell_html(h)}</th>" for h in b.header)
        body = "".join("<tr>" + "".join(f"<td>{_cell_html(c)}</td>" for c in r) + "</tr>"
                       for r in b.rows)
        cap = f"<caption>{rml.text_to_html(b.caption)}</caption>" if b.caption else ""
        return f'<table class="data">{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'
    if isinstance(b, Figure):
        return (f'<figure id="fig-{b.name}">{b.svg}<figcaption>{rml.text_to_html(b.caption)}'
                f"</figcaption></figure>")
    if isinstance(b, Code):
        return f"<pre><code>{html_text(b.text)}</code></pre>"
    raise TypeError(f"unknown block {type(b).__name__}")


def _numbered(doc: Document):
    for i, s in enumerate(doc.sections, 1):
        yield str(i), s


def _section_html(num: str, s: Section, level: int) -> str:
    item = f'<span class="item">(item {html_text(s.item)})</span>' if s.item else ""
    out = [f'<section id="s{num}"><h{level}>{num} {rml.text_to_html(s.title)}{item}</h{level}>']
    out += [_block_html(b, level) for b in s.blocks]
    for j, sub in enumerate(s.subsections, 1):
        out.append(_section_html(f"{num}.{j}", sub, level + 1))
    out.append("</section>")
    return "\n".join(out)


def to_html(doc: Document) -> str:
    toc = "".join(f'<li><a href="#s{n}">{rml.text_to_html(s.title)}</a></li>'
                  for n, s in _numbered(doc))
    body = "\n".join(_section_html(n, s, 2) for n, s in _numbered(doc))
    return (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f"<title>{html_text(one_line(doc.title))}</title>\n<style>{CSS}</style>\n</head>\n<body>\n"
            f"<h1>{html_text(doc.title)}</h1>\n<p class=\"subtitle\">{rml.text_to_html(doc.subtitle)}</p>\n"
            f"<nav><ol>{toc}</ol></nav>\n{body}\n</body>\n</html>\n")


def html_fragment(doc: Document) -> str:
    """The document's sections as HTML to embed in a page (a notebook's output): no
    head, no style sheet, the figures inline."""
    body = "\n".join(_section_html(n, s, 3) for n, s in _numbered(doc))
    return (f'<div class="setpoint"><p><strong>{html_text(doc.title)}</strong> — '
            f"{rml.text_to_html(doc.subtitle)}</p>\n{body}\n</div>")


# ---------------------------------------------------------------- LaTeX
PREAMBLE = r"""\documentclass[11pt,a4paper]{article}
\usepackage[T1]{fontenc}
\usepackage[utf8]{inputenc}
\usepackage[margin=2.2cm]{geometry}
\usepackage{amsmath,amssymb}
\usepackage{graphicx}
\usepackage{booktabs}
\usepackage{longtable}
\usepackage{float}
\usepackage{xcolor}
\usepackage[hidelinks]{hyperref}
\allowdisplaybreaks
\setlength{\parindent}{0pt}
\setlength{\parskip}{0.5em}
\newcommand{\note}[1]{\par\noindent\fcolorbox{orange}{yellow!10}{\parbox{0.96\linewidth}{#1}}\par}
\newsavebox{\spfit}
% A display shrunk to the line only when it is wider (long symbolic results)
\newcommand{\fitdisplay}[1]{\sbox{\spfit}{$\displaystyle\begin{aligned}#1\end{aligned}$}%
\[\ifdim\wd\spfit>\linewidth\resizebox{\linewidth}{!}{\usebox{\spfit}}\else\usebox{\spfit}\fi\]}
"""


def _cell_tex(c) -> str:
    if isinstance(c, tuple):
        return ", ".join(_cell_tex(x) for x in c)
    if isinstance(c, sp.Basic):
        return "$" + rl.expr_to_latex(c) + "$"
    return rl.text_to_latex(str(c))


def _cell_len(c) -> float:
    if isinstance(c, tuple):
        return sum(_cell_len(x) for x in c) + 2 * len(c)
    if isinstance(c, sp.Basic):
        from ..render.layout import width
        return width(c)
    return len(str(c))


def _col_specs(t: Table) -> str:
    """Columns as wide as their text, until the table would not fit: then the
    widest prose columns wrap (p{...})."""
    n = len(t.header)
    widths = [max([_cell_len(t.header[j])] + [_cell_len(r[j]) for r in t.rows]) for j in range(n)]
    prose = [j for j in range(n) if any(isinstance(r[j], (str, tuple)) for r in t.rows)]
    specs = ["l"] * n
    budget = 78.0 if n <= 4 else 88.0          # characters (tables with many columns are \small)
    while sum(widths) + 2 * n > budget:
        wide = [k for k in prose if widths[k] > 0.3 * budget]
        if not wide:
            break
        j = max(wide, key=lambda k: widths[k])
        prose.remove(j)
        share = max(0.26, min(0.45, 0.8 * (budget - (sum(widths) - widths[j]) - 2 * n) / budget))
        specs[j] = r"p{%.2f\linewidth}" % share
        widths[j] = share * budget
    return "".join(specs)


FIT_ROWS = 12     # longer displays stay align* (they may need a page break)
_ALIGN = re.compile(r"\\begin\{align\*\}\n(.*?)\n\\end\{align\*\}", re.S)


def _fit(m: re.Match) -> str:
    """An align* of at most FIT_ROWS rows as one box, scaled down only when wider than
    the line (a long symbolic eigenvalue or transfer function would otherwise run off
    the page); longer ones stay align*, which may break across pages."""
    body = m.group(1)
    if body.count("\\\\") > FIT_ROWS:
        return m.group(0)
    return "\\fitdisplay{\n" + body + "\n}"


def _fit_displays(tex: str) -> str:
    return _ALIGN.sub(_fit, tex)


def _block_tex(b) -> str:
    if isinstance(b, Step):
        return _fit_displays(rl.step_to_latex(b))
    if isinstance(b, Para):
        return rl.text_to_latex(b.text) + "\n"
    if isinstance(b, Note):
        return r"\note{" + rl.text_to_latex(b.text) + "}\n"
    if isinstance(b, Math):
        body = " \\\\[4pt]\n".join(rl.math_to_latex(m) for m in b.items)
        return _fit_displays("\\begin{align*}\n" + body + "\n\\end{align*}\n")
    if isinstance(b, Table):
        cols = _col_specs(b)
        head = " & ".join(_cell_tex(h) for h in b.header) + r" \\"
        rows = "\n".join(" & ".join(_cell_tex(c) for c in r) + r" \\" for r in b.rows)
        cap = (r"\caption*{" + rl.text_to_latex(b.caption) + "}\\\\\n") if b.caption else ""
        size = ("{\\small\n", "}\n") if len(b.header) >= 5 else ("", "")
        return (size[0] + "\\begin{longtable}{" + cols + "}\n" + cap + "\\toprule\n" + head
                + "\n\\midrule\n" + rows + "\n\\bottomrule\n\\end{longtable}\n" + size[1])
    if isinstance(b, Figure):
        return ("\\begin{figure}[htbp]\n\\centering\n\\includegraphics[width=" + f"{b.width:.2f}"
                + "\\linewidth]{figures/" + b.name + ".pdf}\n\\caption{" + rl.text_to_latex(b.caption)
                + "}\n\\end{figure}\n")
    if isinstance(b, Code):
        # not lstlisting: its text is verbatim, and a line \end{lstlisting} would end it
        return ("\\begin{flushleft}\\ttfamily\n" + " \\\\\n".join(
            latex_text(line) for line in b.text.split("\n")) + "\n\\end{flushleft}\n")
    raise TypeError(f"unknown block {type(b).__name__}")


def _section_tex(s: Section, depth: int) -> str:
    cmd = ["section", "subsection", "subsubsection"][min(depth, 2)]
    item = f" \\hfill{{\\normalfont\\small (item {rl.text_to_latex(s.item)})}}" if s.item else ""
    out = ["\\" + cmd + "{" + rl.text_to_latex(s.title) + item + "}"]
    out += [_block_tex(b) for b in s.blocks]
    out += [_section_tex(sub, depth + 1) for sub in s.subsections]
    return "\n".join(out)


def to_latex(doc: Document) -> str:
    return (PREAMBLE.replace(r"\usepackage{caption}", "") + "\\usepackage{caption}\n"
            + "\\title{" + rl.text_to_latex(doc.title) + "}\n\\author{}\n\\date{"
            + rl.text_to_latex(doc.subtitle) + "}\n\\begin{document}\n\\maketitle\n\\tableofcontents\n\n"
            + "\n".join(_section_tex(s, 0) for s in doc.sections) + "\n\\end{document}\n")


def latex_fragment(doc: Document) -> str:
    """The document's sections as a LaTeX body (amsmath, booktabs, longtable), for a
    notebook exported to LaTeX; figures are left out (they are files of a report)."""
    bare = [Section(s.title, tuple(b for b in s.blocks if not isinstance(b, Figure)), s.item,
                    s.subsections) for s in doc.sections]
    return "\n".join(_section_tex(s, 1) for s in bare) + "\n"


# ---------------------------------------------------------------- Markdown
def _cell_md(c) -> str:
    if isinstance(c, tuple):
        return ", ".join(_cell_md(x) for x in c)
    if isinstance(c, sp.Basic):
        return "$" + rl.expr_to_latex(c) + "$"
    return rmd.text_to_markdown(str(c)).replace("|", r"\|")


def _block_md(b, level: int, src=None) -> str:
    if isinstance(b, Step):
        return rmd.step_to_markdown(b, level=min(level + 1, 6))
    if isinstance(b, Para):
        return rmd.text_to_markdown(b.text) + "\n"
    if isinstance(b, Note):
        return "> **Note.** " + rmd.text_to_markdown(b.text) + "\n"
    if isinstance(b, Math):
        return "\n\n".join(rmd.math_to_markdown(m) for m in b.items) + "\n"
    if isinstance(b, Table):
        out = []
        if b.caption:
            out.append("*" + rmd.text_to_markdown(b.caption) + "*\n")
        out.append("| " + " | ".join(_cell_md(h) for h in b.header) + " |")
        out.append("|" + "|".join("---" for _ in b.header) + "|")
        out += ["| " + " | ".join(_cell_md(c) for c in r) + " |" for r in b.rows]
        return "\n".join(out) + "\n"
    if isinstance(b, Figure):
        return (f"![{markdown_text(b.caption)}]({(src or _figure_src)(b)})\n\n"
                f"*{rmd.text_to_markdown(b.caption)}*\n")
    if isinstance(b, Code):
        return markdown_block(b.text, b.language)
    raise TypeError(f"unknown block {type(b).__name__}")


def _figure_src(b: Figure) -> str:
    return f"figures/{b.name}.svg"


def _inline_src(b: Figure) -> str:
    import base64
    return "data:image/svg+xml;base64," + base64.b64encode(b.svg.encode()).decode("ascii")


def _section_md(num: str, s: Section, level: int, src=_figure_src) -> str:
    item = f" *(item {markdown_text(s.item)})*" if s.item else ""
    out = ["#" * level + f" {num} " + rmd.text_to_markdown(s.title) + item, ""]
    out += [_block_md(b, level, src) for b in s.blocks]
    for j, sub in enumerate(s.subsections, 1):
        out.append(_section_md(f"{num}.{j}", sub, level + 1, src))
    return "\n".join(out)


def to_markdown(doc: Document) -> str:
    return (f"# {markdown_text(doc.title)}\n\n*{rmd.text_to_markdown(doc.subtitle)}*\n\n"
            + "\n".join(_section_md(n, s, 2) for n, s in _numbered(doc)))


def markdown_fragment(doc: Document) -> str:
    """The document's sections as Markdown for a notebook: the figures inline (data
    URIs), since a notebook has no figures/ directory beside it."""
    return (f"**{markdown_text(doc.title)}** — {rmd.text_to_markdown(doc.subtitle)}\n\n"
            + "\n".join(_section_md(n, s, 3, _inline_src) for n, s in _numbered(doc)))
