"""setpoint studio in a real headless Chromium (Debian's chromium and chromedriver,
driven by Selenium): the ROV is loaded, a zero of C(s) and the gain are dragged,
the numbers shown are checked against `setpoint design --json` for the same
controller, and the controller is saved into the model file, its comments kept.
Screenshots go to the test's directory (and to $SETPOINT_SCREENSHOTS if set)."""
import json
import math
import os
import shutil
import time
import tomllib
from pathlib import Path

import pytest

from tests.conftest import EXAMPLES

pytestmark = [pytest.mark.browser, pytest.mark.slow]
webdriver = pytest.importorskip("selenium.webdriver", reason="selenium (the test extra)")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
if not (CHROMIUM and DRIVER):
    pytest.skip("needs chromium and chromedriver (apt-get install chromium chromium-driver)",
                allow_module_level=True)

EXTRA = "# a comment of mine, to be kept\n"


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("studio-browser") / "rov.toml"
    text = (EXAMPLES / "rov.toml").read_text().replace("[controller]\n", "[controller]\n" + EXTRA)
    p.write_text(EXTRA + text)
    return p


@pytest.fixture(scope="module")
def running(model_file):
    from setpoint.studio import start
    server = start(str(model_file))
    yield server
    server.stop()


@pytest.fixture(scope="module")
def page(running):
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service
    opts = Options()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1700,1150"):
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    try:
        driver.get(running.url)
        _settle(driver, 0)
        yield driver
    finally:
        driver.quit()


def _settle(driver, done: int, timeout: float = 60.0) -> int:
    """Wait until the page has drawn more than ``done`` answers and asks nothing more."""
    t0 = time.time()
    while time.time() - t0 < timeout:
        n = driver.execute_script(
            "const S = window.studio; return S && !S.inflight && !S.pending && "
            "window.studioTimings.length")
        if n and n > done:
            return n
        time.sleep(0.1)
    status = driver.find_element("id", "status").text
    pytest.fail(f"the page did not settle in {timeout} s (status: {status!r})")


def _shot(driver, tmp_path, name):
    paths = [tmp_path / f"{name}.png"]
    if os.environ.get("SETPOINT_SCREENSHOTS"):
        paths.append(Path(os.environ["SETPOINT_SCREENSHOTS"]) / f"{name}.png")
    for p in paths:
        p.parent.mkdir(parents=True, exist_ok=True)
        driver.save_screenshot(str(p))
    print("screenshot:", paths[0])


def _drag(driver, element, x, y, steps):
    """Press at (x, y) px from the element's top-left, move by each step, release."""
    from selenium.webdriver.common.action_chains import ActionChains
    w, h = element.size["width"], element.size["height"]
    a = ActionChains(driver, duration=20).move_to_element_with_offset(
        element, int(x - w / 2), int(y - h / 2)).click_and_hold()
    for dx, dy in steps:
        a.move_by_offset(dx, dy).pause(0.05)
    a.release().perform()


def _shown(driver, cell_id):
    v = driver.find_element("id", cell_id).get_attribute("data-value")
    return float(v) if v else None


