"""The gain sliders of notebooks 05 and 06, moved in a real browser.

Run with ``pytest -m browser``.  It needs the optional extra (``pip install -e ".[browser]"``:
Playwright and Voilà) and a Chromium (Debian's ``chromium``; Playwright's own browser download is
not used: the system Chromium is launched through ``executable_path``).  Without them a plain
``pytest`` skips this module with one line; ``EHATOOLS_BROWSER_REQUIRED=1`` (set by ``.ci/run``)
turns that skip into an error.

What it does, with every request that is not to localhost blocked:

* serves the cells of notebooks 05 and 06 tagged ``sliders`` (the ones their slider panels need,
  unchanged) with Voilà (started through ``tests/voila_server.py``) on a free port of 127.0.0.1,
  with a token, and opens both in headless Chromium;
* moves every control of each panel as a reader does: Kp and Kd by typing into the readout, Ki
  with the keyboard (End), the reference and the plant pickers; after each move it waits for the
  panel's printed readouts and figure to change, and checks every printed number (ISE, peak |u|,
  rise and settling time and overshoot of each plant's run; in 06 also the model's Ms, margins,
  noise gain, load IAE and overshoot) against what the package computes for the gains on the
  sliders, within the printed digits; and that the console shows no error;
* writes a screenshot of each panel after the moves to ``build/browser/``.

``tests/test_browser_offline.py`` opens the rendered workbook offline (its own module, so that
pytest-xdist runs it beside this one).
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from urllib.parse import urlparse

import pytest

pytestmark = pytest.mark.browser

REPO = Path(__file__).resolve().parent.parent
VOILA = Path(__file__).resolve().parent / "voila_server.py"   # Voila with the shell-socket wake-up (its docstring)
NOTEBOOKS = REPO / "notebooks"
OUT = REPO / "build" / "browser"
HOW = ("browser test not run: it needs Chromium (apt-get install chromium) and "
       "pip install -e \".[browser]\"; then run it with: pytest -m browser")


def _chromium():
    for name in (os.environ.get("EHATOOLS_CHROMIUM"), "chromium", "chromium-browser", "google-chrome",
                 "google-chrome-stable"):
        path = shutil.which(name) if name else None
        if path:
            return path
    return None


CHROMIUM = _chromium()
_MISSING = [m for m in ("playwright", "voila") if importlib.util.find_spec(m) is None]
if CHROMIUM is None:
    _MISSING.append("a Chromium")
if _MISSING:
    if os.environ.get("EHATOOLS_BROWSER_REQUIRED"):
        pytest.fail(f"EHATOOLS_BROWSER_REQUIRED is set but {', '.join(_MISSING)} is missing", pytrace=False)
    pytest.skip(HOW, allow_module_level=True)

import ehatools as eha                      # noqa: E402  (after the skip: a plain pytest needs nothing above)
from ehatools.notebook.cells import inject_parameters  # noqa: E402
from ehatools.notebook.kernels import kernel_environment  # noqa: E402
from ehatools.notebook.widgets import DOM_CLASSES    # noqa: E402

PANEL_TIMEOUT = 240_000   # [ms] bound for a notebook's slider cells to run in Voila (about 20 s on a quiet machine)
MOVE_TIMEOUT = 60_000     # [ms] bound for one callback (an emulator run) to redraw the panel
LOCAL = {"127.0.0.1", "localhost"}
NB05, NB06 = "05_simulation_vs_experiment", "06_constrained_design"


# ----------------------------------------------------------------------------- the pages and the oracle

def _slider_notebook(name, folder):
    """The cells of notebook ``name`` tagged ``sliders``, outputs cleared, its data path made absolute."""
    import nbformat

    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    nb.cells = [c for c in nb.cells if "sliders" in c.metadata.get("tags", [])]
    for c in nb.cells:
        if c.cell_type == "code":
            c.outputs, c.execution_count = [], None
    params = {}   # the notebook's settings: its parameters cell run here (it has dict(...) calls, not only literals)
    exec(next(c.source for c in nb.cells if "parameters" in c.metadata.get("tags", [])), {}, params)
    inject_parameters(nb, {"RECORD": str((NOTEBOOKS / params["RECORD"]).resolve())})
    path = folder / f"{name}.ipynb"
    nbformat.write(nb, path)
    return path, params


BROKEN = "broken_panel"
_BROKEN_SHOW = """\
from ehatools.notebook import gain_sliders
from ehatools.notebook.widgets import READOUT, readout_line

