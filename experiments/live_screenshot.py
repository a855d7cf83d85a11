"""Runs a `cosim run ... --live` command, watches its live view in headless
Chromium (Debian's, driven by Playwright) and saves screenshots of the page: one
when the run has reached a share of its time, one at its end.

    .venv/bin/python experiments/live_screenshot.py results/live-view.png \
        [--at 0.5] [--nice 19] -- target/release/cosim run experiments/rh_emulator.toml --live --live-wait 60

The page's picture and plots are what an operator sees while the run goes on.
Exits with the command's exit code (or 1 if the page never saw the run)."""

import argparse
import os
import subprocess
import sys
import threading
from pathlib import Path

from playwright.sync_api import sync_playwright

# No background networking (this machine's network is closed); no sandbox (root).
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]
CHROMIUM = "/usr/bin/chromium"


def launch(p, chromium=CHROMIUM):
    """Debian's headless Chromium through Playwright `p` (sync_playwright())."""
    return p.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS, headless=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path, help="the screenshot at the end (X.png; X.during.png the one during the run)")
    ap.add_argument("--at", type=float, default=0.5, help="share of the run's time of the first screenshot")
    ap.add_argument("--chromium", default=CHROMIUM)
    ap.add_argument("--no-browser", action="store_true",
                    help="read the page's event stream without a browser (nothing drawn, no "
                         "screenshot): what the server and the run cost without the drawing")
    ap.add_argument("--nice", type=int, default=0,
                    help="run the browser at this nice value (the run keeps its own): on a "
                         "machine with few cores the page's drawing competes with the run")
    ap.usage = "live_screenshot.py OUT.png [--at SHARE] [--chromium PATH] [--nice N] -- COMMAND..."
    argv = sys.argv[1:]
    if "--" not in argv:
        ap.error("give the cosim command after --")
    split = argv.index("--")
    args = ap.parse_args(argv[:split])
    command = argv[split + 1:]
    if not command:
        ap.error("give the cosim command after --")
    proc = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    try:
        return watch(args, proc)
    finally:
        # A failed wait (a timeout, a crashed browser) leaves no run behind.
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def watch(args, proc):
    url, seen = [None], threading.Event()

    def read():
        for line in proc.stderr:
            sys.stderr.write(line)
            if line.startswith("live view: http") and url[0] is None:
                url[0] = line.split(": ", 1)[1].strip()
                seen.set()
        seen.set()

    threading.Thread(target=read, daemon=True).start()
    if args.nice:
        os.nice(args.nice)  # this process and the browser it starts; the run started above
    seen.wait(300)
    if url[0] is None:
        print("live_screenshot: the command printed no live view address", file=sys.stderr)
        proc.kill()
        return 1
    if args.no_browser:
        return read_stream(url[0], proc)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    during = args.out.with_suffix(".during.png")
    with sync_playwright() as p:
        browser = launch(p, args.chromium)
        page = browser.new_page(viewport={"width": 1600, "height": 1000})
        page.goto(url[0])
        page.wait_for_function("() => window.cosimLive && window.cosimLive.meta", timeout=60_000)
        meta = page.evaluate("() => window.cosimLive.meta")
        at = meta["start"] + args.at * (meta["stop"] - meta["start"])
        page.wait_for_function(
            f"() => {{ const L = window.cosimLive; return (L.lastFrame && L.lastFrame.t >= {at!r})"
            " || L.state === 'finished' || L.state === 'failed'; }", timeout=600_000, polling=20)
        page.screenshot(path=str(during))
        page.wait_for_function("() => ['finished', 'failed'].includes(window.cosimLive.state)",
                               timeout=600_000)
        page.wait_for_timeout(300)
        page.screenshot(path=str(args.out))
        frames = page.evaluate("() => window.cosimLive.frames")
        browser.close()
    code = proc.wait()
    print(f"live view: {frames} updates received; screenshots {during} and {args.out}", file=sys.stderr)
    return code if frames > 0 else (code or 1)


def read_stream(url, proc):
    """The page's /events read as the page would, counted, not drawn."""
    import urllib.request
    base, _, query = url.partition("?")
    frames, state = 0, None
    with urllib.request.urlopen(base.rstrip("/") + "/events" + ("?" + query if query else ""),
                                timeout=600) as r:
        event = None
        for raw in r:
            line = raw.decode().rstrip("\n")
            if line.startswith("event: "):
                event = line[7:]
            elif line.startswith("data: ") and event == "frame":
                frames += 1
            elif line.startswith("data: ") and event == "state":
                state = line
                if '"finished"' in line or '"failed"' in line:
                    break
    code = proc.wait()
    print(f"live view: {frames} updates received (no browser); {state}", file=sys.stderr)
    return code if frames > 0 else (code or 1)


if __name__ == "__main__":
    sys.exit(main())
