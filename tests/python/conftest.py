"""Shared fixtures of the Python tests. ctest sets PYTHONPATH to the build tree's python folder and
NYQVOL_CLI_PATH, NYQVOL_DATA_DIR and NYQVOL_TEST_TMP_DIR; run by hand, the defaults below apply."""
import os
import pathlib

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
DATA = pathlib.Path(os.environ.get("NYQVOL_DATA_DIR", ROOT / "data"))
CLI = os.environ.get("NYQVOL_CLI_PATH", str(ROOT / "build" / "apps" / "nyqvol"))


@pytest.fixture
def data():
    return DATA


@pytest.fixture
def cli():
    return CLI


@pytest.fixture
def blob():
    """A Gaussian blob on 32^3 voxels, float32 in [0, 1], indexed [z, y, x]."""
    z, y, x = np.mgrid[0:32, 0:32, 0:32].astype(np.float64)
    r2 = (x - 15.5) ** 2 + (y - 14.0) ** 2 + (z - 17.0) ** 2
    return np.exp(-r2 / (2 * 6.0**2)).astype(np.float32)
