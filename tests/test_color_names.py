"""Color Names features (SPEC 4.2): table loading (npy / MATLAB v5 / fallback) and the per-pixel map."""
import functools
import inspect
import struct
import warnings
import zlib

import jax
import numpy as np
import pytest

from jaxstaple.features import color_names as cn
from jaxstaple.reference.features import color_names as rcn


@pytest.fixture(scope="module")
def fallback():
    """Our own table (always available), float32 as it enters jitted code."""
    return cn.fallback_table().astype(np.float32)


@pytest.fixture(scope="module")
def maps():
    """Module-scoped jitted maps (one compile per static configuration and image shape)."""
    jit = functools.partial(jax.jit, static_argnames=("num_out", "drop"))
    return {
        "map": jit(cn.color_names_map),
        "batch": jax.jit(jax.vmap(cn.color_names_map, in_axes=(0, None))),
    }


@pytest.fixture(scope="module")
def w2c_paths(data_root):
    folder = data_root / "color_names"
    if not (folder / "w2c.npy").is_file() or not (folder / "w2c.mat").is_file():
        pytest.skip(f"real-data tier: {folder} has no w2c.npy / w2c.mat")
    return folder / "w2c.npy", folder / "w2c.mat"


def _image(seed, shape=(9, 13)):
    return np.random.default_rng(seed).integers(0, 256, size=(*shape, 3), dtype=np.uint8)


def test_twin_names_and_signatures():
    assert cn.__all__ == rcn.__all__ == ["color_names_map"]
    assert inspect.signature(cn.color_names_map) == inspect.signature(rcn.color_names_map)
    assert cn.COLOR_NAMES == rcn.COLOR_NAMES
    for name in cn.HOST_API:
        assert hasattr(cn, name), name


def test_bin_index_rule(maps):
    # A table whose column 0 holds the row number (exact in float32 up to 2^24) shows the lookup.
    table = np.zeros((cn.NUM_BINS, 11), np.float32)
    table[:, 0] = np.arange(cn.NUM_BINS)
    pixels = np.array([[[0, 0, 0], [7, 7, 7], [8, 0, 0], [255, 0, 0], [0, 255, 0], [0, 0, 255],
                        [255, 255, 255], [7, 8, 15]]], np.uint8)
    expected = [0, 0, 1, 31, 32 * 31, 1024 * 31, 32767, 0 + 32 * 1 + 1024 * 1]
    np.testing.assert_array_equal(maps["map"](pixels, table, num_out=11)[0, :, 0], expected)
    np.testing.assert_array_equal(rcn.color_names_map(pixels, table, num_out=11)[0, :, 0], expected)
    # Float input in [0, 255] takes the same bins; out-of-range floats are clipped.
    as_float = pixels.astype(np.float32)
    np.testing.assert_array_equal(maps["map"](as_float, table, num_out=11), maps["map"](pixels, table, num_out=11))
    np.testing.assert_array_equal(maps["map"](np.array([[[-3.0, 300.0, 255.9]]], np.float32), table,
                                              num_out=11)[0, 0, 0], 31 * 32 + 31 * 1024)


@pytest.mark.parametrize("num_out, drop", [(10, "grey"), (10, "black"), (11, "grey")])
def test_map_matches_twin_and_drops_the_chosen_column(maps, fallback, num_out, drop):
    image = _image(1)
    got = np.asarray(maps["map"](image, fallback, num_out=num_out, drop=drop))
    assert got.shape == (9, 13, num_out) and got.dtype == np.float32
    # A lookup copies table entries: float32 table in, so exact against the float64 twin of it.
    np.testing.assert_array_equal(got, rcn.color_names_map(image, fallback, num_out=num_out, drop=drop))
    full = np.asarray(maps["map"](image, fallback, num_out=11))
    kept = [i for i, n in enumerate(cn.COLOR_NAMES) if num_out == 11 or n != drop]
    np.testing.assert_array_equal(got, full[..., kept])
    if num_out == 10:  # rows sum to 1, so the dropped column is 1 - sum(rest): nothing is lost
        dropped = cn.COLOR_NAMES.index(drop)
        np.testing.assert_allclose(1.0 - got.sum(-1), full[..., dropped], atol=1e-6)  # float32 sums of 10


def test_default_drops_grey_and_bad_options_raise(fallback):
    sig = inspect.signature(cn.color_names_map)
    assert sig.parameters["num_out"].default == 10 and sig.parameters["drop"].default == "grey"
    with pytest.raises(ValueError):
        cn.color_names_map(_image(0), fallback, num_out=9)
    with pytest.raises(ValueError):
        cn.color_names_map(_image(0), fallback, drop="gray")  # a typo is an error


def test_jit_equals_eager_and_vmap_equals_loop(maps, fallback):
    image = _image(2)
    np.testing.assert_array_equal(maps["map"](image, fallback), cn.color_names_map(image, fallback))
    batch = np.stack([_image(s) for s in range(3)])
    batched = maps["batch"](batch, fallback)
    for b in range(3):
        np.testing.assert_array_equal(batched[b], maps["map"](batch[b], fallback))


def test_fallback_table_is_a_colour_naming(fallback):
    table = cn.fallback_table()
    assert table.shape == (32768, 11)
    np.testing.assert_allclose(table.sum(1), 1.0, atol=1e-12)
    probes = {"red": (220, 10, 10), "green": (20, 160, 20), "blue": (20, 20, 230), "yellow": (250, 250, 10),
              "white": (250, 250, 250), "black": (5, 5, 5), "grey": (128, 128, 128), "orange": (250, 140, 5),
              "purple": (128, 10, 128), "pink": (255, 170, 200), "brown": (140, 70, 20)}
    for name, rgb in probes.items():
        row = rgb[0] // 8 + 32 * (rgb[1] // 8) + 1024 * (rgb[2] // 8)
        assert cn.COLOR_NAMES[int(np.argmax(table[row]))] == name, (name, table[row].round(2))


