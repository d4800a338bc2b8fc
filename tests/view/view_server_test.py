#!/usr/bin/env python3
"""`nyqvol view`'s server, driven over HTTP: requests without the token, traversals, malformed and
huge parameters are refused with 4xx and the server keeps serving; a good request returns a valid
PNG; the command line the page copies renders the same pixels with `nyqvol render`; SIGINT stops it.

Usage: view_server_test.py CLI DATA_DIR TMP_DIR"""
import http.client
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from view_server import Viewer, decode_png, report  # noqa: E402

cli, data = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
tmp = os.path.join(sys.argv[3], "view_server_test")
os.makedirs(tmp, exist_ok=True)
failures = []


def check(condition, what):
    if not condition:
        failures.append(what)


def request(viewer, method, path, body=None):
    """(status, headers, body bytes) of one request with the path sent exactly as given."""
    connection = http.client.HTTPConnection(viewer.host, viewer.port, timeout=60)
    data = body if isinstance(body, (bytes, type(None))) else json.dumps(body).encode()
    connection.request(method, path, body=data, headers={"Content-Type": "application/json"})
    response = connection.getresponse()
    result = response.status, dict(response.getheaders()), response.read()
    connection.close()
    return result


def frame(**fields):
    body = {"azimuth": 40, "elevation": 15, "width": 48, "height": 40, "estimate": False}
    body.update(fields)
    return body


viewer = Viewer(cli, os.path.join(data, "tooth_103x94x161_uint8.raw"), "--size", "48x40", "--clip-plane", "0,0,-1,140")
t = "/" + viewer.token + "/"
check(len(viewer.token) == 32 and all(c in "0123456789abcdef" for c in viewer.token),
      "the token is 128 bits as 32 hex digits: %r" % viewer.token)
check(viewer.host == "127.0.0.1", "the server listens on 127.0.0.1 by default, not %r" % viewer.host)

# Without the token (or with another one), every path is refused and nothing runs.
for path in ["/", "/index.html", "/view.js", "/api/scene", "/" + "0" * 32 + "/", "/" + viewer.token,
             "/" + viewer.token[:-1] + "/api/scene", "/../" + viewer.token + "/", "/%2e%2e/etc/passwd"]:
    status, _, _ = request(viewer, "GET", path)
    check(status == 403, "GET %s without the token: %d, not 403" % (path, status))
status, _, _ = request(viewer, "POST", "/api/render", frame())
check(status == 403, "POST /api/render without the token: %d, not 403" % status)

# With it: the page, its files, and nothing else (no file system behind the paths).
for path, kind in [(t, "text/html"), (t + "view.js", "text/javascript"), (t + "view.css", "text/css")]:
    status, headers, body = request(viewer, "GET", path)
    check(status == 200 and headers.get("Content-Type", "").startswith(kind) and len(body) > 100,
          "GET %s: %d %s" % (path, status, headers.get("Content-Type")))
for path in [t + "../" + viewer.token + "/view.js", t + "%2e%2e/%2e%2e/etc/passwd", t + "..%2f..%2fetc%2fpasswd",
             t + "view.jsx", t + "api/", t + "api/render/../scene", t + "CMakeLists.txt"]:
    status, _, body = request(viewer, "GET", path)
    check(400 <= status < 500 and b"root:" not in body, "GET %s: %d, not 4xx" % (path, status))
status, _, body = request(viewer, "GET", t + "api/preset?name=../../../etc/passwd")
check(status == 404, "a preset name with a path: %d, not 404" % status)

# Malformed requests: 400 with a message, and the server goes on.
bad = [b"not json", b"[1, 2]", frame(width="abc"), frame(width=1e9), frame(width=100000, height=100000),
       frame(width=4096, height=4096 + 1), frame(width=2.5), frame(width=0), frame(step=-1), frame(step="x"),
       frame(step=1e-9), frame(sampling="bogus"), frame(elevation=91), frame(zoom=0), frame(shading="maybe"),
       frame(light=[0, 0, 0]), frame(light=[1, 2]), frame(clip_plane=[0, 0, 0, 1]), frame(clip_plane="x"),
       frame(tf="tooth"), frame(tf={"domain": [0, 255], "points": []}), frame(estimate="yes"),
       frame(tf={"domain": [0, 255], "points": [{"value": 0, "color": [2, 0, 0], "extinction": 1}]})]
for body in bad:
    status, _, text = request(viewer, "POST", t + "api/render", body)
    check(status == 400 and text.strip(), "bad request %r: %d %r, not 400 with a message" % (body, status, text[:80]))