def show(Kp, Ki, Kd, reference="step", plant="ARX model"):
    # a deliberately broken panel: the ISE printed 2 % high, and no figure once Kd is above 0.03
    res = eha.simulate_batch(model, np.array([[Kp, Ki, Kd]]), reference=reference, duration=DURATION,
                             u_limits=U_LIMITS, **REFERENCES[reference])
    if Kd <= 0.03:
        plt.plot(res.t, res.y[0])
        plt.show()
    c = res.criteria()
    c.values[f"{reference}_ise"] = 1.02 * c.values[f"{reference}_ise"]
    print(readout_line(f"{plant}, {reference}", c, READOUT, pos_unit, cmd_unit))

gain_sliders(show, kp=(0.1, 4.0, 0.001), ki=(0.0, 0.2, 0.001), kd=(0.0, 0.05, 0.0001), plants=("ARX model",),
             initial=(1.0, 0.05, 0.01))
"""


def _broken_notebook(folder):
    """A panel that prints a wrong number and then stops redrawing: notebook 05's slider cells up to the
    identified model (``folder`` already holds them, from :func:`_slider_notebook`), then a broken ``show``."""
    import nbformat

    nb = nbformat.read(folder / f"{NB05}.ipynb", as_version=4)
    end = next(i for i, c in enumerate(nb.cells) if "setup = notebook_setup(" in c.source)
    nb.cells = nb.cells[:end + 1] + [nbformat.v4.new_code_cell(_BROKEN_SHOW)]
    nbformat.write(nb, folder / f"{BROKEN}.ipynb")


def _response_line(res):
    """The numbers of a run's readout line (``ehatools.notebook.gain_panel``), from the run's own fields."""
    line = {"ISE": res.ise[0], "peak |u|": res.peak_u[0]}
    if res.step is not None:
        line |= {"rise time": res.step.rise_time[0], "settling time": res.step.settling_time[0],
                 "overshoot": res.step.overshoot[0]}
    return line


class Oracle:
    """What the package computes for the gains on a panel, as the notebooks' panels print it."""

    def __init__(self, params):
        self.p = params
        data = eha.load_record(str((NOTEBOOKS / params["RECORD"]).resolve()), params["COLUMNS"],
                               Ts=params["TS"], position_unit=params["POSITION_UNIT"])
        self.model = eha.identify(data, params["ORDERS"], params["ESTIMATION"], params["VALIDATION"],
                                  offset=params["OFFSET"]).model

    def _runs(self, g, reference, plants, u_limits_on_rig):
        p, out = self.p, {}
        kw = p["REFERENCES"][reference]
        if "ARX model" in plants:
            out["ARX model"] = eha.simulate_batch(self.model, g, reference=reference, duration=p["DURATION"],
                                                  u_limits=p["U_LIMITS"], **kw)
        if "emulator" in plants:
            lim = {"u_limits": p["U_LIMITS"]} if u_limits_on_rig else {}
            out["emulator"] = eha.run_closed_loop(g, reference=reference, duration=p["DURATION"], seed=p["SEED"],
                                                  **lim, **kw)
        return out

    def nb05(self, gains, reference, plant):
        import numpy as np

        res = self._runs(np.array([gains]), reference, [plant], u_limits_on_rig=True)[plant]
        return {f"{plant}, {reference}": _response_line(res)}

    def nb06(self, gains, reference, plant):
        import numpy as np

        g = np.array([gains])
        plants = ["ARX model", "emulator"] if plant == "both" else [plant]
        out = {f"{k}, {reference}": _response_line(r)
               for k, r in self._runs(g, reference, plants, u_limits_on_rig=False).items()}
        c = eha.evaluate_criteria(self.model, g, duration=self.p["DURATION"], load=self.p["LOAD_V"])
        out["model"] = {"Ms": c["Ms"][0], "GM": c["gain_margin"][0], "PM": c["phase_margin"][0],
                        "noise gain": c["noise_gain"][0], "load IAE": c["load_iae"][0],
                        "overshoot": c["overshoot"][0]}
        return out


