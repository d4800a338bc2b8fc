#!/usr/bin/env python3
"""`nyqvol view`'s page in a real browser: Debian's chromium, headless, driven through the DevTools
protocol. It loads the page, waits for the first refined frame, drags the image (the picture must
change), drags a transfer-function point (the picture must change again) and saves a screenshot
into the test's folder. Exits 77 (a skip to ctest) without chromium or python3-websocket.

Usage: view_browser_test.py CLI DATA_DIR TMP_DIR [--measure [--screenshot FILE]]
  --measure: the tooth at 512x512 with the demo's shaded preset (view 90,10, up +z): prints the
  time to the first frame, the frames per second while dragging and the time to refine after the
  last input."""
import base64
import json
import os
import shutil
import subprocess
import sys
import threading
import time
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from view_server import Viewer, decode_png, report  # noqa: E402

try:
    import websocket
except ImportError:
    print("SKIP: python3-websocket is not installed (scripts/setup.sh installs it)")
    sys.exit(77)
chromium = shutil.which("chromium") or shutil.which("chromium-browser")
if not chromium:
    print("SKIP: chromium is not installed (scripts/setup.sh installs it)")
    sys.exit(77)

cli, data = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
tmp = os.path.join(sys.argv[3], "view_browser_test")
measure = "--measure" in sys.argv
shutil.rmtree(tmp, ignore_errors=True)
os.makedirs(tmp)
failures = []


def check(condition, what):
    if not condition:
        failures.append(what)


