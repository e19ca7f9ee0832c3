"""Conformance of the CLI with model-format.md and json-output.md, found by a sweep
through the real entry point."""

import json
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_phase_with_an_unknown_and_inputs_at_the_operating_point(cli, tmp_path):
    # model-format.md: unknowns are fixed by the operating point; the ROV's F_L is one.
    # The phase field must use F_L-bar and hold F at F-bar (as the simulation does),
    # so the operating point (theta = pi/4, theta' = 0) is an equilibrium of the plane.
    # The runs leave theta at rest (only z is perturbed): the plane still gets an area.
    r = cli("phase", EXAMPLES / "rov.toml", "--plane", "theta,theta'", "--points", "51",
                "--t-final", "2", "--no-family", "--plot", tmp_path / "p.svg", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    eq = doc["planes"][0]["equilibria"]
    assert len(eq) == 1 and abs(eq[0][0] - 0.7853981634) < 1e-8 and abs(eq[0][1]) < 1e-8
