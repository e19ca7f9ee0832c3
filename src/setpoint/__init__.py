"""setpoint: from the equations of a nonlinear plant to a verified controller.

    from setpoint import load_model, analyze
    a = analyze(load_model("examples/rov.toml"))
    a.tf("F", "y").poles

Every name loads on first use: the analysis pulls in SymPy and NumPy, simulation,
design and reports SciPy, python-control or matplotlib; ``import setpoint`` (and the
command line, before it has parsed its arguments) pays for none of them.
"""

from .errors import (DesignError, EquilibriumError, ExpressionError, ModelError,
                     OutputExistsError, SetpointError, SolverError, SymbolicTimeout)

__version__ = "0.1.0"

_LAZY = {
    "load_model": ("setpoint.modelfile", "load_model"),
    "model_from_text": ("setpoint.modelfile", "model_from_text"),
    "analyze": ("setpoint.analysis", "analyze"),
    "Analysis": ("setpoint.analysis", "Analysis"),
    "simulate": ("setpoint.sim", "simulate"),
    "simulate_closed_loop": ("setpoint.sim", "simulate_closed_loop"),
    "design_controller": ("setpoint.design.designer", "design"),
    "build_report": ("setpoint.report.build", "build"),
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'setpoint' has no attribute {name!r}")


__all__ = [
    "load_model", "model_from_text", "analyze", "Analysis",
    "simulate", "simulate_closed_loop", "design_controller", "build_report",
    "SetpointError", "ModelError", "ExpressionError", "EquilibriumError", "SolverError",
    "SymbolicTimeout", "DesignError", "OutputExistsError",
]