status, _, _ = request(viewer, "POST", t + "api/render", b"{" + b" " * (2 << 20) + b"}")
check(status == 413, "a 2 MiB body: %d, not 413" % status)
status, _, _ = request(viewer, "GET", t + "api/render")
check(status in (404, 405), "GET of the render endpoint: %d" % status)

# A good request: a PNG of the size asked for, its statistics in a header.
status, headers, png = request(viewer, "POST", t + "api/render", frame())
check(status == 200 and headers.get("Content-Type") == "image/png", "a good frame: %d" % status)
w, h, channels, rows = decode_png(png)
check((w, h, channels) == (48, 40, 4), "the frame is 48x40 RGBA, not %dx%d with %d channels" % (w, h, channels))
check(any(any(r[3::4]) for r in rows), "the tooth covers some pixels")
stats = json.loads(headers["X-Nyqvol-Stats"])
check(stats["samples"] > 0 and stats["width"] == 48 and stats["mode"] == "uniform", "statistics: %r" % stats)
status, _, body = request(viewer, "GET", t + "api/scene")
scene = json.loads(body)
check(status == 200 and scene["dims"] == [103, 94, 161] and len(scene["histogram"]["counts"]) == 256 and
      "tooth_shaded" in scene["presets"] and "tooth_2d" not in scene["presets"], "the scene: %r" % scene.get("dims"))

# The copied command line renders the same pixels with `nyqvol render` (flags only, then a zoomed
# view with an edited transfer function, which it writes to files first).
edited = json.loads(request(viewer, "GET", t + "api/preset?name=tooth_shaded")[2])
edited["points"][5]["extinction"] = 0.9
cases = [("flags", frame(step=1.0)),
         ("files", frame(zoom=1.7, tf=edited, tf_name="tooth_shaded", shading="on", light=[0.3, 0.5, 1],
                         clip_plane=[1, 0, 0, -40], sampling="adaptive", oversampling=1.5)),
         ("target", frame(sampling="target", target_snr=25, azimuth=-70))]
for name, body in cases:
    status, headers, png = request(viewer, "POST", t + "api/render", body)
    if name == "target":
        plan = json.loads(headers["X-Nyqvol-Stats"]).get("target", {})
        check(plan.get("target_db") == 25 and plan.get("plan"), "the target's statistics: %r" % plan)
    status2, _, command = request(viewer, "POST", t + "api/command", body)
    folder = os.path.join(tmp, name)
    os.makedirs(folder, exist_ok=True)
    text = command.decode()
    check(text.count("nyqvol render ") == 1, "the command names nyqvol render once: %s" % text)
    check("--clip-plane 0,0,-1,140 " in text, "%s: the command keeps the viewer's own clip plane: %s" % (name, text))
    if name == "target":
        check("--target-snr 25 " in text and "--step" not in text, "the target's command: %s" % text)
    if name == "files":
        check("view_tf.json" in text and "view_camera.json" in text, "the edited case writes its files: %s" % text)
    script = text.replace("nyqvol render ", "'%s' render " % cli, 1)
    run = subprocess.run(["bash", "-c", script], cwd=folder, capture_output=True, text=True, timeout=60)
    check(run.returncode == 0, "%s: the command failed: %s%s" % (name, run.stderr, text))
    if run.returncode == 0:
        with open(os.path.join(folder, "view.png"), "rb") as f:
            check(decode_png(f.read()) == decode_png(png), "%s: `nyqvol render` drew other pixels than the page" % name)

# A samples-per-ray map of the frame.
status, _, body = request(viewer, "POST", t + "api/samples", frame())
samples = json.loads(body)
check(status == 200 and samples["columns"] * samples["rows"] == len(samples["samples"]) and samples["max"] > 0,
      "the samples map: %d %r" % (status, body[:80]))

# A second viewer on the port in use is refused (exit 2, one line naming it), not given a share of it.
second = subprocess.run([cli, "view", os.path.join(data, "nucleon_41x41x41_uint8.raw"), "--no-open", "--port",
                         str(viewer.port)], capture_output=True, text=True, timeout=30)
check(second.returncode == 2 and "cannot listen" in second.stderr and not second.stdout,
      "a second viewer on port %d: %d %r" % (viewer.port, second.returncode, second.stderr))
status, _, _ = request(viewer, "GET", t + "api/scene")
check(status == 200, "the first viewer serves on after the second was refused: %d" % status)

# Ctrl-C: the server stops and exits 0.
code = viewer.stop()
check(code == 0, "SIGINT: exit status %d, not 0: %s" % (code, "".join(viewer.stderr)))
check(any("stopped" in line for line in viewer.stderr), "SIGINT: no 'stopped' line: %s" % "".join(viewer.stderr))
report(failures)
