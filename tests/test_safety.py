"""A model file is data: nothing in src may hand text to eval/exec/sympify/parse_expr."""

import re

import pytest

from .conftest import ROOT

FORBIDDEN = re.compile(r"\b(sympify|parse_expr|eval|exec)\s*\(")


@pytest.mark.slow
def test_no_code_executing_calls_in_sources():
    offenders = []
    for path in sorted((ROOT / "src" / "setpoint").rglob("*.py")):
        for n, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            if FORBIDDEN.search(code) and "def " not in code:
                offenders.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not offenders, "\n".join(offenders)
