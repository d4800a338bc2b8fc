"""Rendering from Python: closed forms, the CLI's images bit for bit, no copies, the GIL, Ctrl-C and
reference counts."""
import gc
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest

import nyqvol


def slab_scene(n=9, tau=0.3, color=(0.9, 0.5, 0.2)):
    volume = nyqvol.Volume(np.ones((n, n, n), np.float32))
    tf = nyqvol.TransferFunction([(0.0, color, tau), (2.0, color, tau)], name="constant")
    c = (n - 1) / 2
    camera = nyqvol.Camera.orthographic((c, c, -10.0), (c, c, c), (0, 1, 0), height=2.0)
    return volume, tf, camera


@pytest.mark.parametrize("sampling, precise", [("uniform", True), ("uniform", False), ("adaptive", False)])
def test_a_constant_slab_matches_the_closed_form(sampling, precise):
    n, tau, color = 9, 0.3, (0.9, 0.5, 0.2)
    volume, tf, camera = slab_scene(n, tau, color)
    image, stats = nyqvol.render(volume, tf, camera, size=(4, 4), sampling=sampling, step=0.37, precise=precise,
                                 early_exit=0.0)
    alpha = 1.0 - math.exp(-tau * (n - 1))  # the ray crosses n - 1 voxels of constant tau
    tolerance = 1e-12 if precise else 2e-6
    np.testing.assert_allclose(image[..., 3], alpha, atol=tolerance)
    for ch in range(3):
        np.testing.assert_allclose(image[..., ch], color[ch] * alpha, atol=tolerance)
    assert stats["rays_hit"] == 16
    assert stats["mode"] == sampling


def test_the_image_is_not_a_copy_and_stats_have_the_cli_keys():
    volume, tf, camera = slab_scene()
    image, stats = nyqvol.render(volume, tf, camera, size=(6, 5), sampling="uniform")
    assert image.shape == (5, 6, 4) and image.dtype == np.float32
    assert image.flags.owndata is False
    assert type(image.base).__name__ == "PyCapsule"
    assert image.flags.c_contiguous
    for key in ("mode", "samples", "samples_nonzero", "render_seconds", "threads", "integrator", "width", "height"):
        assert key in stats


def test_python_and_the_cli_render_the_same_image_bit_for_bit(data, cli, tmp_path):
    tooth = data / "tooth_103x94x161_uint8.raw"
    out, stats_file = tmp_path / "cli.exr", tmp_path / "cli.json"
    subprocess.run([cli, "render", str(tooth), "--tf", "tooth", "--size", "40x32", "--view", "60,15", "--up", "+z",
                    "--sampling", "adaptive", "--oversample", "1.5", "--window", "2", "--quiet",
                    "--out", str(out), "--stats", str(stats_file)], check=True)
    volume = nyqvol.load(tooth)
    camera = nyqvol.Camera.orbit(volume, 60, 15, up="+z", size=(40, 32))
    image, stats = nyqvol.render(volume, nyqvol.TransferFunction.load("tooth"), camera, size=(40, 32),
                                 sampling="adaptive", oversample=1.5, window=2)
    cli_image = nyqvol.read_image(out)
    assert np.array_equal(image, cli_image)
    cli_stats = json.loads(stats_file.read_text())["stats"]
    assert stats["samples"] == cli_stats["samples"]
    # The CLI adds its own figures (the mapped file's resident bytes, the sort-last exchange).
    cli_only = {"mapped_resident_bytes", "ranks", "composite", "composite_seconds", "composite_bytes_per_rank"}
    assert cli_only <= cli_stats.keys()
    assert stats.keys() == cli_stats.keys() - cli_only
    assert all(stats[k] == cli_stats[k] for k in stats if not k.endswith("seconds") and k != "samples_per_second")


def test_adaptive_refinements_are_chosen_by_name_as_on_the_command_line(data, cli, tmp_path):
    tooth = data / "tooth_103x94x161_uint8.raw"
    volume = nyqvol.load(tooth)
    tf = nyqvol.TransferFunction.load("tooth")
    camera = nyqvol.Camera.orbit(volume, 60, 15, up="+z", size=(32, 32))
    renderer = nyqvol.Renderer(volume, tf)
    images = {}
    for refine in ("none", "balance,transmittance"):
        out, stats_file = tmp_path / "cli.exr", tmp_path / "cli.json"
        subprocess.run([cli, "render", str(tooth), "--tf", "tooth", "--size", "32x32", "--view", "60,15", "--up",
                        "+z", "--sampling", "adaptive", "--adaptive-refine", refine, "--no-estimate", "--quiet",
                        "--out", str(out), "--stats", str(stats_file)], check=True)
        image, stats = renderer.render(camera, size=(32, 32), sampling="adaptive", adaptive_refine=refine,
                                       estimate_error=False)
        assert np.array_equal(image, nyqvol.read_image(out))
        cli_stats = json.loads(stats_file.read_text())["stats"]
        assert stats["adaptive_refinements"] == cli_stats["adaptive_refinements"]
        images[refine] = (image, stats)
    assert images["none"][1]["adaptive_refinements"] == "none"
    assert images["none"][1]["samples"] != images["balance,transmittance"][1]["samples"]
    with pytest.raises(ValueError, match="sideways"):
        renderer.render(camera, size=(8, 8), sampling="adaptive", adaptive_refine="sideways")


