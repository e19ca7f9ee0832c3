"""Fast simulation: one compiled right-hand side for every open- and closed-loop run.

The model's f and h become C (sympy.ccode), appended to an adaptive
Dormand–Prince 5(4) integrator with dense output, compiled once with the C
compiler and cached on disk; parameters, inputs, ū, ȳ, references and the
controller matrices are runtime arrays, so a whole study runs on one compile.

Names load on first use, so ``setpoint.sim.plan`` (which runs a stored batch
with NumPy alone) does not pull in SymPy.
"""

_LAZY = {"simulate": "api", "simulate_batch": "api", "simulate_closed_loop": "api",
         "closed_loop_batch": "api", "Trajectory": "trajectory",
         "simulate_sampled": "sampled", "sampled_closed_loop_batch": "sampled"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["simulate", "simulate_batch", "simulate_closed_loop", "closed_loop_batch",
           "Trajectory", "simulate_sampled", "sampled_closed_loop_batch"]
