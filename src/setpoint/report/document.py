"""The report as data: sections of blocks, written out by each writer.

Sections are built once from what setpoint computed; the HTML, LaTeX and
Markdown writers only decide how each block looks, so the three say the
same thing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from ..steps import Relation, Step


@dataclass(frozen=True)
class Para:
    text: str                    # prose; model names become math in every writer


@dataclass(frozen=True)
class Math:
    items: tuple[Relation | sp.Basic, ...]


@dataclass(frozen=True)
class Table:
    header: tuple[str, ...]
    rows: tuple[tuple[object, ...], ...]   # str (prose) or SymPy object (math)
    caption: str = ""


@dataclass(frozen=True)
class Figure:
    name: str                    # file stem: figures/<name>.svg and .pdf
    caption: str
    svg: str
    pdf: bytes
    width: float = 0.9           # fraction of the text width in print


@dataclass(frozen=True)
class Code:
    text: str
    language: str = ""


@dataclass(frozen=True)
class Note:
    """Something the reader must know is missing (and why)."""

    text: str


Block = Para | Math | Table | Figure | Code | Note | Step


@dataclass(frozen=True)
class Section:
    title: str
    blocks: tuple[Block, ...]
    item: str = ""               # the founding documents' item it answers ("1a", "2.1")
    subsections: tuple["Section", ...] = ()


@dataclass(frozen=True)
class Document:
    title: str
    subtitle: str
    sections: tuple[Section, ...]
    files: tuple[tuple[str, str], ...] = field(default_factory=tuple)  # (name, what) listing

    def figures(self):
        def walk(secs):
            for s in secs:
                for b in s.blocks:
                    if isinstance(b, Figure):
                        yield b
                yield from walk(s.subsections)
        return list(walk(self.sections))
