"""python-control's ``step_info`` referees setpoint's step figures on every design test
plant of tests/catalogue.py (the ROV: tests/test_design_rov.py).

For each plant the design `setpoint design` makes (tests/reference_loop.designed: the
library call the command makes) is taken as it is; its linear and its nonlinear
verification columns come from one step-figure function (setpoint.response), and
``step_info`` on the very same samples with the same band and final value must give
setpoint's MATLAB-definition figures to rounding and the reported figures to within a
sample interval (tests/reference_loop.step_info_agrees).
"""

import pytest

from .catalogue import DESIGN_PLANTS
from .reference_loop import designed, step_info_agrees

pytest.importorskip("control")
pytestmark = pytest.mark.slow      # a design per plant (10-180 s each)


# the xdist group keeps a plant's tests on one worker (scripts/test.sh: --dist loadgroup),
# where designed() has the design already
@pytest.mark.parametrize("stem", [pytest.param(p.stem, marks=pytest.mark.xdist_group(p.stem))
                                  for p in DESIGN_PLANTS])
def test_step_info_agrees_on_the_linear_and_the_nonlinear_column(stem):
    d = designed(stem)
    band = d.analysis.model.sections.requirements.settling_band
    assert d.linear is not None and d.linear.t is not None, "no linear reference step"
    step_info_agrees(d.linear, band)
    assert d.nonlinear is not None and d.nonlinear.t is not None, d.nonlinear
    step_info_agrees(d.nonlinear, band)
    # one definition for both columns: the same figure keys, read by the same rule
    assert d.linear.figures.keys() == d.nonlinear.figures.keys()
