"""setpoint: from the equations of a nonlinear plant to a verified controller."""

from .errors import (DesignError, EquilibriumError, ExpressionError, ModelError,
                     OutputExistsError, SetpointError, SolverError, SymbolicTimeout)
from .modelfile import load_model, model_from_text

__version__ = "0.1.0"

__all__ = [
    "load_model", "model_from_text",
    "SetpointError", "ModelError", "ExpressionError", "EquilibriumError", "SolverError",
    "SymbolicTimeout", "DesignError", "OutputExistsError",
]
