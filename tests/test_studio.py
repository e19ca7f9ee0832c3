"""setpoint studio without a browser: the messages it refuses, the [controller] it
writes back, the token it requires, and that its numbers are `setpoint design`'s."""
import json
import math
import os
import signal
import subprocess
import sys
import tomllib
import urllib.error
import urllib.request

import pytest

from tests.conftest import EXAMPLES, ROOT

from setpoint.lti import TransferFunction
from setpoint.studio import modelsave, protocol

ROV = (EXAMPLES / "rov.toml").read_text()
OK = {"zeros": [[-0.5, 0]], "poles": [[0, 0], [-5, 0]], "gain": 12.0}


# ------------------------------------------------------------------ messages
def _msg(**kw) -> bytes:
    return json.dumps({"controller": OK, "amplitude": 1.0, **kw}).encode()


def test_a_valid_message_gives_the_controller_with_its_conjugate_roots():
    s, a = protocol.request(json.dumps({"controller": {
        "zeros": [[-1, 2]], "poles": [[0, 0], [-3, 0], [-4, 0]], "gain": 2}, "amplitude": 0.5}).encode())
    assert s.zeros == (complex(-1, 2), complex(-1, -2)) and len(s.poles) == 3
    assert (s.gain, a) == (2.0, 0.5)


HOSTILE = {
    "not JSON": b"{controller:",
    "not UTF-8": b"\xff\xfe{}",
    "a list": b"[1, 2]",
    "NaN": b'{"controller": {"zeros": [], "poles": [], "gain": NaN}, "amplitude": 1}',
    "Infinity": b'{"controller": {"zeros": [], "poles": [], "gain": 1}, "amplitude": Infinity}',
    "1e400": b'{"controller": {"zeros": [], "poles": [], "gain": 1e400}, "amplitude": 1}',
    "a string gain": _msg(controller={**OK, "gain": "12"}),
    "a bool gain": _msg(controller={**OK, "gain": True}),
    "gain 0": _msg(controller={**OK, "gain": 0}),
    "a huge root": _msg(controller={**OK, "poles": [[-1e300, 0]]}),
    "im below 0": _msg(controller={**OK, "poles": [[-1, -2]]}),
    "a root of 3 numbers": _msg(controller={**OK, "poles": [[-1, 0, 0]]}),
    "an improper C(s)": _msg(controller={**OK, "zeros": [[-1, 0], [-2, 0]], "poles": [[-3, 0]]}),
    "too many roots": _msg(controller={**OK, "poles": [[-1, 0]] * 100}),
    "an unknown key": _msg(path="/etc/passwd"),
    "a key in the controller": _msg(controller={**OK, "file": "x"}),
    "no amplitude": json.dumps({"controller": OK}).encode(),
    "amplitude 0": _msg(amplitude=0),
    "deep nesting": b'{"controller": ' + b"[" * 100_000 + b"]" * 100_000 + b"}",
    "too large": b" " * (protocol.MAX_BYTES + 1),
}


@pytest.mark.parametrize("body", HOSTILE.values(), ids=HOSTILE.keys())
def test_a_hostile_message_is_a_message_error(body):
    with pytest.raises(protocol.MessageError):
        protocol.request(body)


# ------------------------------------------------------------------ the model file
def test_transfer_text_reads_back_as_the_same_controller():
    from setpoint.controller import transfer_function_from_text
    tf = TransferFunction.zpk([complex(-0.11, 0.17), complex(-0.11, -0.17), -0.1266, 0.0],
                [-10.99, -10.53, -1.389, complex(-2, 3), complex(-2, -3)], -5826.5)
    back = TransferFunction(*transfer_function_from_text(modelsave.transfer_text(tf)))
    for a, b in ((tf.num, back.num), (tf.den, back.den)):
        assert len(a) == len(b) and all(math.isclose(x, y, rel_tol=1e-12, abs_tol=1e-12)
                                        for x, y in zip(a, b))


def test_saving_replaces_only_the_transfer_function_line():
    out = modelsave.with_controller(ROV, {"transfer_function": "2*(s + 1)/(s + 3)"})
    old, new = ROV.splitlines(), out.splitlines()
    changed = [(a, b) for a, b in zip(old, new) if a != b]
    assert len(old) == len(new) and len(changed) == 1
    assert changed[0][1] == 'transfer_function = "2*(s + 1)/(s + 3)"'
    assert "# The exam's sisotool controller (item 2d)." in out


