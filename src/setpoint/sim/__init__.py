"""Fast simulation: one compiled right-hand side for every open- and closed-loop run.

The model's f and h become C (sympy.ccode), appended to an adaptive
Dormand–Prince 5(4) integrator with dense output, compiled once with the C
compiler and cached on disk; parameters, inputs, ū, ȳ, references and the
controller matrices are runtime arrays, so a whole study runs on one compile.
"""

from .api import closed_loop_batch, simulate, simulate_batch, simulate_closed_loop
from .trajectory import Trajectory

__all__ = ["simulate", "simulate_batch", "simulate_closed_loop", "closed_loop_batch",
           "Trajectory"]
