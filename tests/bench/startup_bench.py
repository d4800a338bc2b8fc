"""Start-up and footprint benchmark: what the nyqvol program and the Python module cost before any
real work, and what building a volume from a numpy array costs beside reading the same bytes from
a raw file.

Prints one table: CPU time (user + system, all threads) and peak resident memory of
  `nyqvol --version`, a 64x64 render of the bundled tooth to PNG, and `python3 -c "import nyqvol"`
(each a fresh process, the median of a few runs, from os.wait4's rusage of that one child), then
time and resident growth of Volume(a) for a uint8 and a float32 array (512^3; 128^3 with
NYQVOL_BENCH=small), of Volume(a, copy=True), and of load() of the same bytes as a raw file mapped
(map="always") and read into memory (map="never": the float OpenVDB grid every Volume(a) built
before arrays were borrowed). Each volume is built in a fresh Python process after the module,
the array and one tiny volume (OpenVDB's and TBB's one-time start) are in place; the growth is
VmRSS after minus before, the peak growth VmHWM's. The targets are printed beside the figures; no
figure is asserted. It asserts that the borrowed array, the mapped file and the loaded file render
the same 64x64 image bit for bit.

Environment: NYQVOL_CLI_PATH (the nyqvol program), NYQVOL_DATA_DIR (the bundled data), PYTHONPATH
(the build tree's python folder), NYQVOL_BENCH_OUT_DIR (scratch files), NYQVOL_BENCH=small.
"""
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[2]
CLI = os.environ.get("NYQVOL_CLI_PATH", str(ROOT / "build" / "apps" / "nyqvol"))
DATA = pathlib.Path(os.environ.get("NYQVOL_DATA_DIR", ROOT / "data"))
SMALL = os.environ.get("NYQVOL_BENCH", "") == "small"
N = 128 if SMALL else 512
RUNS = 3 if SMALL else 5
MIB = 1 << 20

# The one process that builds a volume and reports its cost (argv: mode, dtype, n, raw path).
CHILD = r"""
import json, sys, time
import numpy as np
import nyqvol

def status(key):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    return 0

mode, dtype, n, path = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
a = np.fromfile(path, dtype=dtype).reshape(n, n, n) if mode in ("borrow", "copy") else None
start = time.perf_counter()
nyqvol.Volume(np.ones((2, 2, 2), np.uint8))  # OpenVDB's and TBB's one-time start, not the array's
start = time.perf_counter() - start
rss, hwm = status("VmRSS"), status("VmHWM")
wall, cpu = time.perf_counter(), time.process_time()
if mode == "borrow":
    v = nyqvol.Volume(a)
elif mode == "copy":
    v = nyqvol.Volume(a, copy=True)
else:
    v = nyqvol.load(path, map=mode)
wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
print(json.dumps(dict(start=start, seconds=wall, cpu=cpu, growth=status("VmRSS") - rss, peak=max(0, status("VmHWM") - hwm),
                      grid=v.memory_bytes)))
"""

# Renders the array borrowed, the file mapped and the file loaded; prints whether all are equal.
RENDER_CHECK = r"""
import sys
import numpy as np
import nyqvol
dtype, n, path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
volumes = [nyqvol.Volume(np.fromfile(path, dtype=dtype).reshape(n, n, n)), nyqvol.load(path, map="always"),
           nyqvol.load(path, map="never")]
lo, hi = volumes[0].value_range
tf = nyqvol.TransferFunction([(lo, (0.2, 0.4, 1.0), 0.0), (hi, (1.0, 0.9, 0.6), 0.05)], name="bench")
images = [nyqvol.render(v, tf, nyqvol.Camera.orbit(v, 40, 20), size=(64, 64))[0] for v in volumes]
print("equal" if all(np.array_equal(images[0], i) for i in images[1:]) and images[0].any() else "DIFFERENT")
"""