def test_saving_keeps_a_comment_after_the_value_and_a_multiline_string():
    text = ('name = "x"\n[controller]\n# mine\ntransfer_function = """\n1/(s + 1)\n""" # keep\n'
            "[simulation]\nt_final = 3\n")
    out = modelsave.with_controller(text, {"transfer_function": "5/(s + 2)"})
    assert out == ('name = "x"\n[controller]\n# mine\ntransfer_function = "5/(s + 2)" # keep\n'
                   "[simulation]\nt_final = 3\n")


def test_saving_adds_a_controller_table_when_there_is_none():
    text = 'name = "x" # a comment\n[simulation]\nt_final = 3'
    out = modelsave.with_controller(text, {"transfer_function": "1/s"})
    assert out.startswith(text + "\n")
    assert tomllib.loads(out)["controller"] == {"transfer_function": "1/s"}


def test_saving_refuses_a_controller_written_inline():
    with pytest.raises(modelsave.SaveError):
        modelsave.with_controller('name = "x"\ncontroller = { transfer_function = "1/s" }\n',
                                  {"transfer_function": "2/s"})


@pytest.mark.parametrize("value", ['1/s"\n[parameters]\nevil = 1\n#', "\\\n", "\x00\x1b[31m",
                                   "'''", '"""', "\u2028\u0085"])
def test_a_hostile_value_stays_one_toml_string(value):
    out = modelsave.with_controller(ROV, {"transfer_function": value})
    doc = tomllib.loads(out)
    assert doc["controller"]["transfer_function"] == value
    assert doc["parameters"] == tomllib.loads(ROV)["parameters"]
    assert len(out.splitlines()) == len(ROV.splitlines())


def test_save_refuses_a_file_changed_since_it_was_read(tmp_path):
    p = tmp_path / "rov.toml"
    p.write_text(ROV)
    digest = modelsave.digest(ROV)
    p.write_text(ROV + "\n# edited meanwhile\n")
    with pytest.raises(modelsave.SaveError, match="changed on disk"):
        modelsave.save(p, digest, {"transfer_function": "1/s"})
    assert p.read_text().endswith("# edited meanwhile\n")


# ------------------------------------------------------------------ the server
@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    from setpoint.studio import start
    p = tmp_path_factory.mktemp("studio") / "rov.toml"
    p.write_text(ROV)
    running = start(str(p))
    yield running
    running.stop()


def _request(url, body=None, headers=None):
    req = urllib.request.Request(url, data=body, headers=headers or {},
                                 method="POST" if body is not None else "GET")
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def _base(studio):
    return studio.url.split("/?token=")[0]


@pytest.mark.slow
def test_the_studio_listens_on_127_0_0_1_with_a_long_random_token(studio):
    assert studio.server.server_address[0] == "127.0.0.1"
    assert len(studio.studio.token) >= 40
    assert studio.url.startswith("http://127.0.0.1:") and studio.studio.token in studio.url


@pytest.mark.parametrize("path", ["/", "/static/studio.js", "/api/state", "/nothing"])
def test_a_request_without_the_token_is_refused(studio, path):
    base = _base(studio)
    assert _request(base + path)[0] == 403
    assert _request(base + path + "?token=wrong")[0] == 403
    assert _request(base + path, headers={"X-Setpoint-Token": "x" * 43})[0] == 403


def test_a_post_needs_the_token_in_its_header_not_in_the_url(studio):
    base, token = _base(studio), studio.studio.token
    status, _ = _request(f"{base}/api/views?token={token}", _msg())
    assert status == 403
    status, _ = _request(f"{base}/api/save?token={token}", json.dumps({"controller": OK}).encode())
    assert status == 403 and studio.studio.path.read_text() == ROV


def test_the_page_and_its_scripts_come_from_the_package(studio):
    status, page = _request(studio.url)
    assert status == 200 and b"uPlot.iife.min.js" in page and b"http" not in page.split(b"<body>")[1]
    token = studio.studio.token
    for name in ("uPlot.iife.min.js", "plane.js", "studio.js", "studio.css", "uPlot-LICENSE.txt"):
        assert _request(f"{_base(studio)}/static/{name}?token={token}")[0] == 200
    assert _request(f"{_base(studio)}/static/../server.py?token={token}")[0] == 404


