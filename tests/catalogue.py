"""The test plants: every model file of tests/plants/ and tests/plants/sim/, each once,
with the source of its reference values.

tests/test_catalogue.py checks that this list and the directories agree (a new plant
file is listed here, a removed one leaves), that no physical plant is here twice under
two names, and that every plant marked ``design`` has [requirements].  The design
plants are the ones whose design python-control's ``step_info`` referees
(tests/test_step_info_referee.py).

tests/plants/fuzzed/ holds fuzzer finds (inputs, not plants: tests/test_stage_errors.py)
and tests/plants/hardware/ the sampled-data plants of tests/sampled_reference.py; they
are not listed.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

DIR = Path(__file__).resolve().parent / "plants"

# where the reference values come from
TEXTBOOK = ("tests/test_analysis_textbook_plants.py: f and h by hand from the physics "
            "(Euler–Lagrange on paper), scipy.optimize, central differences, numpy, "
            "python-control ss2tf + minreal, scipy.linalg.expm")
EDGE = "tests/test_analysis_equilibrium_edge_cases.py: the same reference as TEXTBOOK"
JORDAN = ("tests/test_analysis_jordan_and_mimo_plants.py: SymPy Jacobians of hand-written "
          "equations, numpy, the Rosenbrock pencil, scipy solve_ivp DOP853")
NONLINEAR_DESIGN = ("tests/test_design_strongly_nonlinear_plants.py: plant and Jacobians by "
                    "hand, the loop in tests/reference_loop.py (python-control, solve_ivp)")
DIFFICULT_DESIGN = ("tests/test_design_difficult_loops.py: plant and Jacobians by hand, the "
                    "loop in tests/reference_loop.py (python-control, solve_ivp)")
REQUIREMENTS = ("tests/test_design_plants.py: the model's [requirements] on setpoint's "
                "nonlinear closed-loop simulation; G(s) in closed form in the file's comment")
PRACTICAL = ("tests/test_design_practical_plants.py: the model's [requirements] on setpoint's "
             "nonlinear closed-loop simulation; poles and gains from the file's comment")
SIM = ("tests/test_sim_crosscheck.py: the right-hand side by hand in NumPy, scipy solve_ivp "
       "DOP853 at rtol 1e-10")
CLI = "none: a small model for the command-line tests (tests/test_cli_options.py and others)"


@dataclass(frozen=True)
class Plant:
    file: str              # path under tests/plants/
    reference: str         # the source of its reference values
    design: bool = False   # a design test plant (its design is refereed by step_info)

    @property
    def path(self) -> Path:
        return DIR / self.file

    @property
    def stem(self) -> str:
        return Path(self.file).stem

    @property
    def title(self) -> str:
        """The model's ``name``."""
        return tomllib.loads(self.path.read_text(encoding="utf-8"))["name"]


def _all(reference: str, *files: str, design: bool = False) -> list[Plant]:
    return [Plant(f + ".toml", reference, design) for f in files]


PLANTS: tuple[Plant, ...] = tuple(
    _all(TEXTBOOK, "msd", "double_integrator", "oscillator", "pendulum_hanging",
         "pendulum_upright_lagrange", "double_pendulum", "tanks", "feedthrough", "transcendental",
         "duffing", "hidden_mode", "nmp", "triple", "integrators", "resonant_chain", "critical",
         "twin", "rate_output", "rov_like", "pure_gain", "pvtol", "cstr", "van_der_pol",
         "furuta", "two_mass", "boost", "thermal_chain", "thruster", "maglev")
    # analysed by hand in TEXTBOOK and designed in PRACTICAL
    + _all(TEXTBOOK, "dc_motor_speed", "ball_beam", design=True)
    + _all(EDGE, "chain3", "lagrange3", "nonlinear_input", "heated_draining_tank", "toggle",
           "marginal", "cancel")
    + _all(JORDAN, "spring_pendulum", "twin_resonators", "tank_cascade3", "absorber",
           "tunnel_diode", "servo_friction")
    + _all(NONLINEAR_DESIGN, "duffing_spring", "thermal_tanh", "unstable_first_order",
           "pendulum_motor", "drum_level", design=True)
    + _all(DIFFICULT_DESIGN, "reactor_minutes", "galvo_flexure", "exothermic_cstr",
           "hydro_turbine", "quad_altitude", "antenna_azimuth", design=True)
    + _all(REQUIREMENTS, "pendulum_upright", "unstable_lhp_zero", "rhp_zero", "flexible",
           "tank", "cubic_actuator", design=True)
    + _all(PRACTICAL, "cartpole_position", "heated_tank", "van_de_vusse", "flexible_shaft",
           design=True)
    + _all(CLI, "spring")
    + _all(SIM, *("sim/" + n for n in ("blowup", "builtin_names", "chain6", "derived",
                                        "disturbed", "pi_loop", "sqrt_negative", "step_inputs")))
)

DESIGN_PLANTS: tuple[Plant, ...] = tuple(p for p in PLANTS if p.design)


def plant(stem: str) -> Plant:
    """The catalogue's entry for tests/plants/STEM.toml."""
    return next(p for p in PLANTS if p.stem == stem)
