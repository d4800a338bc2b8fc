"""Volume(array) borrows the array's buffer: the same images, bit for bit, as the same bytes read from a
raw file, the array kept alive by the volume, copy=True independent of the array, and the refusals."""
import gc
import sys

import numpy as np
import pytest

import nyqvol

SHAPE = (21, 18, 16)  # [z, y, x]
# Every integrator and sampler a policy can ask for: the fast path on the voxels where they lie, the
# composite bound's gradient grid and the reference integrator on the tree built from them.
SETTINGS = [
    dict(sampling="uniform", step=0.5),
    dict(sampling="adaptive", oversample=1.5, window=2),
    dict(sampling="adaptive", bound="paper"),
    dict(sampling="uniform", step=0.7, precise=True),
    dict(sampling="uniform", step=1.0, sampler="openvdb"),
]


def field(dtype):
    """Two Gaussian blobs and a ramp over SHAPE, scaled to the dtype's range (float32 in [0, 1])."""
    z, y, x = np.mgrid[0:SHAPE[0], 0:SHAPE[1], 0:SHAPE[2]].astype(np.float64)
    f = 0.7 * np.exp(-((x - 6) ** 2 + (y - 8) ** 2 + (z - 9) ** 2) / 18.0)
    f += 0.3 * np.exp(-((x - 11) ** 2 + (y - 10) ** 2 + (z - 14) ** 2) / 8.0) + 0.02 * z / SHAPE[0]
    if np.dtype(dtype).kind == "f":
        return f.astype(dtype)
    return np.round(f * {"uint8": 250, "int8": 120}.get(np.dtype(dtype).name, 4000)).astype(dtype)


def renders(volume, settings=SETTINGS):
    lo, hi = volume.value_range
    tf = nyqvol.TransferFunction([(lo, (0.2, 0.4, 1.0), 0.0), (lo + 0.5 * (hi - lo), (1.0, 0.8, 0.3), 0.6),
                                  (hi, (1.0, 1.0, 1.0), 0.9)], name="test")
    renderer = nyqvol.Renderer(volume, tf)
    camera = nyqvol.Camera.orbit(volume, 50, 20, size=(24, 20))
    return [renderer.render(camera, size=(24, 20), **s)[0] for s in settings]


def raw_file(tmp_path, a):
    path = tmp_path / f"field_{a.shape[2]}x{a.shape[1]}x{a.shape[0]}_{a.dtype.name}.raw"
    a.tofile(path)
    return path


@pytest.mark.parametrize("dtype", ["uint8", "uint16", "float32", "int8", "int16"])
def test_a_borrowed_array_renders_as_the_same_bytes_read_from_a_raw_file_bit_for_bit(tmp_path, dtype):
    a = field(dtype)
    volume = nyqvol.Volume(a)
    assert volume.borrowed and not volume.mapped
    assert volume.memory_bytes == 0  # no OpenVDB grid until a policy asks for one
    path = raw_file(tmp_path, a)
    for map_mode in ("always", "never"):  # read through a memory map, and loaded into a float grid
        loaded = nyqvol.load(path, map=map_mode)
        assert loaded.value_range == volume.value_range
        assert not loaded.borrowed
        for i, (mine, theirs) in enumerate(zip(renders(volume), renders(loaded))):
            assert mine.any(), SETTINGS[i]
            np.testing.assert_array_equal(mine, theirs, err_msg=f"{map_mode} {SETTINGS[i]}")
    assert volume.memory_bytes > 0  # the reference integrator's and the tree sampler's grid, built on use


@pytest.mark.parametrize("dtype", ["uint32", "int32", "float64"])
def test_types_the_fast_path_cannot_read_are_converted_to_float32_voxels_the_volume_owns(tmp_path, dtype):
    a = field(dtype)
    volume = nyqvol.Volume(a)
    assert volume.memory_bytes == 0
    np.testing.assert_array_equal(volume.to_numpy(), a.astype(np.float32))
    loaded = nyqvol.load(raw_file(tmp_path, a.astype(np.float32)), map="always")
    for mine, theirs in zip(renders(volume, SETTINGS[:2]), renders(loaded, SETTINGS[:2])):
        np.testing.assert_array_equal(mine, theirs)


def test_the_volume_keeps_the_array_alive_after_del():
    a = field("uint16")
    expected = renders(nyqvol.Volume(a.copy()), SETTINGS[:2])
    before = sys.getrefcount(a)
    volume = nyqvol.Volume(a)
    assert sys.getrefcount(a) == before + 1  # the volume holds the array itself, not a copy
    del a
    gc.collect()
    for mine, theirs in zip(renders(volume, SETTINGS[:2]), expected):
        np.testing.assert_array_equal(mine, theirs)
    np.testing.assert_array_equal(volume.to_numpy(), field("uint16").astype(np.float32))