@pytest.mark.parametrize("path", ["/api/views", "/api/steps", "/api/save", "/api/design"])
@pytest.mark.parametrize("name", ["not JSON", "NaN", "an improper C(s)", "an unknown key", "too large"])
def test_a_hostile_message_gets_an_error_reply_and_writes_nothing(studio, path, name):
    status, body = _request(_base(studio) + path, HOSTILE[name],
                            {"X-Setpoint-Token": studio.studio.token})
    assert status in (400, 413) and "error" in json.loads(body)
    assert studio.studio.path.read_text() == ROV
    ok, _ = _request(_base(studio) + "/api/state", headers={"X-Setpoint-Token": studio.studio.token})
    assert ok == 200                                   # and the server goes on


def _post(studio, path, doc):
    status, body = _request(_base(studio) + path, json.dumps(doc).encode(),
                            {"X-Setpoint-Token": studio.studio.token, "Content-Type": "application/json"})
    assert status == 200, body
    return json.loads(body)


def test_the_figures_are_those_of_setpoint_design_for_the_same_controller(studio, cli):
    """A controller other than the model's, through the server; then the CLI checks it."""
    status, state = _request(_base(studio) + "/api/state",
                             headers={"X-Setpoint-Token": studio.studio.token})
    assert status == 200 and json.loads(state)["kind"] == "unity"
    ctl = {"zeros": [[-0.15, 0], [-0.11, 0.17]], "poles": [[-11, 0], [-10.5, 0], [-1.4, 0]],
           "gain": -5000.0}
    views = _post(studio, "/api/views", {"controller": ctl})
    steps = _post(studio, "/api/steps", {"controller": ctl, "amplitude": 1.0})
    lin, nl = steps["linear"], steps["nonlinear"]
    text = modelsave.transfer_text(protocol.shaped(ctl).tf())
    r = cli("design", EXAMPLES / "rov.toml", "--controller", text, "--json")
    doc = json.loads(r.stdout)
    for key in ("crossover_rad_s", "phase_margin_deg", "gain_margin_db", "delay_margin_s"):
        assert math.isclose(views["margins"][key], doc["margins"][key], rel_tol=1e-4), key
    for key in ("settling_time", "overshoot", "undershoot", "peak_control"):
        assert math.isclose(lin[key], doc["linear"][key], rel_tol=1e-4), key
        assert math.isclose(nl[key], doc["nonlinear"][key], rel_tol=1e-4), key
    assert (lin["meets"], nl["meets"]) == (doc["linear"]["meets"], doc["nonlinear"]["meets"])


def test_the_largest_step_is_the_one_setpoint_design_finds(studio, cli):
    status, state = _request(_base(studio) + "/api/state",
                             headers={"X-Setpoint-Token": studio.studio.token})
    ctl = json.loads(state)["controller"]
    got = _post(studio, "/api/largest-step", {"controller": ctl, "amplitude": 1.0})
    doc = json.loads(cli("design", EXAMPLES / "rov.toml", "--json").stdout)["nonlinear"]
    assert math.isclose(got["amplitude"], doc["max_amplitude_meeting"], rel_tol=1e-4)
    assert got["reason"] == doc["beyond"]


@pytest.mark.slow
def test_the_design_document_is_that_of_setpoint_design_controller(studio):
    status, state = _request(_base(studio) + "/api/state",
                             headers={"X-Setpoint-Token": studio.studio.token})
    doc = _post(studio, "/api/design", {"controller": json.loads(state)["controller"]})
    assert doc["schema"] == "setpoint.design/1" and doc["structure"] == "unity"
    assert math.isclose(doc["margins"]["phase_margin_deg"], 63.46, abs_tol=0.01)  # tests/seed-reference.md


@pytest.mark.slow
def test_the_report_of_the_current_controller_comes_as_a_zip(studio):
    import io
    import zipfile
    status, state = _request(_base(studio) + "/api/state",
                             headers={"X-Setpoint-Token": studio.studio.token})
    status, body = _request(_base(studio) + "/api/report",
                            json.dumps({"controller": json.loads(state)["controller"]}).encode(),
                            {"X-Setpoint-Token": studio.studio.token})
    assert status == 200, body[:500]
    names = zipfile.ZipFile(io.BytesIO(body)).namelist()
    assert "report/report.html" in names and "report/report.tex" in names