_FIELD = re.compile(r"^(?P<name>[A-Za-z|][A-Za-z |]*?) (?P<num>-?(?:\d+(?:\.\d*)?|inf|nan))(?:\s|$)")


def parse_readouts(text):
    """``{line label: {quantity: (value, decimals)}}`` of a panel's printed lines."""
    out = {}
    for line in text.strip().splitlines():
        label, sep, rest = line.partition(": ")
        if not sep:
            continue
        fields = {}
        for part in rest.split(", "):
            m = _FIELD.match(part.strip())
            if m:
                num = m["num"]
                fields[m["name"]] = (float(num), len(num.split(".")[1]) if "." in num else 0)
        out[label.strip()] = fields
    return out


def mismatches(printed, expected):
    """Every expected number that is not printed, or printed off by more than half its last digit."""
    bad = []
    for label, fields in expected.items():
        for name, value in fields.items():
            got = printed.get(label, {}).get(name)
            if got is None:
                bad.append(f"{label}: {name} not printed (expected {value:.6g})")
                continue
            shown, digits = got
            if math.isfinite(value):
                ok = abs(shown - value) <= 0.5 * 10.0 ** -digits * (1 + 1e-6)
            else:
                ok = shown == value or (math.isnan(shown) and math.isnan(value))
            if not ok:
                bad.append(f"{label}: {name} printed {shown:.{digits}f}, the package gives {value:.6g}")
    return bad


# ----------------------------------------------------------------------------- fixtures

def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_voila(folder, home):
    """A Voila process serving ``folder`` on a free port of 127.0.0.1 with a token (not yet up).

    Started through ``tests/voila_server.py``: a Voila whose kernel client does not lose a cell's
    ``execute_reply`` when the ``Output`` widget of the slider panel sends on the same socket (that
    module says how it was lost; the page then stayed at "Executing n of m").
    """
    port, token = _free_port(), secrets.token_hex(16)
    env = kernel_environment() | {"JUPYTER_CONFIG_DIR": str(home / "config"), "JUPYTER_DATA_DIR": str(home / "data"),
                                  "JUPYTER_RUNTIME_DIR": str(home / "runtime"), "IPYTHONDIR": str(home / "ipython")}
    log = home / "voila.log"
    with open(log, "w") as f:
        proc = subprocess.Popen([sys.executable, str(VOILA), str(folder), "--no-browser", f"--port={port}",
                                 "--Voila.ip=127.0.0.1", "--Voila.port_retries=0", f"--token={token}",
                                 "--VoilaConfiguration.show_tracebacks=True"],
                                env=env, stdout=f, stderr=subprocess.STDOUT, cwd=folder)
    return {"proc": proc, "base": f"http://127.0.0.1:{port}", "token": token, "log": log}