def test_drag_a_zero_and_the_gain_then_save_shows_what_setpoint_design_finds(
        page, model_file, tmp_path, cli):
    _shot(page, tmp_path, "studio-rov-start")
    start = page.execute_script("return JSON.parse(JSON.stringify(window.studio.ctl))")
    done = page.execute_script("return window.studioTimings.length")
    # the real zero of C(s) on the pole-zero map, 25 px to the left
    canvas = page.find_element("id", "pzmap")
    x, y = page.execute_script(
        "const h = window.studioViews.pzmap.handles.find(h => h.type === 'root' && "
        "h.list === 'zeros' && !window.studio.ctl.zeros[h.index][1]); return [h.px, h.py]")
    _drag(page, canvas, x, y, [(-5, 0)] * 5)
    done = _settle(page, done)
    moved = page.execute_script("return JSON.parse(JSON.stringify(window.studio.ctl))")
    assert moved["zeros"] != start["zeros"] and moved["poles"] == start["poles"]
    # the gain: the Bode magnitude dragged 6 px down
    over = page.find_element("css selector", "#bode-mag .u-over")
    _drag(page, over, 30, 30, [(0, 2)] * 3)         # far from the corner handles
    _settle(page, done)
    ctl = page.execute_script("return JSON.parse(JSON.stringify(window.studio.ctl))")
    assert ctl["gain"] != moved["gain"] and ctl["zeros"] == moved["zeros"]
    _shot(page, tmp_path, "studio-rov-edited")
    shown = {k: _shown(page, f"fig-margins-{k}") for k in
             ("crossover_rad_s", "phase_margin_deg", "gain_margin_db", "delay_margin_s")}
    for kind in ("linear", "nonlinear"):
        for k in ("settling_time", "overshoot", "undershoot", "peak_control"):
            shown[f"{kind}.{k}"] = _shown(page, f"fig-{kind}-{k}")
    # save into the model file: only the transfer function's line changes
    before = model_file.read_text()
    page.find_element("id", "save").click()
    t0 = time.time()
    while "saved" not in page.find_element("id", "status").text and time.time() - t0 < 30:
        time.sleep(0.1)
    after = model_file.read_text()
    from setpoint.studio import modelsave, protocol
    text = modelsave.transfer_text(protocol.shaped(ctl).tf())
    assert tomllib.loads(after)["controller"]["transfer_function"] == text
    assert after.count(EXTRA) == 2 and "# The exam's sisotool controller (item 2d)." in after
    changed = [a for a, b in zip(before.splitlines(), after.splitlines()) if a != b]
    assert len(changed) == 1 and changed[0].startswith("transfer_function = ")
    # the saved model's [controller], checked by the command line
    doc = json.loads(cli("design", model_file, "--json").stdout)
    for k in ("crossover_rad_s", "phase_margin_deg", "gain_margin_db", "delay_margin_s"):
        assert math.isclose(shown[k], doc["margins"][k], rel_tol=1e-4), (k, shown[k])
    for kind in ("linear", "nonlinear"):
        for k in ("settling_time", "overshoot", "undershoot", "peak_control"):
            a, b = shown[f"{kind}.{k}"], doc[kind][k]
            assert (a is None and b is None) or math.isclose(a, b, rel_tol=1e-4), (kind, k, a, b)
        verdict = page.find_element("id", f"meets-{kind}").text
        assert verdict == ("MEETS" if doc[kind]["meets"] else "FAILS")


def test_undo_returns_to_the_controller_before_the_last_edit(page):
    before = page.execute_script("return JSON.stringify(window.studio.ctl)")
    done = page.execute_script("return window.studioTimings.length")
    from selenium.webdriver.support.ui import Select
    Select(page.find_element("id", "add")).select_by_value("lead")
    done = _settle(page, done)
    lead = json.loads(page.execute_script("return JSON.stringify(window.studio.ctl)"))
    assert len(lead["zeros"]) == len(json.loads(before)["zeros"]) + 1
    page.find_element("id", "undo").click()
    _settle(page, done)
    assert page.execute_script("return JSON.stringify(window.studio.ctl)") == before


def test_a_pole_dragged_along_the_bode_moves_its_corner_frequency(page):
    over = page.find_element("css selector", "#bode-mag .u-over")
    done = page.execute_script("return window.studioTimings.length")
    before = json.loads(page.execute_script("return JSON.stringify(window.studio.ctl)"))
    c = page.execute_script("return corners.find(h => h.list === 'poles' && "
                            "!window.studio.ctl.poles[h.index][1])")
    _drag(page, over, c["x"], c["y"], [(-5, 0)] * 4)
    _settle(page, done)
    after = json.loads(page.execute_script("return JSON.stringify(window.studio.ctl)"))
    p0, p1 = before["poles"][c["index"]], after["poles"][c["index"]]
    assert p1[1] == 0 and p0[0] < p1[0] < 0          # a slower pole, still real and stable
    assert after["zeros"] == before["zeros"]


