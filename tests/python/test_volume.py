"""numpy -> Volume -> numpy, the axis order, and clear errors for arrays and files that do not fit."""
import os
import pathlib

import numpy as np
import pytest

import nyqvol


@pytest.mark.parametrize("dtype", ["uint8", "int8", "uint16", "int16", "uint32", "int32", "float32", "float64"])
def test_every_accepted_dtype_round_trips_as_float32(dtype):
    rng = np.random.default_rng(7)
    info = np.iinfo(dtype) if np.dtype(dtype).kind in "ui" else None
    lo, hi = (info.min, info.max) if info else (-1e3, 1e3)
    a = rng.uniform(lo, hi, size=(5, 6, 7)).astype(dtype)
    v = nyqvol.Volume(a)
    back = v.to_numpy()
    assert back.dtype == np.float32
    assert back.shape == a.shape
    np.testing.assert_array_equal(back, a.astype(np.float32))


def test_the_array_is_indexed_z_y_x_and_spacing_is_x_y_z():
    a = np.zeros((4, 3, 2), np.float32)  # z = 4, y = 3, x = 2
    a[3, 1, 0] = 5.0  # voxel (i, j, k) = (0, 1, 3)
    v = nyqvol.Volume(a, spacing=(0.5, 2.0, 3.0), origin=(1.0, 2.0, 3.0), name="axes")
    assert v.dims == (2, 3, 4)
    assert v.shape == (4, 3, 2)
    assert v.spacing == (0.5, 2.0, 3.0)
    assert v.origin == (1.0, 2.0, 3.0)
    assert v.value_range == (0.0, 5.0)
    assert v.name == "axes"
    # The world box of the voxel centres: x spans 1 voxel of 0.5, y 2 of 2.0, z 3 of 3.0.
    assert v.world_box == ((1.0, 2.0, 3.0), (1.5, 6.0, 12.0))
    assert v.to_numpy()[3, 1, 0] == 5.0


def test_a_copied_volume_owns_its_values_and_to_numpy_gives_the_caller_its_own_array():
    a = np.ones((3, 3, 3), np.float32)
    v = nyqvol.Volume(a, copy=True)
    a[:] = 7.0  # the volume copied the array: it does not change
    assert v.value_range == (1.0, 1.0)
    out = v.to_numpy()
    assert out.flags.owndata is False and type(out.base).__name__ == "PyCapsule"  # no second copy
    out[0, 0, 0] = 3.0  # the array is the caller's: the volume does not change either
    assert v.value_range == (1.0, 1.0)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: np.zeros((8, 8, 8), np.float32)[:, :, ::2], "not C-contiguous"),
        (lambda: np.zeros((8, 8), np.float32), "3 dimensions"),
        (lambda: np.zeros((0, 4, 4), np.float32), "empty"),
        (lambda: np.full((2, 2, 2), np.nan, np.float32), "not finite"),
        (lambda: np.array([[[1.0, np.inf]]]), "not finite"),
        (lambda: np.array([[[1e300]]]), "beyond float32's range"),
        (lambda: np.zeros((2, 2, 2), bool), "must be uint8"),
        (lambda: np.zeros((2, 2, 2), np.complex64), "must be uint8"),
        (lambda: np.zeros((2, 2, 2), ">f4"), "byte order"),
        (lambda: [[[1.0]]], "expected a numpy array"),
    ],
)
def test_bad_arrays_raise_value_error_saying_why(make, message):
    with pytest.raises(ValueError, match=message):
        nyqvol.Volume(make())


def test_the_nan_is_located_z_y_x():
    a = np.zeros((3, 4, 5), np.float32)
    a[2, 1, 3] = np.nan
    with pytest.raises(ValueError, match=r"at \[2, 1, 3\]"):
        nyqvol.Volume(a)


def test_load_reads_the_bundled_tooth(data):
    v = nyqvol.load(data / "tooth_103x94x161_uint8.raw")
    assert v.dims == (103, 94, 161)
    assert v.value_range == (0.0, 255.0)
    assert v.source_path.endswith("tooth_103x94x161_uint8.raw")


def test_load_of_a_raw_file_with_explicit_dims_and_dtype(tmp_path):
    a = np.arange(2 * 3 * 4, dtype=np.uint16).reshape(4, 3, 2)
    path = tmp_path / "plain.bin"
    a.tofile(path)
    v = nyqvol.load(path, dims=(2, 3, 4), dtype="uint16")
    np.testing.assert_array_equal(v.to_numpy(), a.astype(np.float32))


def test_missing_and_truncated_files_raise_input_error_naming_the_file(tmp_path, data):
    missing = tmp_path / "no_such_8x8x8_uint8.raw"
    with pytest.raises(nyqvol.InputError, match="no_such_8x8x8_uint8.raw"):
        nyqvol.load(missing)
    short = tmp_path / "short_8x8x8_uint8.raw"
    short.write_bytes(b"\0" * 100)
    with pytest.raises(nyqvol.InputError, match="short_8x8x8_uint8.raw"):
        nyqvol.load(short)
    with pytest.raises(ValueError, match="float16"):
        nyqvol.load(data / "tooth_103x94x161_uint8.raw", dtype="float16")
    assert issubclass(nyqvol.InputError, RuntimeError)


def test_a_damaged_vdb_chunk_is_refused_by_the_checked_reader(tmp_path):
    # OpenVDB 10 itself would read 6144 bytes into a 2048-byte buffer: the module loads
    # libnyqvol's checked chunk readers (src/data/openvdb_chunks.cpp) ahead of libopenvdb's.
    root = pathlib.Path(__file__).resolve().parents[2]
    damaged = tmp_path / "damaged.vdb"
    damaged.write_bytes((root / "tests/fuzz_regressions/fuzz_vdb/crash-blosc-stored-chunk-overflow").read_bytes())
    with pytest.raises(nyqvol.InputError, match="damaged.vdb.*damaged blosc chunk: stored uncompressed with 6144 bytes"):
        nyqvol.load(damaged)


def test_load_takes_the_channel_and_skip_bad_dicom_options_and_refuses_them_elsewhere(data):
    tooth = data / "tooth_103x94x161_uint8.raw"
    with pytest.raises(ValueError, match="a channel applies to TIFF files"):
        nyqvol.load(tooth, channel=1)
    with pytest.raises(ValueError, match="applies to DICOM inputs only"):
        nyqvol.load(tooth, skip_bad_dicom=True)
    assert nyqvol.load(tooth, channel=None, skip_bad_dicom=False).dims == (103, 94, 161)
