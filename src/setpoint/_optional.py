"""Optional packages, imported where a function needs them, with a clear error."""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import MissingDependencyError


def require(module: str, extra: str, what: str) -> ModuleType:
    """Import ``module``, or raise MissingDependencyError saying what to install for
    ``what`` (``extra``: the setpoint extra that brings it)."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingDependencyError(
            f"{what} needs {module}, which is not installed",
            hint=f"pip install {module}   (or: pip install 'setpoint[{extra}]')") from None
