"""The live view in headless Chromium (Debian's chromium, driven by Playwright):
a paced run's page receives its rows at >= 20 updates/s, the values it shows at a
model time are the results file's row of that time, the picture follows the
models' own pose outputs and moves; `cosim view` replays the results in the same
page. Screenshots go to results/."""

import csv
import json
import math
import subprocess
import sys
import threading
import urllib.error
import urllib.request

import pytest
from playwright.sync_api import sync_playwright

from conftest import ROOT, cosim_binary

sys.path.insert(0, str(ROOT / "experiments"))
from live_screenshot import launch as browser  # noqa: E402


class Cosim:
    """A cosim process whose stderr is read on a thread; `url` once it printed it."""

    def __init__(self, args, cwd):
        self.proc = subprocess.Popen([str(cosim_binary()), *args], cwd=cwd,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.lines = []
        self.url = None
        self.ready = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append(line.rstrip("\n"))
            if line.startswith("live view: http"):
                self.url = line.split(": ", 1)[1].strip()
                self.ready.set()
        self.ready.set()

    def wait_url(self, timeout=120):
        self.ready.wait(timeout)
        assert self.url, "cosim printed no live view address:\n" + "\n".join(self.lines)
        return self.url

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(10)


def read_results(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    names = [h.split(" [")[0] for h in rows[0]]
    by_time = {}
    for r in rows[1:]:
        values = [float(x) for x in r]
        by_time[values[0]] = dict(zip(names, values))
    return names, by_time


def item(pic, role, of):
    """The picture item of `of` with this role, in any view."""
    for view in pic:
        for it in view:
            if it.get("role") == role and it.get("of") == of:
                return it
    raise AssertionError(f"no {role} of {of} in the picture: {json.dumps(pic)[:400]}")


def check_picture_against_row(pic, row):
    """The picture's geometry against the models' own outputs in the results: the
    jumper's chain (from its joint angles and body height) ends at the jumper's
    tip, the robot's arm (from its joint angles and link table) at its foot tip."""
    chain = item(pic, "segments", "jumper")["pts"]
    assert len(chain) == 8
    assert abs(chain[6] - row["jumper.tip.x"]) < 1e-9 and abs(chain[7] - row["jumper.tip.z"]) < 1e-9, (chain, row["jumper.tip.x"], row["jumper.tip.z"])
    foot = item(pic, "foot", "robot")["pts"]
    assert abs(foot[-2] - row["robot.ee.x"]) < 1e-9 and abs(foot[-1] - row["robot.ee.z"]) < 1e-9, (foot, row["robot.ee.x"], row["robot.ee.z"])


def check_values(values, names, row):
    for name, value in zip(names, values):
        want = row[name]
        if value is None:
            assert not math.isfinite(want), name
        else:
            assert value == want, (name, value, want)


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    """rh_live.toml (the reverse-haptics jump paced at a tenth of real time) with
    --live, watched by a page from its first step; the page's snapshots taken
    every 50 ms, the results, and the page's own counters at the end."""
    out = tmp_path_factory.mktemp("live") / "rh_live.csv"
    cosim = Cosim(["run", "experiments/rh_live.toml", "--live", "--live-wait", "60", "-o", str(out)], ROOT)
    try:
        url = cosim.wait_url()
        assert url.startswith("http://127.0.0.1:") and "token" not in url
        snapshots, pictures = [], set()
        with sync_playwright() as p:
            b = browser(p)
            page = b.new_page(viewport={"width": 1400, "height": 900})
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            page.wait_for_function("() => window.cosimLive && window.cosimLive.frames > 0", timeout=60_000)
            while True:
                s = page.evaluate("""() => { const L = window.cosimLive;
                    return {state: L.state, frame: L.lastFrame,
                            picture: document.querySelector('canvas.view').toDataURL()}; }""")
                if s["frame"]:
                    snapshots.append(s["frame"])
                pictures.add(s["picture"])
                if s["state"] in ("finished", "failed"):
                    break
                assert cosim.proc.poll() is None or s["state"] == "running", "\n".join(cosim.lines)
                page.wait_for_timeout(50)
            # The page shows the last row it got (it draws it on the end of the run).
            page.wait_for_function(
                "() => { const L = window.cosimLive; return L.lastFrame && "
                "Number(document.querySelector('#values-time').textContent) === L.lastFrame.t; }",
                timeout=60_000)
            final = page.evaluate("""() => { const L = window.cosimLive;
                const cells = {};
                for (const tr of document.querySelectorAll('#values tr[data-name]'))
                    cells[tr.dataset.name] = tr.querySelector('.value').textContent;
                return {frames: L.frames, arrivals: L.arrivals, last: L.lastFrame, state: L.state,
                        columns: L.meta.columns.map(c => c.name),
                        shownTime: document.querySelector('#values-time').textContent, cells}; }""")
            (ROOT / "results").mkdir(exist_ok=True)
            page.screenshot(path=str(ROOT / "results" / "live-view-test.png"))
            b.close()
        code = cosim.proc.wait(60)
    finally:
        cosim.stop()
    assert code in (0, 4), f"cosim run exited {code}:\n" + "\n".join(cosim.lines)
    assert not errors, errors
    return {"out": out, "snapshots": snapshots, "pictures": pictures, "final": final,
            "lines": cosim.lines}


def test_a_paced_runs_page_gets_at_least_20_updates_a_second(live_run):
    final = live_run["final"]
    assert final["state"] == "finished"
    arrivals = final["arrivals"]
    # The run takes 2 s of wall time; the page's own clock (ms) at each frame's
    # arrival (50 a second are sent).
    assert len(arrivals) >= 20, len(arrivals)
    rate = (len(arrivals) - 1) / ((arrivals[-1] - arrivals[0]) / 1000)
    assert rate >= 20, f"{rate:.1f} updates/s"


def test_the_values_shown_are_the_results_rows_of_their_time(live_run):
    names, by_time = read_results(live_run["out"])
    meta_names = [n for n in names[1:]]
    snapshots = live_run["snapshots"]
    assert len({s["t"] for s in snapshots}) >= 10
    # The recorded columns, then the loop's own two.
    assert live_run["final"]["columns"] == meta_names + ["live.lateness", "live.missed"]
    for s in snapshots:
        assert s["t"] in by_time, s["t"]
        assert len(s["v"]) == len(meta_names) + 2
        check_values(s["v"][: len(meta_names)], meta_names, by_time[s["t"]])
        lateness, missed = s["v"][-2:]
        assert lateness >= 0 and missed == int(missed) >= 0 and missed == s["missed"]
    final = live_run["final"]
    t = float(final["shownTime"])
    assert t == final["last"]["t"] == max(by_time), (t, max(by_time))
    assert final["cells"], "the values table shows nothing"
    for name, text in final["cells"].items():
        want = by_time[t][name]
        assert abs(float(text) - want) <= 5e-6 * abs(want) + 1e-300, (name, text, want)


def test_the_picture_follows_the_models_and_moves(live_run):
    names, by_time = read_results(live_run["out"])
    for s in live_run["snapshots"][:: max(1, len(live_run["snapshots"]) // 10)]:
        check_picture_against_row(s["pic"], by_time[s["t"]])
    assert len(live_run["pictures"]) >= 5, "the picture did not move"
    assert any("also recording" in l for l in live_run["lines"]), live_run["lines"]


def test_view_replays_a_finished_run_in_the_same_page(live_run):
    names, by_time = read_results(live_run["out"])
    cosim = Cosim(["view", str(live_run["out"]), "--serve-for", "300"], ROOT)
    try:
        url = cosim.wait_url()
        with sync_playwright() as p:
            b = browser(p)
            page = b.new_page(viewport={"width": 1400, "height": 900})
            page.goto(url)
            page.wait_for_function("() => window.cosimLive && window.cosimLive.mode === 'replay' && window.cosimLive.seek", timeout=60_000)
            times = sorted(by_time)
            drawn = set()
            for t in (times[len(times) // 5], times[len(times) // 2], times[-1]):
                page.evaluate(f"() => window.cosimLive.seek({t!r})")
                shown = page.evaluate("""() => ({t: Number(document.querySelector('#values-time').textContent),
                    frame: window.cosimLive.lastFrame,
                    picture: document.querySelector('canvas.view').toDataURL()})""")
                assert shown["t"] == t, (shown["t"], t)
                check_values(shown["frame"]["v"], names[1:], by_time[t])
                check_picture_against_row(shown["frame"]["pic"], by_time[t])
                drawn.add(shown["picture"])
            assert len(drawn) == 3, "the picture did not move between the three times"
            page.screenshot(path=str(ROOT / "results" / "live-view-replay-test.png"))
            b.close()
    finally:
        cosim.stop()


def test_the_page_only_watches_and_a_non_loopback_view_needs_its_token(live_run):
    cosim = Cosim(["view", str(live_run["out"]), "--addr", "0.0.0.0:0", "--serve-for", "120"], ROOT)
    try:
        url = cosim.wait_url()
        assert "?token=" in url
        token = url.split("?token=")[1]
        port = url.split(":")[2].split("/")[0]
        base = f"http://127.0.0.1:{port}"

        def status(path, method="GET", data=None):
            try:
                with urllib.request.urlopen(urllib.request.Request(base + path, method=method, data=data), timeout=10) as r:
                    return r.status, r.read()
            except urllib.error.HTTPError as e:
                return e.code, e.read()

        assert status("/meta")[0] == 403
        assert status("/data?token=wrong")[0] == 403
        code, body = status(f"/meta?token={token}")
        assert code == 200 and json.loads(body)["mode"] == "replay"
        assert status(f"/meta?token={token}", "POST", b"x")[0] == 405
        assert status(f"/data?token={token}", "PUT", b"x")[0] == 405
    finally:
        cosim.stop()


def test_a_bad_live_address_is_refused_before_anything_runs(tmp_path):
    out = tmp_path / "jump.csv"
    r = subprocess.run([str(cosim_binary()), "run", "experiments/jump.toml", "--live", "nowhere",
                        "-o", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "--live nowhere: not an address to listen on; give HOST:PORT" in r.stderr, r.stderr
    assert not out.exists(), "no results file for a run that did not start"