def test_the_same_image_on_one_thread_and_on_all():
    volume, tf, camera = slab_scene()
    renderer = nyqvol.Renderer(volume, tf)
    one, _ = renderer.render(camera, size=(16, 16), threads=1, jitter=True)
    all_, _ = renderer.render(camera, size=(16, 16), threads=0, jitter=True)
    assert np.array_equal(one, all_)


def test_bad_parameters_raise_value_error_naming_them(blob):
    volume = nyqvol.Volume(blob)
    tf = nyqvol.TransferFunction([(0.2, (1, 1, 1), 0.0), (0.8, (1, 1, 1), 1.0)])
    camera = nyqvol.Camera.orbit(volume)
    with pytest.raises(ValueError, match="sampling 'fastest'"):
        nyqvol.render(volume, tf, camera, size=(8, 8), sampling="fastest")
    with pytest.raises(ValueError, match="size"):
        nyqvol.render(volume, tf, camera, size=(0, 8))
    with pytest.raises(ValueError, match="at most 65536"):  # the CLI's --size limit, before any allocation
        nyqvol.render(volume, tf, camera, size=(70000, 1))
    with pytest.raises(ValueError, match="max"):
        nyqvol.render(volume, tf, camera, size=(8, 8), sampling="uniform", step=1e-9)
    with pytest.raises(ValueError, match="up '\\+w'"):
        nyqvol.Camera.orbit(volume, up="+w")
    with pytest.raises(ValueError, match="tf: expected"):
        nyqvol.Renderer(volume, "tooth")
    with pytest.raises(ValueError, match="light"):
        nyqvol.render(volume, tf, camera, size=(8, 8), shading=True, light=(0, 0, 0))
    with pytest.raises(TypeError):
        nyqvol.render(volume, tf, camera, (8, 8))  # options are keywords only


def test_ray_packets_give_the_scalar_image_bit_for_bit(data):
    volume = nyqvol.load(data / "tooth_103x94x161_uint8.raw")
    renderer = nyqvol.Renderer(volume, nyqvol.TransferFunction.load("tooth"))
    camera = nyqvol.Camera.orbit(volume, size=(48, 48))
    scalar, stats = renderer.render(camera, size=(48, 48), sampling="uniform", simd="off")
    assert stats["simd"] == "off"
    for kernel in nyqvol.simd_kernels():
        image, stats = renderer.render(camera, size=(48, 48), sampling="uniform", simd=kernel)
        assert stats["simd"] == kernel
        assert np.array_equal(image, scalar)
    with pytest.raises(ValueError, match="simd 'avx9'"):
        renderer.render(camera, size=(8, 8), sampling="uniform", simd="avx9")


def test_the_gil_is_released_while_rendering(data):
    volume = nyqvol.load(data / "tooth_103x94x161_uint8.raw")
    renderer = nyqvol.Renderer(volume, nyqvol.TransferFunction.load("tooth"))
    camera = nyqvol.Camera.orbit(volume, size=(96, 96))
    renderer.render(camera, size=(8, 8))  # derive the grids first: only the render is timed below
    result = {}

    def work():
        result["stats"] = renderer.render(camera, size=(128, 128), sampling="uniform", step=0.02, threads=1)[1]

    worker = threading.Thread(target=work)
    count = 0
    worker.start()
    while worker.is_alive():
        count += 1  # runs only while the render does not hold the GIL
    worker.join()
    assert result["stats"]["render_seconds"] > 0.05
    # A render holding the GIL would leave this thread a few switch intervals (5 ms each) at most.
    assert count > 10000, f"{count} increments in {result['stats']['render_seconds']:.2f} s"


CHILD = textwrap.dedent("""
    import sys, nyqvol
    volume = nyqvol.load(sys.argv[1])
    renderer = nyqvol.Renderer(volume, nyqvol.TransferFunction.load("tooth"))
    camera = nyqvol.Camera.orbit(volume, size=(1024, 1024))
    print("rendering", flush=True)
    try:
        renderer.render(camera, size=(1024, 1024), sampling="uniform", step=0.001, threads=1, max_samples=0)
        print("finished", flush=True)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
""")


def cpu_seconds(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_ctrl_c_stops_a_long_render_with_keyboard_interrupt(data):
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(data / "tooth_103x94x161_uint8.raw")],
                             stdout=subprocess.PIPE, text=True, env=os.environ)
    assert child.stdout.readline().strip() == "rendering"
    # Synchronise on the child's state: it is inside the render once it has spent CPU time there
    # (the render takes minutes; loading and setup take well under a second).
    start = cpu_seconds(child.pid)
    for _ in range(3000):
        if cpu_seconds(child.pid) - start >= 0.5:
            break
        threading.Event().wait(0.01)
    child.send_signal(signal.SIGINT)
    try:
        out, _ = child.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        child.kill()
        pytest.fail("the render did not stop within 20 s of SIGINT")
    assert out.strip() == "interrupted"
    assert child.returncode == 0