class Browser:
    """Headless chromium with one page, spoken to over the DevTools protocol."""

    def __init__(self, folder):
        self.process = subprocess.Popen(
            [chromium, "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
             "--mute-audio", "--remote-debugging-port=0", "--remote-allow-origins=*",
             "--user-data-dir=" + os.path.join(folder, "profile"),
             "--window-size=1100,760", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        endpoint = None
        for line in self.process.stderr:  # "DevTools listening on ws://127.0.0.1:PORT/devtools/browser/ID"
            if "DevTools listening on" in line:
                endpoint = line.split("ws://", 1)[1].split("/", 1)[0]
                break
        if endpoint is None:
            raise RuntimeError("chromium did not print its DevTools address")
        # Keep reading its log, so that a full pipe never stops it.
        threading.Thread(target=lambda: [None for _ in self.process.stderr], daemon=True).start()
        with urllib.request.urlopen("http://%s/json/list" % endpoint, timeout=10) as r:
            page = [t for t in json.load(r) if t["type"] == "page"][0]
        self.ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=60, suppress_origin=True)
        self.next = 0

    def call(self, method, **params):
        self.next += 1
        self.ws.send(json.dumps({"id": self.next, "method": method, "params": params}))
        while True:
            message = json.loads(self.ws.recv())
            if message.get("id") == self.next:
                if "error" in message:
                    raise RuntimeError("%s: %s" % (method, message["error"]))
                return message.get("result", {})

    def eval(self, expression):
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in result:
            raise RuntimeError("%s: %s" % (expression, result["exceptionDetails"]))
        return result["result"].get("value")

    def wait(self, expression, what, timeout=20):
        """Polls until the page says `expression` holds (the page's own state, not a guess at timing)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.eval(expression)
            if value:
                return value
            time.sleep(0.02)
        raise RuntimeError("timed out waiting for " + what)

    def mouse(self, kind, x, y, buttons):
        self.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", buttons=buttons, clickCount=1)

    def drag(self, start, offsets, pause=0.0):
        self.mouse("mousePressed", start[0], start[1], 1)
        for dx, dy in offsets:
            self.mouse("mouseMoved", start[0] + dx, start[1] + dy, 1)
            if pause:
                time.sleep(pause)  # --measure only: input at a hand's pace, 60 moves a second
        self.mouse("mouseReleased", start[0] + offsets[-1][0], start[1] + offsets[-1][1], 0)

    def close(self):
        self.process.terminate()
        try:
            self.process.wait(10)
        except subprocess.TimeoutExpired:
            self.process.kill()


def centre(browser, element):
    r = browser.eval("(() => { const r = document.getElementById('%s').getBoundingClientRect();"
                     " return [r.left + r.width / 2, r.top + r.height / 2]; })()" % element)
    return r[0], r[1]


def frames_after(browser, count, what):
    """Waits for a refined frame after `count` of them and returns the page's view object."""
    return browser.wait("window.nyqvolView && nyqvolView.refinedFrames > %d && nyqvolView.lastKind === 'refine' && "
                        "nyqvolView.lastStats && nyqvolView" % count, what)


def run_test(browser, viewer):
    browser.call("Page.enable")
    browser.call("Page.navigate", url=viewer.url)
    first = frames_after(browser, 0, "the first refined frame")
    check(first["coarseFrames"] >= 1, "a coarse frame came before the refined one")
    check(first["lastStats"]["samples"] > 0, "the refined frame's statistics: %r" % first["lastStats"])
    check("estimated_snr_db" in first["lastStats"], "the refined frame carries the error estimate")
    # Drag the image: it turns, coarse frames while dragging, then a refined one.
    coarse = first["coarseFrames"]
    browser.drag(centre(browser, "image"), [(12 * i, 4 * i) for i in range(1, 9)])
    dragged = frames_after(browser, first["refinedFrames"], "the frame after the drag")
    check(dragged["digest"] != first["digest"], "dragging did not change the picture")
    check(dragged["coarseFrames"] > coarse, "no coarse frame while dragging")
    check(dragged["state"]["az"] != first["state"]["az"], "dragging did not turn the view")
    # Drag the dentin's opacity point down: the picture changes again.
    point = browser.eval("nyqvolView.tfPointClient(5)")
    before = browser.eval("nyqvolView.state.tf.points[5].extinction")
    browser.drag(point, [(0, 6 * i) for i in range(1, 6)])
    edited = frames_after(browser, dragged["refinedFrames"], "the frame after the transfer-function edit")
    after = browser.eval("nyqvolView.state.tf.points[5].extinction")
    check(after < before, "the point's extinction did not fall: %r -> %r" % (before, after))
    check(edited["digest"] != dragged["digest"], "editing the transfer function did not change the picture")
    # The samples-per-ray overlay and the command line the page copies.
    browser.eval("document.getElementById('spp').click()")
    browser.wait("document.getElementById('s-spp').textContent.includes('per ray (red)')", "the samples-per-ray overlay")
    browser.eval("document.getElementById('copy-command').click()")
    command = browser.wait("document.getElementById('command').value", "the command line")
    check(command.startswith("cat > view_tf.json") and "nyqvol render " in command and "--tf view_tf.json" in command,
          "the copied command after an edit writes the function first: %s" % command)
    check(browser.eval("nyqvolView.errors") == 0, "the page saw %d failed requests" % browser.eval("nyqvolView.errors"))
    shot = base64.b64decode(browser.call("Page.captureScreenshot", format="png")["data"])
    with open(os.path.join(tmp, "page.png"), "wb") as f:
        f.write(shot)
    check(decode_png(shot)[0] > 500, "the screenshot is a PNG of the page")


def run_measure(browser, viewer):
    browser.call("Page.enable")
    browser.call("Page.navigate", url=viewer.url)
    first = frames_after(browser, 0, "the first refined frame")
    print("time to the first frame: %.0f ms (coarse), the first refined frame %.0f ms, after navigation"
          % (first["firstFrameMs"], first["firstRefinedMs"]))
    start = centre(browser, "image")
    browser.drag(start, [(round(300 * (i / 180.0)), 0) for i in range(1, 181)], pause=1 / 60)
    done = frames_after(browser, first["refinedFrames"], "the refined frame after the drag")
    d = done["drag"]
    print("while dragging: %d coarse frames in %.0f ms = %.1f frames/s (coarse size 1/%d)"
          % (d["frames"], d["endMs"] - d["startMs"], 1000.0 * d["frames"] / (d["endMs"] - d["startMs"]),
             done["state"]["coarseScale"]))
    print("refined to the chosen quality %.0f ms after the last input (render %.0f ms, estimate %.0f ms)"
          % (done["refineAfterInputMs"], 1000 * done["lastStats"]["render_seconds"],
             1000 * done["lastStats"].get("estimate_seconds", 0)))
    if "--screenshot" in sys.argv:
        height = browser.eval("document.documentElement.scrollHeight")
        browser.call("Emulation.setDeviceMetricsOverride", width=1100, height=height, deviceScaleFactor=1, mobile=False)
        shot = base64.b64decode(browser.call("Page.captureScreenshot", format="png")["data"])
        with open(sys.argv[sys.argv.index("--screenshot") + 1], "wb") as f:
            f.write(shot)


tooth = os.path.join(data, "tooth_103x94x161_uint8.raw")
args = ["--tf", "tooth_shaded", "--view", "90,10", "--up", "+z"]
viewer = Viewer(cli, tooth, *(args + (["--size", "512x512"] if measure else ["--size", "256x256"])))
browser = Browser(tmp)
try:
    (run_measure if measure else run_test)(browser, viewer)
finally:
    browser.close()
    check(viewer.stop() == 0, "the viewer did not stop cleanly on SIGINT")
report(failures)
