"""Every command checks all of its output paths (there without --force, the directory
missing, a directory where a file goes) before any of the work, through the CLI.

A model whose design would fail (no [requirements]) proves the order for design: the
output error must come first, and nothing may be written."""

from .conftest import ROOT, run_cli

SPRING = ROOT / "tests" / "plants" / "spring.toml"     # two states, no requirements
PLANES = ("--plane", "x,x'", "--plane", "x',x", "--start", "x=1")


def _refused(res, command: str, needle: str) -> None:
    assert "Traceback" not in res.stderr, res.stderr
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    assert f"setpoint {command}: error:" in res.stderr and needle in res.stderr, res.stderr
    assert "hint:" in res.stderr


def test_sweep_refuses_its_second_figure_before_the_first_run(tmp_path):
    model = SPRING
    (tmp_path / "s-c.svg").write_text("mine")
    res = run_cli("sweep", model, "--vary", "k=1,2", "--vary", "c=0.1,0.2", "--plot",
                  tmp_path / "s.svg", cwd=tmp_path)
    _refused(res, "sweep", "s-c.svg: already exists")
    assert not (tmp_path / "s-k.svg").exists()          # the first figure was not written
    assert res.stdout == ""                              # and no run was made
    assert (tmp_path / "s-c.svg").read_text() == "mine"


def test_sweep_refuses_a_figure_in_a_missing_directory(tmp_path):
    res = run_cli("sweep", SPRING, "--samples", "2", "--perturb", "k=0.1",
                  "--plot", tmp_path / "no" / "mc.svg", cwd=tmp_path)
    _refused(res, "sweep", "does not exist")
    assert "mkdir -p" in res.stderr and not (tmp_path / "no").exists()


def test_simulate_refuses_an_existing_figure_before_writing_the_csv(tmp_path):
    (tmp_path / "run.svg").write_text("mine")
    res = run_cli("simulate", SPRING, "--csv", tmp_path / "run.csv", "--plot",
                  tmp_path / "run.svg", cwd=tmp_path)
    _refused(res, "simulate", "run.svg: already exists")
    assert not (tmp_path / "run.csv").exists()


def test_simulate_refuses_a_directory_where_the_csv_goes(tmp_path):
    res = run_cli("simulate", SPRING, "--csv", tmp_path, cwd=tmp_path)
    _refused(res, "simulate", "this is a directory")


def test_phase_refuses_its_second_plane_before_the_runs(tmp_path):
    (tmp_path / "p-xd-x.svg").write_text("mine")
    res = run_cli("phase", SPRING, *PLANES, "--plot", tmp_path / "p.svg", cwd=tmp_path)
    _refused(res, "phase", "p-xd-x.svg: already exists")
    assert not (tmp_path / "p-x-xd.svg").exists()


def test_phase_with_force_replaces_both_planes(tmp_path):
    (tmp_path / "p-xd-x.svg").write_text("mine")
    res = run_cli("phase", SPRING, *PLANES, "--plot", tmp_path / "p.svg", "--force",
                  cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "p-xd-x.svg").read_text().lstrip().startswith("<?xml")
    assert (tmp_path / "p-x-xd.svg").exists()


def test_design_checks_latex_and_every_figure_before_designing(tmp_path):
    model = SPRING                 # no [requirements]: designing would fail
    (tmp_path / "d-root_locus.svg").write_text("mine")
    res = run_cli("design", model, "--latex", tmp_path / "d.tex", "--plot", tmp_path / "d.svg",
                  cwd=tmp_path)
    _refused(res, "design", "d-root_locus.svg: already exists")
    assert not (tmp_path / "d.tex").exists()
    for option, name in (("--latex", "d.tex"), ("--plot", "d.svg")):
        res = run_cli("design", model, option, tmp_path / "no" / name, cwd=tmp_path)
        _refused(res, "design", "does not exist")
        assert not (tmp_path / "no").exists()


def test_report_checks_its_directory_before_the_computation(tmp_path):
    model = SPRING
    res = run_cli("report", model, "-o", tmp_path / "no" / "report", cwd=tmp_path)
    _refused(res, "report", "does not exist")
    (tmp_path / "afile").write_text("mine")
    res = run_cli("report", model, "-o", tmp_path / "afile", cwd=tmp_path)
    _refused(res, "report", "a directory is needed here")
    assert (tmp_path / "afile").read_text() == "mine"