def _wait_up(v, deadline):
    while True:
        try:
            with urllib.request.urlopen(f"{v['base']}/?token={v['token']}", timeout=2):
                return
        except OSError:
            if v["proc"].poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"Voila did not start: {v['log'].read_text()[-2000:]}", pytrace=False)
            time.sleep(0.1)   # polling a starting server, bounded by the deadline


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """One Voila per notebook, each serving its slider cells."""
    servers, params = {}, {}
    for name in (NB06, NB05):
        folder = tmp_path_factory.mktemp(f"voila-{name[:2]}")
        params[name] = _slider_notebook(name, folder)[1]
        if name == NB05:
            _broken_notebook(folder)   # served by the same Voila, opened after notebook 05's panel
        servers[name] = _start_voila(folder, tmp_path_factory.mktemp(f"jupyter-home-{name[:2]}"))
    try:
        deadline = time.monotonic() + 90
        for v in servers.values():
            _wait_up(v, deadline)
        yield {"url": lambda name, page=None: (f"{servers[name]['base']}/voila/render/{page or name}.ipynb"
                                              f"?token={servers[name]['token']}"),
               "params": params, "log": lambda name: servers[name]["log"]}
    finally:
        for v in servers.values():
            v["proc"].terminate()
        for v in servers.values():
            try:
                v["proc"].wait(20)
            except subprocess.TimeoutExpired:
                v["proc"].kill()


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True)
        yield b
        b.close()


class Page:
    """A page in its own context: non-local requests blocked, console errors collected."""

    def __init__(self, browser):
        self.blocked, self.errors, self.sockets = [], [], []
        self.context = browser.new_context(viewport={"width": 1280, "height": 900})
        self.context.route("**/*", self._route)
        self.page = self.context.new_page()
        self.page.on("console", self._console)
        self.page.on("pageerror", lambda exc: self.errors.append(f"page error: {exc}"))
        self.page.on("websocket", lambda ws: self.sockets.append(ws.url))

    def _route(self, route):
        url = urlparse(route.request.url)
        if url.scheme in ("file", "data", "blob") or url.hostname in LOCAL:
            route.continue_()
        else:
            self.blocked.append(route.request.url)
            route.abort("blockedbyclient")

    def _console(self, msg):
        if msg.type != "error":
            return
        where = (msg.location or {}).get("url", "")
        if msg.text.startswith("Failed to load resource") and where in self.blocked:
            return   # the test's own network block (Voila's lab template links Font Awesome from a CDN)
        self.errors.append(f"console error: {msg.text} ({where})")

    def non_local_sockets(self):
        return [u for u in self.sockets if urlparse(u).hostname not in LOCAL]


@pytest.fixture(scope="module")
def panels(server, browser):
    """Both slider pages, opened at once so that their kernels run side by side."""
    pages = {}
    for name in (NB06, NB05):
        pages[name] = Page(browser)
        pages[name].page.goto(server["url"](name), wait_until="commit", timeout=PANEL_TIMEOUT)
    yield pages
    for p in pages.values():
        p.context.close()


def report_fixture(filename):
    """A module fixture: a dict the tests fill, written to build/browser/``filename`` at the end."""
    @pytest.fixture(scope="module")
    def report():
        data = {}
        yield data
        OUT.mkdir(parents=True, exist_ok=True)
        (OUT / filename).write_text(json.dumps(data, indent=2), encoding="utf-8")
    return report


report = report_fixture("report.json")


# ----------------------------------------------------------------------------- the panel, as a reader uses it

def _sel(part):
    return "." + DOM_CLASSES[part]


