#!/usr/bin/env python3
"""By-hand benchmark: VTK's vtkFixedPointVolumeRayCastMapper against nyqvol.

Same scene for both (volume, transfer function, camera taken from nyqvol's
--stats JSON), one thread each. Every image is compared with a fine-step
nyqvol ground truth using the paper SNR of docs/conventions.md,
10 log10(||x|| / ||x - y||), x the truth, over the premultiplied R,G,B
channels (VTK composites over black, so its RGB is premultiplied; its
framebuffer alpha is not comparable, see vtk_bench.md).

Pure Python 3 (no numpy needed). EXR is read with OpenImageIO's Python module
if present, else `oiiotool --dumpdata`, else imageio.

    xvfb-run -a python3 scripts/vtk_bench.py            # defaults: tooth, 256x256
    python3 scripts/vtk_bench.py --no-vtk               # nyqvol rows only

See scripts/vtk_bench.md.
"""

import argparse
import ctypes
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DEBIAN_PYTHON = "/usr/bin/python3"   # python3-vtk9 installs into /usr/lib/python3/dist-packages


class BenchError(Exception):
    """A failure reported as one line on stderr (exit status 2)."""


# ----------------------------------------------------------------------------- images

def read_exr_rgba(path):
    """Return (width, height, flat list of floats RGBA, row 0 at the top)."""
    try:
        import OpenImageIO as oiio  # noqa: N813
        inp = oiio.ImageInput.open(path)
        if not inp:
            raise BenchError("OpenImageIO cannot open %s: %s" % (path, oiio.geterror()))
        spec = inp.spec()
        px = inp.read_image(0, 0, 0, 4, "float")
        inp.close()
        flat = [float(v) for v in px.reshape(-1)] if hasattr(px, "reshape") else list(px)
        return spec.width, spec.height, flat
    except ImportError:
        pass
    if shutil.which("oiiotool"):
        out = subprocess.run(["oiiotool", "--dumpdata", path], capture_output=True, text=True)
        if out.returncode != 0:
            raise BenchError("oiiotool --dumpdata %s failed: %s" % (path, out.stderr.strip()))
        head = re.search(r":\s*(\d+)\s*x\s*(\d+),\s*(\d+) channel", out.stdout)
        if not head or head.group(3) != "4":
            raise BenchError("unexpected oiiotool header for %s" % path)
        w, h = int(head.group(1)), int(head.group(2))
        flat = [0.0] * (w * h * 4)
        n = 0
        for m in re.finditer(r"Pixel \((\d+), (\d+)\):\s*(\S+) (\S+) (\S+) (\S+)", out.stdout):
            x, y = int(m.group(1)), int(m.group(2))
            i = 4 * (y * w + x)
            flat[i:i + 4] = [float(m.group(k)) for k in (3, 4, 5, 6)]
            n += 1
        if n != w * h:
            raise BenchError("oiiotool --dumpdata %s: %d pixels, expected %d" % (path, n, w * h))
        return w, h, flat
    try:
        import imageio.v3 as iio
        a = iio.imread(path)
        h, w = a.shape[0], a.shape[1]
        return w, h, [float(v) for v in a.reshape(-1)]
    except ImportError:
        raise BenchError("no EXR reader: need the OpenImageIO Python module, oiiotool, or imageio")


def compare(truth, test, channels):
    """Paper SNR and friends over the given channel indices (0..3) of RGBA lists."""
    ts = es = 0.0
    mx = tmax = 0.0
    n = 0
    for i in range(0, len(truth), 4):
        for c in channels:
            x = truth[i + c]
            d = x - test[i + c]
            ts += x * x
            es += d * d
            mx = max(mx, abs(d))
            tmax = max(tmax, x)
            n += 1
    if es == 0.0:
        return {"snr_db": math.inf, "psnr_db": math.inf, "rmse": 0.0, "max_abs_error": 0.0}
    snr = 5.0 * math.log10(ts / es) if ts > 0 else -math.inf
    mse = es / n
    peak = tmax if tmax > 0 else 1.0
    return {"snr_db": snr, "psnr_db": 10.0 * math.log10(peak * peak / mse),
            "rmse": math.sqrt(mse), "max_abs_error": mx}


