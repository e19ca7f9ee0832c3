"""setpoint's one linear-systems layer: a time base, a state-space type with named
signals, a numeric transfer function, connections and margins.

    from setpoint import lti
    G = lti.TransferFunction((1.0,), (1.0, 1.0), input="u", output="y")
    L = 10 * G
    lti.margins(L).phase_margin
    T = lti.feedback(L.to_state_space())          # r → y
    T.frequency_response([1.0])

Everything is NumPy/SciPy; python-control is reached only through ``to_control`` /
``StateSpace.from_lti`` (setpoint.interop), imported when asked for.
"""

from .arrays import read_only
from .connect import feedback, parallel, series
from .margins import Margins, margins
from .response import step_at, step_response
from .roots import cluster_roots, polynomial_roots
from .state_space import StateSpace
from .timebase import CONTINUOUS, TimeBase, timebase_of
from .transfer_function import BodeFactor, TransferFunction, bode_factors

__all__ = ["CONTINUOUS", "BodeFactor", "Margins", "StateSpace", "TimeBase", "TransferFunction",
           "bode_factors", "cluster_roots", "feedback", "margins", "parallel",
           "polynomial_roots", "read_only", "series", "step_at", "step_response",
           "timebase_of"]
