"""Color Names features (method.md §4.2): table loading (npy / MATLAB .mat / fallback) and the per-pixel map."""
import functools
import inspect
import struct
import warnings

import jax
import numpy as np
import pytest
import scipy.io
from _fixtures import SMALL_48_FIXED_SCALES5_CELLS4

import jaxstaple as js
from jaxstaple.core import tracker
from jaxstaple.core.features import color_names as cn
from jaxstaple.core.features import color_names_table as cnt
from jaxstaple.core.geometry import fixed_geometry
from jaxstaple.reference import tracker as rtracker
from jaxstaple.reference.features import color_names as rcn


@pytest.fixture(scope="module")
def fallback():
    """Our own table (always available), float32 as it enters jitted code."""
    return cnt.fallback_table().astype(np.float32)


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
    assert cn.COLOR_NAMES == rcn.COLOR_NAMES == cnt.COLOR_NAMES
    # the loader lives in the jax-free module (no re-exports: one place to import it from); the map's
    # module holds only the two names it uses itself
    assert set(cnt.__all__) & set(vars(cn)) == {"COLOR_NAMES", "load_color_names"}


def test_bin_index_rule(maps):
    # A table whose column 0 holds the row number (exact in float32 up to 2^24) shows the lookup.
    table = np.zeros((cnt.NUM_BINS, 11), np.float32)
    table[:, 0] = np.arange(cnt.NUM_BINS)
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
    table = cnt.fallback_table()
    assert table.shape == (32768, 11)
    np.testing.assert_allclose(table.sum(1), 1.0, atol=1e-12)
    probes = {"red": (220, 10, 10), "green": (20, 160, 20), "blue": (20, 20, 230), "yellow": (250, 250, 10),
              "white": (250, 250, 250), "black": (5, 5, 5), "grey": (128, 128, 128), "orange": (250, 140, 5),
              "purple": (128, 10, 128), "pink": (255, 170, 200), "brown": (140, 70, 20)}
    for name, rgb in probes.items():
        row = rgb[0] // 8 + 32 * (rgb[1] // 8) + 1024 * (rgb[2] // 8)
        assert cn.COLOR_NAMES[int(np.argmax(table[row]))] == name, (name, table[row].round(2))


def test_fallback_warns_once_and_reports_source(monkeypatch):
    monkeypatch.delenv(cnt.ENV_VAR, raising=False)
    monkeypatch.setattr(cnt, "_warned_fallback", False)
    with pytest.warns(UserWarning, match="fallback"):
        first = cnt.load_color_names()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a second warning would raise
        second = cnt.load_color_names()
    assert first.source == second.source == "fallback"
    assert first.table.dtype == np.float32 and first.table.shape == (32768, 11)
    with pytest.raises(FileNotFoundError):
        cnt.load_color_names(allow_fallback=False)
    with pytest.raises(FileNotFoundError, match="/nonexistent/w2c.npy"):
        cnt.load_color_names("/nonexistent/w2c.npy")  # an explicit path that is missing is an error


def test_real_table_npy_mat_and_env(w2c_paths, monkeypatch, maps):
    npy, mat = w2c_paths
    from_mat = scipy.io.loadmat(mat)   # what the loader reads a .mat with
    reference = np.load(npy)
    assert {k for k in from_mat if not k.startswith("__")} == {"w2c"}
    np.testing.assert_array_equal(from_mat["w2c"], reference)  # bit-identical float64
    a, b = cnt.load_color_names(npy), cnt.load_color_names(mat)
    assert a.source == f"w2c:{npy}" and b.source == f"w2c:{mat}"
    np.testing.assert_array_equal(a.table, b.table)
    monkeypatch.setenv(cnt.ENV_VAR, str(mat))
    assert cnt.load_color_names().source == f"w2c:{mat}"
    # The map on the real table, against the twin.
    image = _image(3)
    np.testing.assert_array_equal(maps["map"](image, a.table), rcn.color_names_map(image, a.table))
    # The fallback is a usable stand-in: same argmax name on most bins (measured 71%).
    agreement = np.mean(cnt.fallback_table().argmax(1) == reference.argmax(1))
    assert agreement > 0.65


# ----------------------------------------------------------------------------------------------
# The loader on files written here: .mat variants, and every way a given file can be unusable.

def _probability_table(seed=0):
    rows = np.random.default_rng(seed).random((cnt.NUM_BINS, 11))
    return rows / rows.sum(axis=1, keepdims=True)


@pytest.mark.parametrize("options", [{}, {"do_compression": True}, {"format": "4"}],
                         ids=["v5", "v5-compressed", "v4"])
def test_mat_files_load_as_the_npy(tmp_path, options):
    table = _probability_table()
    np.save(tmp_path / "w2c.npy", table)
    scipy.io.savemat(tmp_path / "w2c.mat", {"other": np.ones(3), "w2c": table}, **options)
    got = cnt.load_color_names(tmp_path / "w2c.mat")
    assert got.source == f"w2c:{tmp_path / 'w2c.mat'}" and got.table.dtype == np.float32
    np.testing.assert_array_equal(got.table, cnt.load_color_names(tmp_path / "w2c.npy").table)
    np.testing.assert_array_equal(got.table, table.astype(np.float32))