RGB, RGBA = (0, 1, 2), (0, 1, 2, 3)


def flip_rows(flat, w, h):
    rows = [flat[4 * w * y:4 * w * (y + 1)] for y in range(h)]
    return [v for r in reversed(rows) for v in r]


def flip_cols(flat, w, h):
    out = []
    for y in range(h):
        row = flat[4 * w * y:4 * w * (y + 1)]
        for x in reversed(range(w)):
            out.extend(row[4 * x:4 * x + 4])
    return out


def quantize8(flat):
    return [min(255, max(0, int(v * 255.0 + 0.5))) / 255.0 for v in flat]


# ----------------------------------------------------------------------------- nyqvol

def nyqvol_render(a, out_dir, name, extra, runs):
    """Render `runs` times, return (best render_seconds, stats JSON, exr path)."""
    exr = os.path.join(out_dir, name + ".exr")
    js = os.path.join(out_dir, name + ".json")
    cmd = [a.nyqvol, "render", a.volume, "--tf", a.tf, "--view", a.view, "--up", a.up,
           "--size", a.size, "--out", exr, "--stats", js, "-q"] + extra
    best, stats = math.inf, None
    for _ in range(runs):
        for p in (exr, js):   # nyqvol refuses nothing here, but keep runs independent
            if os.path.exists(p):
                os.remove(p)
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise BenchError("nyqvol failed (%d): %s: %s" % (r.returncode, " ".join(cmd),
                                                             (r.stderr or r.stdout).strip()))
        with open(js) as f:
            stats = json.load(f)
        best = min(best, float(stats["stats"]["render_seconds"]))
    return best, stats, exr


# ----------------------------------------------------------------------------- transfer function

def load_tf(path):
    with open(path) as f:
        tf = json.load(f)
    if tf.get("kind") == "2d":
        raise BenchError("%s is a 2D transfer function; VTK's 1D mapping here needs a 1D one" % path)
    pts = sorted(tf["points"], key=lambda p: p["value"])
    if not pts:
        raise BenchError("%s has no points" % path)
    return pts


def tf_eval(pts, v):
    """nyqvol's 1D TF: piecewise linear in value, constant beyond the ends -> (r,g,b,tau)."""
    if v <= pts[0]["value"]:
        p = pts[0]
        return list(p["color"]) + [p["extinction"]]
    if v >= pts[-1]["value"]:
        p = pts[-1]
        return list(p["color"]) + [p["extinction"]]
    for p, q in zip(pts, pts[1:]):
        if p["value"] <= v <= q["value"]:
            span = q["value"] - p["value"]
            t = 0.0 if span == 0 else (v - p["value"]) / span
            a = list(p["color"]) + [p["extinction"]]
            b = list(q["color"]) + [q["extinction"]]
            return [x + t * (y - x) for x, y in zip(a, b)]
    raise AssertionError("unreachable")


# ----------------------------------------------------------------------------- VTK

def import_vtk_or_reexec():
    try:
        import vtkmodules  # noqa: F401
        return
    except ImportError:
        pass
    # Debian's python3-vtk9 is only visible to the system interpreter; a pyenv/venv python3
    # shadows it on PATH. Re-run under /usr/bin/python3 once, if that one has VTK.
    if (os.path.realpath(sys.executable) != os.path.realpath(DEBIAN_PYTHON)
            and os.path.exists(DEBIAN_PYTHON) and not os.environ.get("VTK_BENCH_REEXEC")):
        ok = subprocess.run([DEBIAN_PYTHON, "-c", "import vtkmodules"], capture_output=True)
        if ok.returncode == 0:
            print("vtk_bench: %s has no vtk; re-running under %s" % (sys.executable, DEBIAN_PYTHON),
                  file=sys.stderr)
            os.environ["VTK_BENCH_REEXEC"] = "1"
            os.execv(DEBIAN_PYTHON, [DEBIAN_PYTHON] + sys.argv)
    raise BenchError("VTK not importable by %s (install python3-vtk9: apt-get install -y "
                     "--no-install-recommends python3-vtk9 xvfb xauth libgl1-mesa-dri), "
                     "or pass --no-vtk" % sys.executable)


