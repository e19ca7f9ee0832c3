"""A JSON document written as it is made (a sweep of 10⁶ runs); no SymPy, so a sweep
from a stored plan starts without it."""

from __future__ import annotations

from .jsonencode import dumps


class StreamedDocument:
    """A JSON object written as it is made: the keys known first, then one list
    an entry at a time, then the keys known only at the end (a sweep's counts).
    The text is exactly ``jsonencode.dumps`` of the whole object with the keys in that
    order, but only one entry is ever in memory: a study of 10⁶ runs writes its
    runs list as they finish."""

    def __init__(self, out, head: dict, key: str):
        self.out, self._first = out, True
        text = dumps(head)
        self.out.write(text[:-1] + (", " if head else "") + dumps(key) + ": [")

    def entries(self, items) -> None:
        parts = []
        for item in items:
            parts.append(("" if self._first else ", ") + dumps(item))
            self._first = False
        self.out.write("".join(parts))

    def close(self, tail: dict) -> None:
        text = dumps(tail)
        self.out.write("]" + (", " + text[1:] if tail else "}") + "\n")
        self.out.flush()