def test_fallback_warns_once_and_reports_source(monkeypatch):
    monkeypatch.delenv(cn.ENV_VAR, raising=False)
    monkeypatch.setattr(cn, "_warned_fallback", False)
    with pytest.warns(UserWarning, match="fallback"):
        first = cn.load_color_names()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a second warning would raise
        second = cn.load_color_names()
    assert first.source == second.source == "fallback"
    assert first.table.dtype == np.float32 and first.table.shape == (32768, 11)
    with pytest.raises(FileNotFoundError):
        cn.load_color_names(allow_fallback=False)
    with pytest.raises(FileNotFoundError):
        cn.load_color_names("/nonexistent/w2c.npy")  # an explicit path that is missing is an error


def test_real_table_npy_mat_and_env(w2c_paths, monkeypatch, maps):
    npy, mat = w2c_paths
    from_mat = cn.read_mat_v5(mat)
    reference = np.load(npy)
    assert set(from_mat) == {"w2c"}
    np.testing.assert_array_equal(from_mat["w2c"], reference)  # bit-identical float64
    a, b = cn.load_color_names(npy), cn.load_color_names(mat)
    assert a.source == f"w2c:{npy}" and b.source == f"w2c:{mat}"
    np.testing.assert_array_equal(a.table, b.table)
    monkeypatch.setenv(cn.ENV_VAR, str(mat))
    assert cn.load_color_names().source == f"w2c:{mat}"
    # The map on the real table, against the twin.
    image = _image(3)
    np.testing.assert_array_equal(maps["map"](image, a.table), rcn.color_names_map(image, a.table))
    # The fallback is a usable stand-in: same argmax name on most bins (measured 71%).
    agreement = np.mean(cn.fallback_table().argmax(1) == reference.argmax(1))
    assert agreement > 0.65


# ----------------------------------------------------------------------------------------------
# The MATLAB v5 reader on small files written here (both byte orders, compressed, packed types).

def _element(endian, mtype, payload, small_ok=True):
    if small_ok and len(payload) <= 4:  # small data element format
        return struct.pack(endian + "I", (len(payload) << 16) | mtype) + payload.ljust(4, b"\0")
    return struct.pack(endian + "II", mtype, len(payload)) + payload + b"\0" * (-len(payload) % 8)


def _matrix(endian, name, array, mx_class, stored_dtype, mi_type, complex_=False):
    flags = mx_class | (0x0800 if complex_ else 0)
    body = _element(endian, 6, struct.pack(endian + "II", flags, 0), small_ok=False)
    body += _element(endian, 5, struct.pack(endian + "%di" % array.ndim, *array.shape), small_ok=False)
    body += _element(endian, 1, name.encode())
    stored = np.dtype(stored_dtype).newbyteorder(endian)
    body += _element(endian, mi_type, np.real(array).ravel(order="F").astype(stored).tobytes())
    if complex_:
        body += _element(endian, mi_type, np.imag(array).ravel(order="F").astype(stored).tobytes())
    return _element(endian, 14, body, small_ok=False)


def _mat_file(path, endian, elements):
    header = b"MATLAB 5.0 MAT-file, written by jaxstaple tests".ljust(116, b" ") + b"\0" * 8
    header += struct.pack(endian + "H", 0x0100) + (b"IM" if endian == "<" else b"MI")
    path.write_bytes(header + b"".join(elements))


@pytest.mark.parametrize("endian", ["<", ">"])
def test_mat_reader_small_files(tmp_path, endian):
    a = np.arange(6, dtype=np.float64).reshape(2, 3) / 4.0
    ints = np.array([[1, 2, 250]], np.float64)  # a double class stored as uint8, as MATLAB packs it
    cube = np.arange(24, dtype=np.int16).reshape(2, 3, 4) - 5
    z = np.array([[1 + 2j, -3j]])
    char = _matrix(endian, "s", np.array([[104, 105]]), 4, np.uint16, 4)  # a char array: skipped
    plain = _matrix(endian, "a", a, 6, np.float64, 9)
    packed = _matrix(endian, "ints", ints, 6, np.uint8, 2)
    compressed = _matrix(endian, "cube_int16", cube, 10, np.int16, 3)
    compressed = struct.pack(endian + "II", 15, len(zlib.compress(compressed))) + zlib.compress(compressed)
    complex_ = _matrix(endian, "z", z, 6, np.float64, 9, complex_=True)
    path = tmp_path / "small.mat"
    _mat_file(path, endian, [char, plain, packed, compressed, complex_])
    got = cn.read_mat_v5(path)
    assert set(got) == {"a", "ints", "cube_int16", "z"}
    np.testing.assert_array_equal(got["a"], a)
    assert got["ints"].dtype == np.float64
    np.testing.assert_array_equal(got["ints"], ints)
    assert got["cube_int16"].dtype == np.int16 and got["cube_int16"].shape == (2, 3, 4)
    np.testing.assert_array_equal(got["cube_int16"], cube)
    np.testing.assert_array_equal(got["z"], z)


def test_mat_reader_rejects_other_files(tmp_path):
    bad = tmp_path / "bad.mat"
    bad.write_bytes(b"\x89HDF\r\n" + b"\0" * 200)
    with pytest.raises(ValueError):
        cn.read_mat_v5(bad)
    v73 = tmp_path / "v73.mat"
    v73.write_bytes(b"MATLAB 7.3 MAT-file".ljust(124, b" ") + struct.pack("<H", 0x0200) + b"IM")
    with pytest.raises(ValueError, match="v5"):
        cn.read_mat_v5(v73)