def _v73(path):
    path.write_bytes(b"MATLAB 7.3 MAT-file".ljust(124, b" ") + struct.pack("<H", 0x0200) + b"IM" + b"\0" * 512)


def _truncated_mat(path):
    scipy.io.savemat(path, {"w2c": _probability_table()})
    path.write_bytes(path.read_bytes()[:5000])


def _truncated_npy(path):
    np.save(path, _probability_table())
    path.write_bytes(path.read_bytes()[:5000])


# file name -> (how to write it, the problem the error must name)
BAD_FILES = {
    "missing.npy": (lambda p: None, "no such file"),
    "folder.npy": (lambda p: p.mkdir(), "not a file"),
    "garbage.npy": (lambda p: p.write_bytes(b"not an array" * 20), "not a NumPy .npy array"),
    "truncated.npy": (_truncated_npy, "not a NumPy .npy array"),
    "text.npy": (lambda p: np.save(p, np.array(["a", "b"])), "real numeric array"),
    "shape.npy": (lambda p: np.save(p, np.zeros((3, 11))), "32768 x 11"),
    "nan.npy": (lambda p: np.save(p, np.full((cnt.NUM_BINS, 11), np.nan)), "finite"),
    "rows.npy": (lambda p: np.save(p, np.full((cnt.NUM_BINS, 11), 0.5)), "sum to 1"),
    "garbage.mat": (lambda p: p.write_bytes(b"not a mat file" * 30), "not a readable MATLAB"),
    "empty.mat": (lambda p: p.write_bytes(b""), "not a readable MATLAB"),
    "truncated.mat": (_truncated_mat, "not a readable MATLAB"),
    "hdf5.mat": (_v73, "v7.3"),
    "novar.mat": (lambda p: scipy.io.savemat(p, {"x": np.ones(3)}), "no variable 'w2c'"),
    "shape.mat": (lambda p: scipy.io.savemat(p, {"w2c": np.ones((4, 4))}), "32768 x 11"),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
@pytest.mark.parametrize("via", ["argument", "env"])
def test_every_loader_error_names_the_file_and_the_problem(tmp_path, monkeypatch, name, via):
    path = tmp_path / name
    write, problem = BAD_FILES[name]
    write(path)
    monkeypatch.delenv(cnt.ENV_VAR, raising=False)
    if via == "env":
        monkeypatch.setenv(cnt.ENV_VAR, str(path))
    with pytest.raises((ValueError, FileNotFoundError)) as info:
        cnt.load_color_names(path if via == "argument" else None)
    message = str(info.value)
    assert str(path) in message and problem in message, message
    assert (f"${cnt.ENV_VAR}" in message) == (via == "env"), message   # and where the path came from


# ----------------------------------------------------------------------------------------------
# The table is required only where it is used: the 42-dim template of the re-detection.


def _small_sequence():
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, size=(2, 64, 80, 3), dtype=np.uint8)
    return frames, (30.0, 20.0, 16.0, 14.0)


def test_ours_without_redetection_needs_no_table(tmp_path, monkeypatch):
    monkeypatch.setenv(cnt.ENV_VAR, str(tmp_path / "missing.npy"))   # a table it would fail to load
    config = js.configs.ours(redetection=False, **SMALL_48_FIXED_SCALES5_CELLS4)
    trk = js.make_tracker(config)
    assert trk.color_names_source == "unused"
    frames, box = _small_sequence()
    _, out = trk.step(trk.init(frames[0], box), frames[1])
    assert np.all(np.isfinite(np.asarray(out.box_xywh)))
    # the functions under the Tracker, and the twin, take no table either
    geometry = fixed_geometry(config)
    jax_state = jax.jit(lambda f, b: tracker.init(config, geometry, f, b))(frames[0], np.float32(box))
    assert jax_state.template.shape[:2] == (1, 1)
    twin_state = rtracker.init(config, geometry, frames[0], box)
    rtracker.step(config, geometry, twin_state, frames[1])


def test_ours_with_redetection_still_needs_its_table(tmp_path):
    missing = tmp_path / "missing.npy"
    trk = js.make_tracker(js.configs.ours(color_names_path=str(missing), **SMALL_48_FIXED_SCALES5_CELLS4))
    frames, box = _small_sequence()
    with pytest.raises(FileNotFoundError, match=str(missing)):
        trk.init(frames[0], box)
    config = js.configs.ours(**SMALL_48_FIXED_SCALES5_CELLS4)
    for init in (tracker.init, rtracker.init):   # no table passed at all: a ValueError saying so
        with pytest.raises(ValueError, match="Color Names table"):
            init(config, fixed_geometry(config), frames[0], box)
