"""setpoint studio against a hostile page, another local process and a demanding user:
DNS rebinding (a Host that is not this machine's), the token's leaks, a stalled
connection, an unstable loop's largest-step search, and "Save to model" on a file
that is a symlink, read-only or gone."""

import http.client
import json
import socket
import time

import pytest

from tests.conftest import EXAMPLES

from setpoint.studio import modelsave

from .test_studio import studio  # noqa: F401  (the fixture: a studio on a copy of the ROV)

ROV = (EXAMPLES / "rov.toml").read_text()
NEW_TF = "2*(s + 1)/(s + 3)"


def _ask(studio, method, path, *, host=None, body=None, token=True):
    """(status, headers, body) of one request, with ``host`` as its Host header."""
    port = studio.server.server_address[1]
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
    conn.putrequest(method, path, skip_host=host is not None)
    if host is not None:
        conn.putheader("Host", host)
    if token:
        conn.putheader("X-Setpoint-Token", studio.studio.token)
    data = b"" if body is None else json.dumps(body).encode()
    if method == "POST":
        conn.putheader("Content-Length", str(len(data)))
    conn.endheaders(data if method == "POST" else None)
    r = conn.getresponse()
    out = (r.status, dict(r.getheaders()), r.read())
    conn.close()
    return out


REBOUND = ["evil.com", "evil.com:{port}", "127.0.0.1.evil.com:{port}", "localhost.evil.com",
           "[::1.evil.com]", "", "attacker@127.0.0.1"]


@pytest.mark.parametrize("host", REBOUND)
def test_a_request_naming_another_host_is_refused_even_with_the_token(studio, host):
    # DNS rebinding: a page of evil.com whose name now resolves to 127.0.0.1 is of the
    # same origin as the studio; only its Host header tells it apart.
    host = host.format(port=studio.server.server_address[1])
    status, _, body = _ask(studio, "GET", "/api/state", host=host)
    assert status == 403 and b"127.0.0.1 or localhost" in body
    state = json.loads(_ask(studio, "GET", "/api/state")[2])
    status, _, _ = _ask(studio, "POST", "/api/save", host=host,
                        body={"controller": state["controller"]})
    assert status == 403 and studio.studio.path.read_text() == ROV


@pytest.mark.parametrize("host", ["127.0.0.1:{port}", "localhost:{port}", "LOCALHOST",
                                  "127.0.0.2:{port}", "[::1]:{port}"])
def test_a_request_naming_this_machine_is_answered(studio, host):
    host = host.format(port=studio.server.server_address[1])
    assert _ask(studio, "GET", "/api/state", host=host)[0] == 200


def test_a_request_without_a_host_header_is_refused(studio):
    port = studio.server.server_address[1]
    with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
        s.sendall(f"GET /api/state HTTP/1.0\r\n{'X-Setpoint-Token'}: "
                  f"{studio.studio.token}\r\n\r\n".encode())
        reply = s.makefile("rb").read()
    assert reply.startswith(b"HTTP/1.0 403") or reply.startswith(b"HTTP/1.1 403")


def test_the_page_sends_no_referrer_that_would_carry_its_token(studio):
    status, headers, _ = _ask(studio, "GET", "/?token=" + studio.studio.token, token=False)
    assert status == 200 and headers.get("Referrer-Policy") == "no-referrer"


def test_a_connection_that_sends_nothing_is_closed(studio):
    handler = studio.server.RequestHandlerClass
    assert handler.timeout and handler.timeout <= 300
    before, handler.timeout = handler.timeout, 0.5
    try:
        port = studio.server.server_address[1]
        with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
            start = time.monotonic()
            assert s.recv(1) == b""            # the server hung up
            assert time.monotonic() - start < 20
    finally:
        handler.timeout = before


def test_the_largest_step_of_an_unstable_loop_runs_no_simulation(studio):
    # three integrators in C(s) at gain 1: unstable; the search ran two nonlinear runs
    # to the integrator's 5 million steps (98 s with 24 integrators, the server locked)
    unstable = {"zeros": [], "poles": [[0, 0], [0, 0], [0, 0]], "gain": 1.0}
    start = time.monotonic()
    status, _, body = _ask(studio, "POST", "/api/largest-step",
                           body={"controller": unstable, "amplitude": 1.0})
    doc = json.loads(body)
    assert status == 200 and doc["runs"] == 0 and doc["amplitude"] == 0
    assert "unstable" in doc["reason"] and time.monotonic() - start < 10


# ------------------------------------------------------------------ saving
def test_saving_through_a_symlink_writes_the_file_it_names_and_keeps_the_link(tmp_path):
    real = tmp_path / "models" / "rov.toml"
    real.parent.mkdir()
    real.write_text(ROV)
    link = tmp_path / "rov.toml"
    link.symlink_to(real)
    modelsave.save(link, modelsave.digest(ROV), {"transfer_function": NEW_TF})
    assert link.is_symlink() and NEW_TF in real.read_text()


def test_saving_refuses_a_read_only_model_file(tmp_path):
    p = tmp_path / "rov.toml"
    p.write_text(ROV)
    p.chmod(0o444)
    with pytest.raises(modelsave.SaveError) as e:
        modelsave.save(p, modelsave.digest(ROV), {"transfer_function": NEW_TF})
    assert "read-only" in str(e.value) and p.read_text() == ROV


def test_saving_a_model_file_deleted_meanwhile_is_a_save_error(tmp_path):
    p = tmp_path / "rov.toml"
    with pytest.raises(modelsave.SaveError) as e:
        modelsave.save(p, modelsave.digest(ROV), {"transfer_function": NEW_TF})
    assert "cannot be read back" in str(e.value) and not p.exists()


@pytest.mark.parametrize("key", ["'transfer_function'", '"transfer\\u005ffunction"'])
def test_saving_over_a_key_spelled_another_way_is_a_save_error_not_a_crash(key):
    # the line scan did not see the key, added a second one: tomllib's TOMLDecodeError
    # reached the server as a 500
    text = ROV.replace("transfer_function =", f"{key} =", 1)
    with pytest.raises(modelsave.SaveError):
        modelsave.with_controller(text, {"transfer_function": NEW_TF})