class _Firefox:
    """Firefox driven through its built-in WebDriver BiDi (no geckodriver: Debian
    packages none), over websocket-client, which Selenium depends on."""

    def __init__(self, binary):
        import itertools
        import socket
        import subprocess
        import tempfile
        import websocket
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        self.profile = tempfile.TemporaryDirectory()
        self.proc = subprocess.Popen([binary, "--headless", "--no-remote", "-profile",
                                      self.profile.name, f"--remote-debugging-port={port}",
                                      "--window-size=1740,1240"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        t0 = time.time()
        while "WebDriver BiDi listening" not in self.proc.stderr.readline():
            if time.time() - t0 > 60:
                raise RuntimeError("Firefox did not start its WebDriver BiDi server")
        self.ws = websocket.create_connection(f"ws://127.0.0.1:{port}/session", timeout=60,
                                              suppress_origin=True)
        self.ids = itertools.count(1)
        self.call("session.new", capabilities={})
        self.context = self.call("browsingContext.getTree")["contexts"][0]["context"]

    def call(self, method, **params):
        i = next(self.ids)
        self.ws.send(json.dumps({"id": i, "method": method, "params": params}))
        while True:
            m = json.loads(self.ws.recv())
            if m.get("id") == i:
                assert m.get("type") != "error", m
                return m["result"]

    def js(self, expression):
        r = self.call("script.evaluate", expression=expression, awaitPromise=True,
                      target={"context": self.context})
        return r["result"].get("value")

    def close(self):
        try:
            self.call("session.end")
        finally:
            self.ws.close()
            self.proc.terminate()
            self.proc.wait(timeout=30)
            self.profile.cleanup()


def test_firefox_shows_the_same_figures_and_follows_a_typed_gain(running, tmp_path):
    import base64
    binary = shutil.which("firefox-esr") or shutil.which("firefox")
    if binary is None:
        pytest.skip("needs Firefox (apt-get install firefox-esr)")
    ff = _Firefox(binary)
    try:
        ff.call("browsingContext.navigate", context=ff.context, url=running.url, wait="complete")
        ready = ("window.studio && window.studioTimings.length > {n} && !window.studio.inflight "
                 "&& !window.studio.pending")
        t0 = time.time()
        while not ff.js(ready.format(n=0)) and time.time() - t0 < 60:
            time.sleep(0.1)
        value = "Number(document.getElementById('fig-{}').dataset.value)"
        shown = {k: ff.js(value.format(k)) for k in
                 ("margins-phase_margin_deg", "margins-crossover_rad_s", "nonlinear-settling_time")}
        # the numbers of the server's engine (the Chromium test ties them to the CLI's)
        loop = running.studio.loop
        doc = {"margins": loop.views(loop.start)["margins"],
               "nonlinear": loop.steps(loop.start, loop.amplitude)["nonlinear"]}
        assert math.isclose(shown["margins-phase_margin_deg"], doc["margins"]["phase_margin_deg"],
                            rel_tol=1e-9)
        assert math.isclose(shown["margins-crossover_rad_s"], doc["margins"]["crossover_rad_s"],
                            rel_tol=1e-9)
        assert math.isclose(shown["nonlinear-settling_time"], doc["nonlinear"]["settling_time"],
                            rel_tol=1e-9)
        n = ff.js("window.studioTimings.length")
        ff.js("const g = document.getElementById('gain'); g.value = String(Number(g.value) / 2);"
              "g.dispatchEvent(new Event('change'))")
        t0 = time.time()
        while not ff.js(ready.format(n=n)) and time.time() - t0 < 60:
            time.sleep(0.1)
        halved = ff.js(value.format("margins-gain_margin_db"))
        # half the gain: 20·log10(2) = 6.02 dB more gain margin (the phase is the same)
        assert math.isclose(halved, doc["margins"]["gain_margin_db"] + 20 * math.log10(2),
                            rel_tol=1e-6)
        shot = ff.call("browsingContext.captureScreenshot", context=ff.context)["data"]
        (tmp_path / "studio-rov-firefox.png").write_bytes(base64.b64decode(shot))
        print("screenshot:", tmp_path / "studio-rov-firefox.png")
    finally:
        ff.close()


def test_a_closed_loop_pole_dragged_along_the_locus_sets_the_gain(page):
    canvas = page.find_element("id", "locus")
    done = page.execute_script("return window.studioTimings.length")
    before = page.execute_script("return window.studio.ctl.gain")
    # the closed-loop pole farthest left: its branch runs along the real axis
    x, y = page.execute_script(
        "const hs = window.studioViews.locus.handles.filter(h => h.type === 'cl');"
        "const h = hs.reduce((a, b) => (b.px < a.px ? b : a)); return [h.px, h.py]")
    _drag(page, canvas, x, y, [(8, 0)] * 3)
    _settle(page, done)
    after = page.execute_script("return window.studio.ctl.gain")
    factors = page.execute_script("return window.studio.views.locus.factor.length")
    assert after != before and math.copysign(1, after) == math.copysign(1, before) and factors


def test_the_step_amplitude_and_the_largest_step_that_meets(page, running):
    done = page.execute_script("return window.studioTimings.length")
    page.execute_script("const a = document.getElementById('amplitude'); a.value = '0.5';"
                        "a.dispatchEvent(new Event('change'))")
    _settle(page, done)
    assert page.execute_script("return window.studio.nonlinear.amplitude") == 0.5
    page.find_element("id", "largest").click()
    t0 = time.time()
    while not page.find_element("id", "largest-result").get_attribute("data-value"):
        assert time.time() - t0 < 60, page.find_element("id", "status").text
        time.sleep(0.1)
    shown = float(page.find_element("id", "largest-result").get_attribute("data-value"))
    from setpoint.studio import protocol
    ctl = page.execute_script("return JSON.parse(JSON.stringify(window.studio.ctl))")
    assert shown == running.studio.loop.largest_step(protocol.shaped(ctl), 0.5)["amplitude"]