def test_in_a_notebook_the_studio_shows_as_an_iframe_of_its_url(studio):
    html = studio._repr_html_()
    assert html.startswith("<iframe") and studio.studio.token in html


@pytest.mark.slow
def test_the_cartpole_opens_with_its_state_feedback_kept_and_a_series_c_editable():
    from setpoint.studio.engine import Loop
    loop = Loop.open(str(EXAMPLES / "cartpole.toml"))
    assert loop.kind == "series" and loop.start_design.structure == "state-feedback"
    assert (loop.start.zeros, loop.start.poles, loop.start.gain) == ((), (), 1.0)
    views = loop.views(loop.start)
    assert math.isclose(views["margins"]["phase_margin_deg"],
                        loop.start_design.margins.phase_margin, rel_tol=1e-9)
    assert not loop.tracking and loop.disturbance == "w"


def test_an_unstable_loop_gets_its_linear_check_and_no_nonlinear_run(studio):
    """A gain 50 times the exam's: the linear loop is unstable (the ROV's gain margin
    is 2.8), so the nonlinear step is not run (it would grow for 10-20 s)."""
    status, state = _request(_base(studio) + "/api/state",
                             headers={"X-Setpoint-Token": studio.studio.token})
    ctl = json.loads(state)["controller"]
    ctl["gain"] *= 50
    steps = _post(studio, "/api/steps", {"controller": ctl, "amplitude": 1.0})
    assert not steps["linear"]["meets"] and "unstable" in steps["linear"]["failures"][0]
    assert not steps["nonlinear"]["meets"] and "unstable" in steps["nonlinear"]["skipped"]


@pytest.mark.slow
def test_a_model_with_hardware_keys_is_refused_with_a_hint(tmp_path):
    """setpoint design verifies such a loop sampled or limited; the studio's numbers
    would not be its numbers."""
    from setpoint.errors import ModelError
    from setpoint.studio.engine import Loop
    p = tmp_path / "rov.toml"
    p.write_text(ROV.replace("[controller]\n", "[controller]\nsample_time = 0.05\n"))
    with pytest.raises(ModelError, match="hardware keys") as e:
        Loop.open(str(p))
    assert e.value.hint


@pytest.mark.slow
def test_an_inner_loop_is_kept_and_the_outer_c_is_shaped_and_saved(tmp_path):
    from setpoint.studio.server import Studio
    p = tmp_path / "rov.toml"
    inner = 'inner_transfer_function = "-20*s/(s + 4)"  # the inner loop, kept\n'
    p.write_text(ROV.replace("[controller]\n", "[controller]\n" + inner))
    st = Studio(str(p))
    assert st.loop.kind == "inner-outer" and st.state()["inner"]
    start = st.loop.start
    views = st.loop.views(start)
    assert math.isclose(views["margins"]["phase_margin_deg"],
                        st.loop.start_design.margins.phase_margin, rel_tol=1e-9)
    ctl = protocol.controller_json(start.scaled(0.5))
    st.save(json.dumps({"controller": ctl}).encode())
    text = p.read_text()
    assert inner in text
    assert tomllib.loads(text)["controller"]["transfer_function"] == modelsave.transfer_text(
        start.scaled(0.5).tf())


# ------------------------------------------------------------------ the command
def test_setpoint_studio_on_a_missing_file_or_a_bad_port_is_an_error_not_a_traceback(cli, tmp_path):
    for args in ([tmp_path / "nothing.toml"], [EXAMPLES / "rov.toml", "--port", "70000"]):
        r = cli("studio", *args, "--no-browser")
        assert r.returncode == 2 and "Traceback" not in r.stderr and "error:" in r.stderr
        assert r.stdout == ""


def test_setpoint_studio_prints_the_url_first_and_stops_cleanly_on_ctrl_c(tmp_path):
    p = tmp_path / "rov.toml"
    p.write_text(ROV)
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-m", "setpoint", "studio", str(p), "--no-browser",
                             "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    try:
        first = proc.stdout.readline().strip()
        assert first.startswith("http://127.0.0.1:") and "/?token=" in first
        assert _request(first)[0] == 200
        assert _request(first.split("?")[0])[0] == 403
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "stopped" in err
    assert p.read_text() == ROV
