"""render(..., target_snr=DB): the plan chosen for a target SNR, as the CLI's --target-snr chooses it."""
import json
import math
import subprocess

import numpy as np
import pytest

import nyqvol


def test_a_target_snr_renders_the_cli_plan_and_reports_it(data, cli, tmp_path):
    nucleon = data / "nucleon_41x41x41_uint8.raw"
    out, stats_file = tmp_path / "cli.exr", tmp_path / "cli.json"
    subprocess.run([cli, "render", str(nucleon), "--tf", "nucleon", "--size", "40x40", "--view", "30,20",
                    "--target-snr", "32", "--quiet", "--out", str(out), "--stats", str(stats_file)], check=True)
    volume = nyqvol.load(nucleon)
    camera = nyqvol.Camera.orbit(volume, 30, 20, size=(40, 40))
    image, stats = nyqvol.render(volume, nyqvol.TransferFunction.load("nucleon"), camera, size=(40, 40),
                                 target_snr=32)
    cli_stats = json.loads(stats_file.read_text())["stats"]
    assert np.array_equal(image, nyqvol.read_image(out))
    assert stats["target"]["plan"] == cli_stats["target"]["plan"]
    assert stats["target"]["target_db"] == 32
    assert stats["target"]["passes"] >= 1
    assert stats["estimated_snr_db"] == stats["target"]["estimated_snr_db"]
    assert [c["plan"].split()[0] for c in stats["target"]["candidates"]] == ["uniform", "global", "adaptive"]


@pytest.mark.parametrize("bad", [-5.0, 0.0, 81.0, math.nan, math.inf])
def test_a_bad_target_snr_raises_value_error(blob, bad):
    volume = nyqvol.Volume(blob)
    tf = nyqvol.TransferFunction([(0.2, (0.2, 0.4, 1.0), 0.0), (0.8, (1.0, 0.9, 0.6), 0.5)])
    with pytest.raises(ValueError, match="must be a number above 0 and at most 80"):
        nyqvol.render(volume, tf, nyqvol.Camera.orbit(volume), size=(8, 8), target_snr=bad)