def measured(argv, env=None):
    """Runs argv to completion; returns (cpu seconds, peak resident bytes, wall seconds) of that child."""
    wall = time.perf_counter()
    p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, env=env)
    _, status, usage = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise SystemExit(f"startup_bench: {argv} exited with {p.returncode}")
    return usage.ru_utime + usage.ru_stime, usage.ru_maxrss * 1024, time.perf_counter() - wall


def startup_rows(scratch):
    png = scratch / "tooth_64.png"
    commands = [
        ("nyqvol --version", [CLI, "--version"]),
        ("nyqvol render tooth 64x64 -> PNG", [CLI, "render", str(DATA / "tooth_103x94x161_uint8.raw"), "--tf",
                                              "tooth", "--size", "64x64", "--quiet", "--out", str(png)]),
        ('python3 -c "import nyqvol"', [sys.executable, "-c", "import nyqvol"]),
    ]
    rows = []
    for name, argv in commands:
        runs = [measured(argv) for _ in range(RUNS)]
        cpu = statistics.median(r[0] for r in runs)
        rss = statistics.median(r[1] for r in runs)
        wall = statistics.median(r[2] for r in runs)
        rows.append((name, f"{cpu:.3f} s cpu", f"{rss / MIB:.0f} MiB peak", f"{wall:.3f} s wall", "-"))
    return rows


def write_raw(scratch, dtype):
    import numpy as np
    path = scratch / f"bench_{N}x{N}x{N}_{dtype}.raw"
    rng = np.random.default_rng(1)
    if dtype == "uint8":
        a = rng.integers(0, 256, size=(N, N, N), dtype=np.uint8)
    else:
        a = rng.random((N, N, N), dtype=np.float32)
    a.tofile(path)
    return path


def volume_rows(scratch):
    rows = []
    for dtype in ("uint8", "float32"):
        path = write_raw(scratch, dtype)
        for mode, label in (("borrow", "Volume(a)"), ("copy", "Volume(a, copy=True)"),
                            ("always", "load(raw, map='always')"), ("never", "load(raw, map='never')")):
            runs = []
            for _ in range(RUNS):
                out = subprocess.run([sys.executable, "-c", CHILD, mode, dtype, str(N), str(path)], check=True,
                                     capture_output=True, text=True).stdout
                runs.append(json.loads(out.strip().splitlines()[-1]))
            seconds = statistics.median(r["seconds"] for r in runs)
            cpu = statistics.median(r["cpu"] for r in runs)
            growth = statistics.median(r["growth"] for r in runs)
            peak = statistics.median(r["peak"] for r in runs)
            target = "-"
            if mode == "borrow" and dtype == "uint8":
                target = "<= 0.05 s, <= 32 MiB (512^3)"
                start = statistics.median(r["start"] for r in runs)
                rows.append(("first Volume() of a process (2^3: OpenVDB, TBB start)", "", "", f"{start:.4f} s wall",
                             "-"))
            rows.append((f"{label} {N}^3 {dtype}", f"{cpu:.4f} s cpu",
                         f"+{growth / MIB:.1f} MiB (peak +{peak / MIB:.1f})", f"{seconds:.4f} s wall", target))
        check = subprocess.run([sys.executable, "-c", RENDER_CHECK, dtype, str(N), str(path)], check=True,
                               capture_output=True, text=True).stdout.strip()
        rows.append((f"  64x64 render, {dtype}: borrowed vs mapped vs loaded", check, "", "", "bit for bit"))
        if check != "equal":
            print_table(rows)
            raise SystemExit(f"startup_bench: the {dtype} renders differ")
        path.unlink()
    return rows


def print_table(rows):
    header = ("what", "cpu", "memory", "wall", "target")
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]
    for r in [header] + rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip())


def main():
    out = pathlib.Path(os.environ.get("NYQVOL_BENCH_OUT_DIR", tempfile.gettempdir())) / "startup_bench"
    out.mkdir(parents=True, exist_ok=True)
    print(f"startup_bench ({'small: ' if SMALL else ''}{N}^3 volumes, median of {RUNS} runs, "
          f"{os.cpu_count()} cpus)")
    rows = startup_rows(out) + volume_rows(out)
    print_table(rows)


if __name__ == "__main__":
    main()
