"""The paper's estimators from Python: info() is `nyqvol info --json`, compare() the sweep, snr()."""
import json
import math
import subprocess

import numpy as np
import pytest

import nyqvol


def without_timings(d):
    d = json.loads(json.dumps(d))
    d["nyquist"]["composite"].pop("table_seconds")
    return d


def test_info_is_the_cli_info_json(data, cli):
    tooth = data / "tooth_103x94x161_uint8.raw"
    out = subprocess.run([cli, "info", str(tooth), "--tf", "tooth", "--json"], check=True, capture_output=True,
                         text=True).stdout
    from_cli = json.loads(out)
    tf = nyqvol.TransferFunction.load("tooth")
    from_python = nyqvol.info(nyqvol.load(tooth), tf)
    assert list(from_python.keys()) == list(from_cli.keys())
    assert without_timings(from_python) == without_timings(from_cli)
    n = from_python["nyquist"]
    assert n["tf_bandwidth"] == tf.bandwidth()
    assert n["v_h"] == pytest.approx(n["tf_bandwidth"] * n["max_gradient"], rel=1e-12)  # eq. 13


def test_info_without_a_transfer_function_describes_the_volume(blob):
    i = nyqvol.info(nyqvol.Volume(blob, spacing=(1, 2, 3), name="blob"))
    assert i["name"] == "blob"
    assert i["dims"] == [32, 32, 32]
    assert i["spacing"] == [1.0, 2.0, 3.0]
    assert "nyquist" not in i


def test_transfer_functions_from_points_presets_and_json():
    tf = nyqvol.TransferFunction([(0.0, (0, 0, 0), 0.0), (1.0, (1.0, 0.5, 0.25), 2.0)], name="ramp")
    assert tf.domain == (0.0, 1.0)
    (r, g, b), tau = tf(0.5)
    assert (r, g, b, tau) == pytest.approx((0.5, 0.25, 0.125, 1.0))
    assert tf.points[1] == (1.0, (1.0, 0.5, 0.25), 2.0)
    again = nyqvol.TransferFunction.from_json(tf.to_json())
    assert again.points == tf.points and again.bandwidth() == tf.bandwidth()
    assert "tooth" in nyqvol.TransferFunction.presets()
    shaded = nyqvol.TransferFunction(tf.points, shading={"diffuse": 0.5})
    assert shaded.shading["diffuse"] == 0.5 and tf.shading is None
    with pytest.raises(ValueError, match="shading"):
        nyqvol.TransferFunction(tf.points, shading={"diffuse": -1.0})
    with pytest.raises(ValueError):
        nyqvol.TransferFunction([(0.5, (2.0, 0, 0), 1.0)])  # colours are in [0, 1]
    with pytest.raises(nyqvol.InputError, match="broken"):
        nyqvol.TransferFunction.from_json("{not json", "broken")


def test_a_narrower_transfer_function_has_a_higher_bandwidth():
    wide = nyqvol.TransferFunction([(0.0, (1, 1, 1), 0.0), (0.5, (1, 1, 1), 1.0), (1.0, (1, 1, 1), 0.0)])
    narrow = nyqvol.TransferFunction([(0.4, (1, 1, 1), 0.0), (0.5, (1, 1, 1), 1.0), (0.6, (1, 1, 1), 0.0)])
    assert narrow.bandwidth() > 2 * wide.bandwidth()


def test_a_two_dimensional_transfer_function_renders():
    spec = {"kind": "2d", "value_domain": [0, 1], "gradient_domain": [0, 0.2],
            "primitives": [{"type": "gaussian", "center": [0.5, 0.05], "sigma": [0.1, 0.05],
                            "color": [1.0, 0.6, 0.2], "extinction": 0.8}]}
    tf2 = nyqvol.TransferFunction2D(spec, "blob 2d")
    v_value, v_gradient = tf2.bandwidth()
    assert v_value > 0 and v_gradient > 0
    z, y, x = np.mgrid[0:24, 0:24, 0:24]
    volume = nyqvol.Volume(np.exp(-((x - 12) ** 2 + (y - 12) ** 2 + (z - 12) ** 2) / 50.0))
    image, stats = nyqvol.render(volume, tf2, nyqvol.Camera.orbit(volume, size=(12, 12)), size=(12, 12),
                                 sampling="adaptive")
    assert image[..., 3].max() > 0.05
    assert stats["mode"] == "adaptive"
    # The default sampling is the CLI's: uniform steps of half a voxel.
    _, default = nyqvol.render(volume, tf2, nyqvol.Camera.orbit(volume, size=(12, 12)), size=(12, 12))
    assert default["mode"] == "uniform"


def test_compare_returns_the_sweep_and_writes_the_report(data, tmp_path):
    volume = nyqvol.load(data / "nucleon_41x41x41_uint8.raw")
    tf = nyqvol.TransferFunction.load("nucleon")
    runs = nyqvol.compare(volume, tf, nyqvol.Camera.orbit(volume, size=(16, 16)), size=(16, 16), steps=[2, 1],
                          oversample=[1, 2], windows=[4], preintegrated_steps=[1], kraus=False,
                          report=tmp_path / "report")
    labels = [r["label"] for r in runs]
    assert "uniform-1" in labels and "adaptive-q2-W4" in labels and "paper-q1-W4" in labels
    for r in runs:
        assert r["samples"] > 0 and math.isfinite(r["snr_db"])
        assert r["stats"]["samples"] == r["samples"]
    written = json.loads((tmp_path / "report" / "results.json").read_text())
    assert [r["label"] for r in written["runs"]] == labels
    with pytest.raises(nyqvol.InputError):  # the folder now holds a report: not replaced without overwrite
        nyqvol.compare(volume, tf, nyqvol.Camera.orbit(volume), size=(8, 8), steps=[1], oversample=[1],
                       windows=[4], preintegrated_steps=[], report=tmp_path / "report")


def test_snr_is_the_papers():
    rng = np.random.default_rng(3)
    truth = rng.uniform(0, 1, (8, 9, 4)).astype(np.float32)
    assert nyqvol.snr(truth, truth) == math.inf
    noisy = truth + 0.01 * rng.standard_normal(truth.shape).astype(np.float32)
    s = nyqvol.snr(truth, noisy)
    # docs/conventions.md: 10 log10(||x|| / ||x - y||) over every channel of every pixel.
    x, y = truth.astype(np.float64), noisy.astype(np.float64)
    assert s == pytest.approx(10 * math.log10(np.linalg.norm(x) / np.linalg.norm(x - y)), rel=1e-12)
    assert nyqvol.snr(truth, noisy[..., :3]) != s  # three channels: alpha taken as 1
    with pytest.raises(ValueError, match="test of shape"):
        nyqvol.snr(truth, truth[0])
    with pytest.raises(ValueError):
        nyqvol.snr(truth, truth[:4])  # sizes differ