def test_the_reference_goes_with_the_last_volume_and_renderer():
    a = field("float32")
    before = sys.getrefcount(a)
    volume = nyqvol.Volume(a)
    renderer = nyqvol.Renderer(volume, nyqvol.TransferFunction([(0.0, (1, 1, 1), 0.0), (1.0, (1, 1, 1), 1.0)]))
    renderer.render(nyqvol.Camera.orbit(volume, 30, 10), size=(8, 8))
    del volume
    gc.collect()
    assert sys.getrefcount(a) == before + 1  # the renderer's copy of the volume still holds it
    del renderer
    gc.collect()
    assert sys.getrefcount(a) == before


def test_copy_true_is_independent_of_later_changes_to_the_array():
    a = field("uint8")
    before = sys.getrefcount(a)
    volume = nyqvol.Volume(a, copy=True)
    assert sys.getrefcount(a) == before  # no reference kept
    assert volume.borrowed and volume.memory_bytes == 0  # its own copy, read as a borrowed one
    expected = renders(nyqvol.Volume(a.copy()), SETTINGS[:3])
    a[:] = 0
    a[3:9, 2:7, 4:6] = 255
    assert volume.value_range == (float(field("uint8").min()), float(field("uint8").max()))
    np.testing.assert_array_equal(volume.to_numpy(), field("uint8").astype(np.float32))
    for mine, theirs in zip(renders(volume, SETTINGS[:3]), expected):
        np.testing.assert_array_equal(mine, theirs)


@pytest.mark.parametrize("copy", [False, True])
@pytest.mark.parametrize(
    "make",
    [
        lambda: np.zeros((8, 8, 8), np.uint8)[:, :, ::2],
        lambda: np.asfortranarray(np.zeros((4, 5, 6), np.float32)),
        lambda: np.zeros((8, 8, 8), np.uint16).transpose(2, 1, 0)[:, :4],
    ],
)
def test_non_contiguous_arrays_are_refused_saying_how_to_copy_them(make, copy):
    with pytest.raises(ValueError, match=r"is not C-contiguous: pass numpy.ascontiguousarray\(a\) \(which copies it\)"):
        nyqvol.Volume(make(), copy=copy)


def test_a_non_finite_voxel_of_a_borrowed_array_is_named_z_y_x_and_nothing_is_kept():
    a = field("float32")
    a[7, 3, 5] = -np.inf
    before = sys.getrefcount(a)
    with pytest.raises(ValueError, match=r"value -inf at \[7, 3, 5\] is not finite"):
        nyqvol.Volume(a)
    gc.collect()
    assert sys.getrefcount(a) == before


def test_read_only_arrays_and_views_inside_a_larger_buffer_are_borrowed(tmp_path):
    a = field("int16")
    a.flags.writeable = False
    volume = nyqvol.Volume(a)
    assert volume.borrowed and not a.flags.writeable  # the caller's flags are left as they are
    big = np.concatenate([field("uint8"), field("uint8")])
    half = big[SHAPE[0]:]  # C-contiguous, starting inside big's buffer
    assert half.base is big
    for mine, theirs in zip(renders(nyqvol.Volume(half), SETTINGS[:2]), renders(nyqvol.Volume(field("uint8")),
                                                                                 SETTINGS[:2])):
        np.testing.assert_array_equal(mine, theirs)


def test_an_array_ending_at_a_page_boundary_is_copied_since_the_kernels_read_a_word_past_its_last_voxel():
    import mmap
    page = mmap.PAGESIZE
    memory = mmap.mmap(-1, 4 * page)  # anonymous pages: what lies past the last one need not be mapped
    flat = np.frombuffer(memory, dtype=np.uint8)
    flat[:] = 20
    a = flat.reshape(4, page // 64, 64)
    a[1:3, 10:30, 20:40] = 200
    before = sys.getrefcount(a)
    volume = nyqvol.Volume(a)
    assert sys.getrefcount(a) == before  # not borrowed: no reference kept
    assert volume.borrowed  # its own copy, read in place
    for mine, theirs in zip(renders(volume, SETTINGS[:2]), renders(nyqvol.Volume(a.copy()), SETTINGS[:2])):
        np.testing.assert_array_equal(mine, theirs)
    inside = flat[100:100 + 3 * page].reshape(3, page // 64, 64)  # ends inside a page: borrowed
    before = sys.getrefcount(inside)
    kept = nyqvol.Volume(inside)
    assert sys.getrefcount(inside) == before + 1
    del kept
    gc.collect()
    assert sys.getrefcount(inside) == before
