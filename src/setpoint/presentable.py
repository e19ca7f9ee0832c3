"""How a result shows itself: a one-line ``repr`` and, in Jupyter, its derivation.

The result types (Model, Analysis, Design, Simulation, Sweep, PhasePortrait) inherit
this mixin; what each one shows lives in ``setpoint.notebook``, imported on first
display, so a result costs nothing until it is shown.  The derivation is built once
per result (Jupyter asks for HTML, Markdown and LaTeX of every output) by the
report's own section builders and writers: showing a result computes nothing new.
"""

from __future__ import annotations

from functools import cached_property


class Presentable:
    """``repr``: one line (``<Design ROV submarine: unity feedback C(s), MEETS>``);
    ``_repr_html_``, ``_repr_markdown_``, ``_repr_latex_``: the derivation and figures."""

    def __repr__(self) -> str:
        from . import notebook
        return notebook.summary(self)

    @cached_property
    def _document(self):
        from . import notebook
        return notebook.document(self)

    def _repr_html_(self) -> str:
        from .report import writers
        return writers.html_fragment(self._document)

    def _repr_markdown_(self) -> str:
        from .report import writers
        return writers.markdown_fragment(self._document)

    def _repr_latex_(self) -> str:
        from .report import writers
        return writers.latex_fragment(self._document)