PROBE = r"""
import vtkmodules.vtkRenderingOpenGL2, vtkmodules.vtkRenderingCore as rc
w = rc.vtkRenderWindow(); w.SetOffScreenRendering(1); w.SetSize(8, 8)
r = rc.vtkRenderer(); w.AddRenderer(r); w.Render(); print("VTK_OK", w.GetClassName())
"""


def probe_vtk_render():
    """Open an offscreen window in a child process: VTK may abort() without a display."""
    p = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120)
    if p.returncode == 0 and "VTK_OK" in p.stdout:
        return p.stdout.split()[-1]
    text = (p.stderr + p.stdout).strip().splitlines()
    errs = [re.sub(r"\x1b\[[0-9;]*m", "", l).strip() for l in text if "ERR" in l or "rror" in l]
    msg = (errs or text or ["exit status %d" % p.returncode])[-1]
    msg = msg.split("ERR|", 1)[-1].strip()   # drop vtkLogger's timestamp/thread prefix
    hint = "" if os.environ.get("DISPLAY") else " (DISPLAY is unset: run under 'xvfb-run -a')"
    raise BenchError("VTK cannot open an offscreen render window (exit %d): %s%s"
                     % (p.returncode, msg, hint))


def vtk_render(a, cam, pts, w, h, step, runs, out_dir):
    import vtkmodules.vtkRenderingOpenGL2  # noqa: F401  (registers the OpenGL factories)
    import vtkmodules.vtkRenderingVolumeOpenGL2  # noqa: F401
    from vtkmodules.vtkCommonCore import vtkMultiThreader, vtkVersion
    from vtkmodules.vtkIOImage import vtkImageReader2, vtkPNGWriter
    from vtkmodules.vtkRenderingCore import (vtkColorTransferFunction, vtkRenderer, vtkRenderWindow,
                                             vtkVolume, vtkVolumeProperty, vtkWindowToImageFilter)
    from vtkmodules.vtkCommonDataModel import vtkPiecewiseFunction
    from vtkmodules.vtkRenderingVolume import vtkFixedPointVolumeRayCastMapper

    vtkMultiThreader.SetGlobalMaximumNumberOfThreads(1)
    vtkMultiThreader.SetGlobalDefaultNumberOfThreads(1)

    m = re.search(r"_(\d+)x(\d+)x(\d+)_uint8\.raw$", a.volume)
    if not m:
        raise BenchError("VTK side reads raw NAME_XxYxZ_uint8.raw volumes only: %s" % a.volume)
    nx, ny, nz = (int(g) for g in m.groups())
    reader = vtkImageReader2()
    reader.SetFileName(a.volume)
    reader.SetDataScalarTypeToUnsignedChar()
    reader.SetNumberOfScalarComponents(1)
    reader.SetFileDimensionality(3)
    reader.SetDataExtent(0, nx - 1, 0, ny - 1, 0, nz - 1)
    reader.SetDataSpacing(1.0, 1.0, 1.0)
    reader.SetDataOrigin(0.0, 0.0, 0.0)
    reader.SetDataByteOrderToLittleEndian()
    reader.FileLowerLeftOn()   # default Off flips j; the file is x fastest with j as stored
    reader.Update()
    img = reader.GetOutput()
    with open(a.volume, "rb") as f:
        raw = f.read()
    for (i, j, k) in ((0, 0, 0), (nx // 2, ny // 3, nz // 2), (nx - 1, ny - 1, nz - 1), (17, 60, 90)):
        if int(img.GetScalarComponentAsDouble(i, j, k, 0)) != raw[i + nx * (j + ny * k)]:
            raise BenchError("vtkImageReader2 voxel (%d,%d,%d) differs from the raw file" % (i, j, k))

    d = a.unit_distance
    ctf = vtkColorTransferFunction()
    otf = vtkPiecewiseFunction()
    if a.dense_opacity:
        vmin, vmax = img.GetScalarRange()
        for v in range(int(vmin), int(vmax) + 1):
            r, g, b, tau = tf_eval(pts, v)
            ctf.AddRGBPoint(v, r, g, b)
            otf.AddPoint(v, 1.0 - math.exp(-tau * d))
    else:
        for p in pts:   # as a user would: one VTK point per TF point
            ctf.AddRGBPoint(p["value"], *p["color"])
            otf.AddPoint(p["value"], 1.0 - math.exp(-p["extinction"] * d))
    ctf.ClampingOn()
    otf.ClampingOn()

    prop = vtkVolumeProperty()
    prop.SetColor(ctf)
    prop.SetScalarOpacity(otf)
    prop.SetScalarOpacityUnitDistance(d)
    prop.ShadeOff()
    prop.SetInterpolationTypeToLinear()

    mapper = vtkFixedPointVolumeRayCastMapper()
    mapper.SetInputConnection(reader.GetOutputPort())
    mapper.SetBlendModeToComposite()
    mapper.AutoAdjustSampleDistancesOff()
    mapper.LockSampleDistanceToInputSpacingOff()
    mapper.SetSampleDistance(step)
    mapper.SetInteractiveSampleDistance(step)
    mapper.SetImageSampleDistance(1.0)
    mapper.SetNumberOfThreads(1)

    vol = vtkVolume()
    vol.SetMapper(mapper)
    vol.SetProperty(prop)

    ren = vtkRenderer()
    ren.SetBackground(0.0, 0.0, 0.0)
    ren.SetBackgroundAlpha(0.0)
    ren.AddVolume(vol)
    win = vtkRenderWindow()
    win.SetOffScreenRendering(1)
    win.SetAlphaBitPlanes(1)
    win.SetMultiSamples(0)
    win.SetSize(w, h)
    win.AddRenderer(ren)

    c = ren.GetActiveCamera()
    c.SetPosition(*cam["eye"])
    c.SetFocalPoint(*cam["target"])
    c.SetViewUp(*cam["up"])
    c.OrthogonalizeViewUp()
    if cam.get("projection", "perspective") == "orthographic":
        c.ParallelProjectionOn()
        c.SetParallelScale(0.5 * float(cam["height"]))
    else:
        c.ParallelProjectionOff()
        c.UseHorizontalViewAngleOff()
        c.SetViewAngle(float(cam["fov_y_deg"]))
    ren.ResetCameraClippingRange()

    wall, mapper_t = [], []
    for _ in range(runs + 1):          # the first render builds tables and the min-max volume
        t0 = time.perf_counter()
        win.Render()
        wall.append(time.perf_counter() - t0)
        mapper_t.append(mapper.GetTimeToDraw())
    threads = mapper.GetNumberOfThreads()

    # 1) what a user gets: the framebuffer, 8 bits per channel, bottom row first
    grab = vtkWindowToImageFilter()
    grab.SetInput(win)
    grab.SetInputBufferTypeToRGBA()
    grab.ReadFrontBufferOff()
    grab.ShouldRerenderOff()
    grab.Update()
    out = grab.GetOutput()
    ow, oh, _ = out.GetDimensions()
    if (ow, oh) != (w, h):
        raise BenchError("VTK window is %dx%d, asked for %dx%d" % (ow, oh, w, h))
    arr = out.GetPointData().GetScalars()
    try:
        b8 = bytes(memoryview(arr))
    except TypeError:
        b8 = bytes(int(arr.GetValue(i)) for i in range(arr.GetNumberOfValues()))
    fb = flip_rows([v / 255.0 for v in b8], w, h)
    png = vtkPNGWriter()
    png.SetInputData(out)
    png.SetFileName(os.path.join(out_dir, "vtk_step%g_framebuffer_linear8.png" % step))
    png.Write()

    # 2) the mapper's own 15-bit premultiplied image, before the 8-bit framebuffer (diagnostic;
    #    read through the wrapped void* with ctypes, so it may break on other VTK builds)
    internal = None
    try:
        rci = mapper.GetRayCastImage()
        ptr = rci.GetImage()
        mw, mh = rci.GetImageMemorySize()
        uw, uh = rci.GetImageInUseSize()
        ox, oy = rci.GetImageOrigin()
        vw, vh = rci.GetImageViewportSize()
        addr = int(re.match(r"_([0-9a-fA-F]+)_p_", ptr).group(1), 16)
        if (vw, vh) == (w, h) and addr:
            buf = (ctypes.c_uint16 * (mw * mh * 4)).from_address(addr)
            bottom_up = [0.0] * (w * h * 4)
            for y in range(uh):
                for x in range(uw):
                    s = 4 * (y * mw + x)
                    t = 4 * ((y + oy) * w + (x + ox))
                    bottom_up[t:t + 4] = [buf[s + k] / 32767.0 for k in range(4)]
            internal = flip_rows(bottom_up, w, h)
    except Exception as e:  # noqa: BLE001
        print("vtk_bench: note: mapper-internal image unavailable (%s)" % e, file=sys.stderr)

    return {"version": vtkVersion.GetVTKVersion(), "window_class": win.GetClassName(),
            "threads": threads, "wall": wall, "mapper": mapper_t,
            "best_wall": min(wall[1:]), "best_mapper": min(mapper_t[1:]),
            "framebuffer": fb, "internal": internal}


# ----------------------------------------------------------------------------- main

def fmt(x, nd=2):
    return "inf" if x == math.inf else ("-inf" if x == -math.inf else "%.*f" % (nd, x))


def time_to_reach(rows, target):
    """Interpolate log(seconds) in SNR between the two nyqvol rows bracketing target."""
    pts = sorted((r["snr_rgb"]["snr_db"], r["seconds"], r["step"]) for r in rows)
    if not pts:
        return None, "no nyqvol rows"
    if target <= pts[0][0]:
        coarse = max(rows, key=lambda r: r["step"])
        return None, ("below the lowest nyqvol SNR measured (step %g: %s dB in %.4f s); "
                      "nyqvol needs at most that" % (pts[0][2], fmt(pts[0][0]), pts[0][1])
                      + ("" if coarse["step"] == pts[0][2] else " (note: not the coarsest step)"))
    if target > pts[-1][0]:
        return None, "above the best nyqvol SNR measured (%s dB at step %g)" % (fmt(pts[-1][0]),
                                                                           pts[-1][2])
    for (s0, t0, st0), (s1, t1, st1) in zip(pts, pts[1:]):
        if s0 <= target <= s1:
            f = 0.0 if s1 == s0 else (target - s0) / (s1 - s0)
            t = math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0)))
            return t, "%.4f s (log-time interpolated between steps %g and %g)" % (t, st0, st1)
    return None, "not bracketed"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--nyqvol", default=os.path.join(ROOT, "build", "apps", "nyqvol"))
    ap.add_argument("--volume", default=os.path.join(ROOT, "data", "tooth_103x94x161_uint8.raw"))
    ap.add_argument("--tf", default=os.path.join(ROOT, "data", "tf", "tooth.json"))
    ap.add_argument("--view", default="90,10", help="nyqvol --view azimuth,elevation")
    ap.add_argument("--up", default="+z", help="nyqvol --up")
    ap.add_argument("--size", default="256x256", help="WxH")
    ap.add_argument("--steps", default="2,1,0.5", help="nyqvol uniform steps (voxels)")
    ap.add_argument("--vtk-steps", default="1", help="VTK SetSampleDistance values (voxels)")
    ap.add_argument("--unit-distance", type=float, default=1.0,
                    help="VTK ScalarOpacityUnitDistance d; opacity = 1 - exp(-tau d)")
    ap.add_argument("--dense-opacity", action="store_true",
                    help="give VTK one TF point per integer value (exact 1-exp(-tau d)) "
                         "instead of one per TF point")
    ap.add_argument("--runs", type=int, default=5, help="timed renders each (best taken); "
                    "VTK does one extra warm-up render first")
    ap.add_argument("--truth-step", type=float, default=0.0625)
    ap.add_argument("--truth-check", action="store_true",
                    help="also render a truth at half the truth step and report its convergence")
    ap.add_argument("--truth-threads", type=int, default=1)
    ap.add_argument("--no-vtk", action="store_true", help="nyqvol rows only")
    ap.add_argument("--out-dir", default="/tmp/vtk_bench")
    a = ap.parse_args()

    try:
        w, h = (int(v) for v in a.size.lower().split("x"))
        steps = [float(s) for s in a.steps.split(",") if s]
        vtk_steps = [float(s) for s in a.vtk_steps.split(",") if s]
    except ValueError:
        raise BenchError("bad --size/--steps/--vtk-steps")
    if a.runs < 1:
        raise BenchError("--runs must be >= 1")
    for p in (a.nyqvol, a.volume, a.tf):
        if not os.path.exists(p):
            raise BenchError("not found: %s" % p)
    a.nyqvol, a.volume, a.tf = (os.path.abspath(p) for p in (a.nyqvol, a.volume, a.tf))
    pts = load_tf(a.tf)

    window = None
    if not a.no_vtk:        # fail fast, before the long nyqvol renders
        import_vtk_or_reexec()
        window = probe_vtk_render()
    os.makedirs(a.out_dir, exist_ok=True)

    # ground truth (and the camera nyqvol used)
    t0 = time.perf_counter()
    _, truth_stats, truth_exr = nyqvol_render(
        a, a.out_dir, "truth", ["--sampling", "uniform", "--step", "%g" % a.truth_step, "--precise",
                                "--no-skip", "--threads", str(a.truth_threads)], 1)
    print("truth: step %g --precise --no-skip, %.1f s" % (a.truth_step, time.perf_counter() - t0))
    cam = truth_stats["camera"]
    tw, th, truth = read_exr_rgba(truth_exr)
    if (tw, th) != (w, h):
        raise BenchError("truth is %dx%d, expected %dx%d" % (tw, th, w, h))
    result = {"camera": cam, "size": [w, h], "truth_step": a.truth_step, "rows": []}
    ceiling = compare(truth, quantize8(truth), RGB)["snr_db"]
    result["truth_8bit_quantized_snr_rgb_db"] = ceiling
    if a.truth_check:
        _, _, fine_exr = nyqvol_render(
            a, a.out_dir, "truth_half", ["--sampling", "uniform", "--step", "%g" % (a.truth_step / 2),
                                         "--precise", "--no-skip", "--threads",
                                         str(a.truth_threads)], 1)
        conv = compare(read_exr_rgba(fine_exr)[2], truth, RGBA)["snr_db"]
        result["truth_convergence_snr_rgba_db"] = conv
        print("truth convergence (step %g vs %g, RGBA): %s dB" % (a.truth_step, a.truth_step / 2,
                                                                   fmt(conv)))

    rows = []
    for s in steps:
        secs, st, exr = nyqvol_render(a, a.out_dir, "nyqvol_step%g" % s,
                                      ["--sampling", "uniform", "--step", "%g" % s, "--threads", "1"],
                                      a.runs)
        if st["stats"].get("threads") != 1:
            print("vtk_bench: warning: nyqvol used %s threads" % st["stats"].get("threads"),
                  file=sys.stderr)
        img = read_exr_rgba(exr)[2]
        rows.append({"renderer": "nyqvol", "step": s, "seconds": secs,
                     "snr_rgb": compare(truth, img, RGB), "snr_rgba": compare(truth, img, RGBA)})

    vtk_rows = []
    if not a.no_vtk:
        for s in vtk_steps:
            v = vtk_render(a, cam, pts, w, h, s, a.runs, a.out_dir)
            fb = v["framebuffer"]
            # orientation sanity: the flip we apply must be the best of the four
            alt = {"as-is": fb, "v-unflipped": flip_rows(fb, w, h), "h-flipped": flip_cols(fb, w, h)}
            best_alt = max(alt, key=lambda k: compare(truth, alt[k], RGB)["snr_db"])
            if best_alt != "as-is":
                print("vtk_bench: warning: VTK image matches the truth better %s" % best_alt,
                      file=sys.stderr)
            row = {"renderer": "vtk-fixedpoint (8-bit framebuffer)", "step": s,
                   "seconds": v["best_mapper"], "wall_seconds": v["best_wall"],
                   "all_mapper_seconds": v["mapper"], "threads": v["threads"],
                   "snr_rgb": compare(truth, fb, RGB), "snr_rgba": compare(truth, fb, RGBA),
                   "vtk": v["version"], "window": v["window_class"]}
            vtk_rows.append(row)
            if v["internal"] is not None:
                vtk_rows.append({"renderer": "vtk-fixedpoint (mapper 15-bit image)", "step": s,
                                 "seconds": v["best_mapper"], "wall_seconds": v["best_wall"],
                                 "threads": v["threads"],
                                 "snr_rgb": compare(truth, v["internal"], RGB),
                                 "snr_rgba": compare(truth, v["internal"], RGBA)})
    result["rows"] = rows + vtk_rows

    print()
    print("%-38s %6s %10s %10s %9s %9s" % ("renderer", "step", "seconds", "wall_s", "SNR_RGB",
                                          "SNR_RGBA"))
    for r in rows + vtk_rows:
        print("%-38s %6g %10.4f %10s %9s %9s" % (
            r["renderer"], r["step"], r["seconds"],
            "%.4f" % r["wall_seconds"] if "wall_seconds" in r else "-",
            fmt(r["snr_rgb"]["snr_db"]), fmt(r["snr_rgba"]["snr_db"])))
    print("(SNR in dB against nyqvol step %g --precise --no-skip; one thread; best of %d; "
          "8-bit quantized truth scores %s dB RGB)" % (a.truth_step, a.runs, fmt(ceiling)))
    if vtk_rows:
        print("VTK %s, window %s, mapper threads %s; VTK seconds = mapper TimeToDraw (ray casting "
              "+ texture display), wall_s = whole vtkRenderWindow::Render()"
              % (vtk_rows[0]["vtk"], vtk_rows[0]["window"], vtk_rows[0]["threads"]))
    for r in vtk_rows:
        _, text = time_to_reach(rows, r["snr_rgb"]["snr_db"])
        r["nyqvol_time_to_reach"] = text
        print("nyqvol time to reach %s SNR %s dB (VTK step %g, %.4f s): %s"
              % (r["renderer"], fmt(r["snr_rgb"]["snr_db"]), r["step"], r["seconds"], text))

    def clean(o):
        if isinstance(o, float) and math.isinf(o):
            return None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, list):
            return [clean(v) for v in o]
        return o
    with open(os.path.join(a.out_dir, "results.json"), "w") as f:
        json.dump(clean(result), f, indent=2)
    print("results: %s" % os.path.join(a.out_dir, "results.json"))


if __name__ == "__main__":
    try:
        main()
    except BenchError as e:
        print("vtk_bench: error: %s" % e, file=sys.stderr)
        sys.exit(2)
