"""setpoint: from the equations of a nonlinear plant to a verified controller.

    import setpoint
    model = setpoint.load_model("examples/rov.toml")
    a = setpoint.analyze(model)
    d = setpoint.design_controller(a)        # a readable summary in Jupyter
    d.to_control()                           # python-control, if installed

Every name loads on first use: the analysis pulls in SymPy and NumPy, simulation,
design and reports SciPy and matplotlib; ``import setpoint`` (and the command line,
before it has parsed its arguments) pays for none of them.  python-control and
pandas are optional (``pip install 'setpoint[control,pandas]'``).
"""

from .errors import (DesignError, EquilibriumError, ExpressionError, MissingDependencyError,
                     ModelError, OutputExistsError, SetpointError, SolverError,
                     SymbolicTimeout)

__version__ = "0.1.0"

_LAZY = {
    # the workflow (setpoint.workflow): one function per command
    "load_model": "setpoint.workflow",
    "analyze": "setpoint.workflow",
    "design_controller": "setpoint.workflow",
    "simulate": "setpoint.workflow",
    "sweep": "setpoint.workflow",
    "phase_portrait": "setpoint.workflow",
    "write_report": "setpoint.workflow",
    "export_c": "setpoint.export",
    "model_from_text": "setpoint.modelfile",
    "as_controller": "setpoint.controller",
    # the result types
    "Model": "setpoint.model",
    "Analysis": "setpoint.analysis",
    "OperatingPoint": "setpoint.equilibrium",
    "LinearModel": "setpoint.linearize",
    "TransferFunction": "setpoint.transfer",
    "Controller": "setpoint.controller",
    "Design": "setpoint.design.designer",
    "Simulation": "setpoint.results",
    "Sweep": "setpoint.results",
    "PhasePortrait": "setpoint.results",
    "PhasePlane": "setpoint.results",
    "Trajectory": "setpoint.sim.trajectory",
}

_ERRORS = ["SetpointError", "ModelError", "ExpressionError", "EquilibriumError",
           "SolverError", "SymbolicTimeout", "DesignError", "OutputExistsError",
           "MissingDependencyError"]

__all__ = list(_LAZY) + _ERRORS


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value          # the next access is a plain attribute
        return value
    raise AttributeError(f"module 'setpoint' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