class Panel:
    def __init__(self, page, server, name):
        self.page, self.p = page.page, page
        self.name = name
        t0 = time.monotonic()
        try:
            self.page.wait_for_selector(f"{_sel('output')} img", timeout=PANEL_TIMEOUT)
        except Exception:
            body = self.page.inner_text("body") if self.page.query_selector("body") else ""
            pytest.fail(f"{name}: the slider panel did not appear within {PANEL_TIMEOUT / 1000:.0f} s; page text:\n"
                        f"{body[-3000:]}\nVoila log:\n{server['log'](name).read_text()[-2000:]}", pytrace=False)
        self.ready_after = time.monotonic() - t0
        self.state = self._state()

    def _state(self):
        return self.page.evaluate("""(s) => {
            const out = document.querySelector(s.output);
            const img = out ? out.querySelector('img') : null;
            return {text: out ? out.innerText : '', img: img ? img.src : '',
                    img_ok: !!(img && img.complete && img.naturalWidth > 0)};
        }""", {"output": _sel("output")})

    def gains(self):
        return tuple(float(self.page.inner_text(f"{_sel(k)} .widget-readout")) for k in ("Kp", "Ki", "Kd"))

    def picked(self, part):
        return self.page.eval_on_selector(f"{_sel(part)} select", "e => e.value")

    # the moves
    def type_readout(self, gain, value):
        ro = self.page.locator(f"{_sel(gain)} .widget-readout")
        ro.click()
        self.page.keyboard.press("Control+A")
        self.page.keyboard.type(value)
        self.page.keyboard.press("Enter")

    def key(self, gain, key):
        self.page.locator(f"{_sel(gain)} .noUi-handle").focus()
        self.page.keyboard.press(key)

    def pick(self, part, option):
        self.page.select_option(f"{_sel(part)} select", option)

    def expect(self, oracle, labels, what, timeout=MOVE_TIMEOUT):
        """Wait for the printed ``labels`` lines and the figure to change, then compare with the oracle.

        The gains are read from the readouts after the redraw (the values the callback ran with);
        ``oracle(gains, reference, plant)`` gives the expected numbers; ``timeout`` [ms] bounds the wait.
        """
        labels = [f"{k}:" for k in labels]
        before = self.state
        try:
            self.page.wait_for_function("""(a) => {
                const out = document.querySelector(a.output);
                if (!out) return false;
                const img = out.querySelector('img');
                const text = out.innerText;
                const lines = text.split('\\n').map(l => l.trim());
                return text !== a.text && img && img.src !== a.img && img.complete && img.naturalWidth > 0
                       && a.labels.every(l => lines.some(x => x.startsWith(l)));
            }""", arg={"output": _sel("output"), "text": before["text"], "img": before["img"], "labels": labels},
                timeout=timeout)
        except Exception:
            now = self._state()
            pytest.fail(f"{self.name}, {what}: the panel did not redraw within {timeout / 1000:.0f} s; "
                        f"it shows:\n{now['text']}\nexpected lines {labels}", pytrace=False)
        self.state = self._state()
        gains, ref, plant = self.gains(), self.picked("reference"), self.picked("plant")
        bad = mismatches(parse_readouts(self.state["text"]), oracle(gains, ref, plant))
        assert not bad, f"{self.name}, {what} (gains {gains}, {ref}, {plant}): printed\n{self.state['text']}\n" + \
            "\n".join(bad)
        assert self.state["img_ok"] and self.state["img"] != before["img"], f"{self.name}, {what}: figure unchanged"
        return {"move": what, "gains": gains, "reference": ref, "plant": plant,
                "printed": self.state["text"].strip().splitlines()}


def _drive(panel, oracle, lines, moves, screenshot):
    """Make each move, then check the panel against ``oracle(gains, reference, plant)``.

    ``lines(reference, plant)`` are the labels of the lines the panel prints for the pickers' choice.
    """
    done = []
    for what, move in moves:
        t0 = time.monotonic()
        move(panel)
        labels = lines(panel.picked("reference"), panel.picked("plant"))   # a <select> changes at once
        done.append(panel.expect(oracle, labels, what) | {"seconds": round(time.monotonic() - t0, 2)})
    OUT.mkdir(parents=True, exist_ok=True)
    panel.page.locator(_sel("panel")).screenshot(path=str(screenshot))
    return done


# ----------------------------------------------------------------------------- tests

def test_notebook_06_sliders_over_the_wide_box(server, panels, report):
    oracle = Oracle(server["params"][NB06])
    panel = Panel(panels[NB06], server, NB06)
    moves = [("Kp typed 3.2", lambda pn: pn.type_readout("Kp", "3.2")),
             ("Ki End (keyboard)", lambda pn: pn.key("Ki", "End")),
             ("Kd typed 0.05", lambda pn: pn.type_readout("Kd", "0.05")),
             ("reference: sine", lambda pn: pn.pick("reference", "sine")),
             ("plant: emulator", lambda pn: pn.pick("plant", "emulator"))]
    lines = lambda ref, plant: [f"{k}, {ref}" for k in (("ARX model", "emulator") if plant == "both" else (plant,))] + [
        "model"]
    done = _drive(panel, oracle.nb06, lines, moves, OUT / "06_gain_sliders.png")
    report[NB06] = {"panel ready after [s]": round(panel.ready_after, 1), "moves": done,
                    "blocked": sorted(set(panels[NB06].blocked))}
    assert not panels[NB06].errors, "\n".join(panels[NB06].errors)
    assert not panels[NB06].non_local_sockets()