def test_a_thousand_renders_leak_no_references():
    volume, tf, camera = slab_scene(n=5)
    renderer = nyqvol.Renderer(volume, tf)
    renderer.render(camera, size=(4, 4))
    refs = [sys.getrefcount(o) for o in (volume, tf, camera, renderer)]
    gc.collect()
    objects = len(gc.get_objects())
    for _ in range(1000):
        image, stats = renderer.render(camera, size=(4, 4), sampling="uniform")
        del image, stats
    for _ in range(100):
        nyqvol.render(volume, tf, camera, size=(4, 4))
    gc.collect()
    assert [sys.getrefcount(o) for o in (volume, tf, camera, renderer)] == refs
    assert len(gc.get_objects()) - objects < 50


def test_progress_reports_tiles_from_the_calling_thread_and_ends_at_the_total():
    volume, tf, camera = slab_scene()
    calls = []
    caller = threading.get_ident()

    def progress(done, total):
        calls.append((done, total, threading.get_ident()))

    nyqvol.render(volume, tf, camera, size=(40, 20), sampling="uniform", step=0.01, progress=progress)
    assert calls, "no progress reported"
    total = 3 * 2  # 16x16 tiles over 40x20 pixels
    assert all(t == total and tid == caller for _, t, tid in calls)
    done = [d for d, _, _ in calls]
    assert done == sorted(done) and len(set(done)) == len(done)  # increasing, each reported once
    assert done[-1] == total


def test_a_raising_progress_callback_stops_the_render_and_its_exception_propagates(data):
    volume = nyqvol.load(data / "tooth_103x94x161_uint8.raw")
    renderer = nyqvol.Renderer(volume, nyqvol.TransferFunction.load("tooth"))

    def stop(done, total):
        raise RuntimeError(f"stop at {done} of {total}")

    with pytest.raises(RuntimeError, match="stop at"):
        renderer.render(nyqvol.Camera.orbit(volume, size=(64, 64)), size=(64, 64), sampling="uniform", step=0.01,
                        threads=1, progress=stop)
    image, _ = renderer.render(nyqvol.Camera.orbit(volume, size=(8, 8)), size=(8, 8))  # the renderer still works
    assert image.shape == (8, 8, 4)


def test_compare_reports_each_render_as_it_starts(data):
    volume = nyqvol.load(data / "nucleon_41x41x41_uint8.raw")
    seen = []
    runs = nyqvol.compare(volume, nyqvol.TransferFunction.load("nucleon"), nyqvol.Camera.orbit(volume, size=(8, 8)),
                          size=(8, 8), steps=[1], oversample=[1], windows=[4], preintegrated_steps=[],
                          kraus=False, progress=lambda i, n, what: seen.append((i, n, what)))
    assert runs
    assert all(n >= len(runs) and isinstance(what, str) for _, n, what in seen)
    assert [i for i, _, _ in seen] == sorted(i for i, _, _ in seen)


def test_a_memory_mapped_volume_renders_the_loaded_volume_s_image_bit_for_bit(data):
    path = data / "tooth_103x94x161_uint8.raw"
    loaded = nyqvol.load(path, map="never")
    mapped = nyqvol.load(path, map="always")
    assert not loaded.mapped and mapped.mapped
    assert nyqvol.load(path, memory_budget=1e6).mapped  # auto: past the budget
    tf = nyqvol.TransferFunction.load("tooth")
    camera = nyqvol.Camera.orbit(loaded, size=(40, 40))
    a, sa = nyqvol.Renderer(loaded, tf).render(camera, size=(40, 40))
    b, sb = nyqvol.Renderer(mapped, tf).render(camera, size=(40, 40))
    assert np.array_equal(a, b)
    assert sb["mapped"] and not sa["mapped"]
    assert np.array_equal(mapped.to_numpy(), loaded.to_numpy())
    with pytest.raises(ValueError, match="map must be"):
        nyqvol.load(path, map="sometimes")


def test_a_render_takes_the_size_its_orbit_camera_was_framed_for(blob):
    volume = nyqvol.Volume(blob)
    tf = nyqvol.TransferFunction([(0.2, (1, 1, 1), 0.0), (0.8, (1, 1, 1), 1.0)])
    image, stats = nyqvol.render(volume, tf, nyqvol.Camera.orbit(volume, size=(24, 16)))
    assert image.shape == (16, 24, 4)
    assert (stats["width"], stats["height"]) == (24, 16)
    # An explicit size wins; a camera made otherwise renders at the CLI's default.
    image, _ = nyqvol.render(volume, tf, nyqvol.Camera.orbit(volume, size=(24, 16)), size=(12, 8))
    assert image.shape == (8, 12, 4)
    eye = nyqvol.Camera.look_at((0, 0, 60), (12, 12, 12))
    image, _ = nyqvol.render(volume, tf, eye, sampling="uniform", step=2.0)
    assert image.shape == (512, 512, 4)