def test_notebook_05_sliders(server, panels, report):
    oracle = Oracle(server["params"][NB05])
    panel = Panel(panels[NB05], server, NB05)
    moves = [("Kp typed 2.5", lambda pn: pn.type_readout("Kp", "2.5")),
             ("Ki End (keyboard)", lambda pn: pn.key("Ki", "End")),
             ("Kd typed 0.02", lambda pn: pn.type_readout("Kd", "0.02")),
             ("reference: sine", lambda pn: pn.pick("reference", "sine")),
             ("plant: emulator", lambda pn: pn.pick("plant", "emulator"))]
    done = _drive(panel, oracle.nb05, lambda ref, plant: [f"{plant}, {ref}"], moves, OUT / "05_gain_sliders.png")
    report[NB05] = {"panel ready after [s]": round(panel.ready_after, 1), "moves": done,
                    "blocked": sorted(set(panels[NB05].blocked))}
    assert not panels[NB05].errors, "\n".join(panels[NB05].errors)
    assert not panels[NB05].non_local_sockets()


def test_readout_parser_and_comparison():
    """The comparison can fail: a number off by more than half its last printed digit is reported."""
    printed = parse_readouts("emulator, step: ISE 0.2315 cm² s, peak |u| 1.10 V, rise time 0.85 s, overshoot 2.5 %\n"
                             "model: Ms 1.60, PM 64.8 deg, load IAE 2.050 cm s (1 V load)")
    assert printed["emulator, step"] == {"ISE": (0.2315, 4), "peak |u|": (1.10, 2), "rise time": (0.85, 2),
                                         "overshoot": (2.5, 1)}
    assert printed["model"] == {"Ms": (1.6, 2), "PM": (64.8, 1), "load IAE": (2.05, 3)}
    assert not mismatches(printed, {"emulator, step": {"ISE": 0.23154, "overshoot": 2.46}})
    assert mismatches(printed, {"emulator, step": {"ISE": 0.2317}}) == [
        "emulator, step: ISE printed 0.2315, the package gives 0.2317"]
    assert "not printed" in mismatches(printed, {"model": {"GM": 2.0}})[0]


def test_a_broken_panel_is_reported(server, browser, report):
    """The checks can fail: a panel whose callback prints a wrong ISE, then one that stops redrawing.

    Served by notebook 05's Voila after its panel test (the identified model only, no tuning).
    """
    page = Page(browser)
    try:
        page.page.goto(server["url"](NB05, BROKEN), wait_until="commit", timeout=PANEL_TIMEOUT)
        panel = Panel(page, server, BROKEN)
        oracle = Oracle(server["params"][NB05]).nb05
        t0 = time.monotonic()
        panel.type_readout("Kp", "1.5")
        with pytest.raises(AssertionError, match=r"ISE printed .*, the package gives") as wrong:
            panel.expect(oracle, ["ARX model, step"], "Kp typed 1.5 (ISE printed 2 % high)")
        panel.type_readout("Kd", "0.04")
        with pytest.raises(pytest.fail.Exception, match="did not redraw") as stale:
            panel.expect(oracle, ["ARX model, step"], "Kd typed 0.04 (no figure)", timeout=3_000)
        report[BROKEN] = {"wrong number": str(wrong.value).splitlines()[-1], "no redraw": str(stale.value).splitlines()[0],
                          "seconds": round(time.monotonic() - t0, 2), "panel ready after [s]": round(panel.ready_after, 1)}
    finally:
        page.context.close()
