"""FHOG: JAX (float32) against its NumPy twin (float64), behaviour on synthetic edges, jit/vmap.

Images are integer-valued (as uint8 frames are): every central difference is then exact in float32
and float64 alike, so the strongest-channel choice (a discontinuous argmax) is the same on both
sides and the parity tolerance only has to cover smooth float32 rounding.
"""
import inspect

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxstaple.core.features import fhog as fhog_jax_module
from jaxstaple.core.features.fhog import fhog as fhog_jax
from jaxstaple.reference.features import fhog as fhog_ref_module
from jaxstaple.reference.features.fhog import fhog as fhog_ref

NUM_ORIENTS = 9
NUM_BINS = 2 * NUM_ORIENTS
SENS = slice(0, NUM_BINS)  # contrast-sensitive channels
INSENS = slice(NUM_BINS, NUM_BINS + NUM_ORIENTS)  # contrast-insensitive channels
TEXTURE = slice(NUM_BINS + NUM_ORIENTS, NUM_BINS + NUM_ORIENTS + 4)

# float32 rounding (eps 6e-8) through sums of ~64 weighted votes per cell, rsqrt, and the
# polynomial atan (error 4e-8 rad) gave a largest deviation of about 7e-7 on features of size
# <= 1; 1e-5 leaves >10x headroom, while a wrong bin, weight, norm or block moves features by
# >= 1e-3.
PARITY_ATOL = 1e-5

# static (cell_size, num_orients) configurations, each compiled once for the module
CONFIGS = [(4, 9), (3, 6), (5, 9)]


@pytest.fixture(scope="module")
def jitted():
    """One jitted fhog per static configuration (clip traced), traced at most once per shape."""
    out = {}
    for cell_size, num_orients in CONFIGS:
        def f(image, clip=0.2, cell_size=cell_size, num_orients=num_orients):
            return fhog_jax(image, cell_size=cell_size, num_orients=num_orients, clip=clip)
        out[(cell_size, num_orients)] = jax.jit(f)
    return out


@pytest.fixture(scope="module")
def jitted_batch():
    """jit(vmap(fhog)) with the defaults."""
    return jax.jit(jax.vmap(fhog_jax))


def _image(shape, seed):
    return np.random.default_rng(seed).integers(0, 256, size=shape).astype(np.float32)


def _edge_image(orientation: str, dark_first: bool, shape=(32, 40)) -> np.ndarray:
    """A step edge through the middle: 'vertical' (varies along columns) or 'horizontal' (rows)."""
    img = np.full(shape, 200.0 if not dark_first else 30.0, np.float32)
    other = 30.0 if not dark_first else 200.0
    if orientation == "vertical":
        img[:, shape[1] // 2:] = other
    else:
        img[shape[0] // 2:, :] = other
    return img


# ---------------------------------------------------------------------------------------------
# API and twin


def test_twin_api_matches():
    assert fhog_jax_module.__all__ == fhog_ref_module.__all__ == ["fhog"]
    assert inspect.signature(fhog_jax) == inspect.signature(fhog_ref)


def test_twin_imports_no_jax_or_cv2():
    source = inspect.getsource(fhog_ref_module)
    assert "import jax" not in source and "from jax" not in source and "cv2" not in source


# ---------------------------------------------------------------------------------------------
# parity


@pytest.mark.parametrize(
    "shape, cell_size, num_orients",
    [
        ((32, 40), 4, 9),  # grey
        ((32, 40, 3), 4, 9),  # colour
        ((35, 42, 3), 4, 9),  # colour, not a multiple of the cell size
        ((33, 37), 4, 9),  # grey, odd sizes
        ((31, 26, 3), 3, 6),  # odd cell size, other number of orientations
        ((27, 33, 3), 5, 9),  # odd cell size, not a multiple
    ],
)
def test_parity_with_twin(jitted, shape, cell_size, num_orients):
    img = _image(shape, seed=sum(shape))
    got = np.asarray(jitted[(cell_size, num_orients)](img))
    want = fhog_ref(img, cell_size=cell_size, num_orients=num_orients)
    assert got.dtype == np.float32
    assert got.shape == want.shape == (shape[0] // cell_size, shape[1] // cell_size, 3 * num_orients + 4)
    np.testing.assert_allclose(got, want, rtol=0, atol=PARITY_ATOL)
    assert np.abs(want).max() > 0.1  # a non-trivial comparison


def test_parity_with_other_clip(jitted):
    img = _image((32, 40, 3), seed=7)
    got = np.asarray(jitted[(4, 9)](img, 0.1))
    want = fhog_ref(img, clip=0.1)
    np.testing.assert_allclose(got, want, rtol=0, atol=PARITY_ATOL)  # same reasoning as above
    assert got[..., SENS].max() <= 4 * 0.5 * 0.1 + 1e-6  # 0.5 * four clipped values; f32 slack


def test_parity_on_smooth_float_image(jitted):
    """Non-integer values (resampled patches): a smooth colour image has no near-tie channels."""
    yy, xx = np.mgrid[0:32, 0:40].astype(np.float64)
    img = np.stack([127 + 100 * np.sin(0.3 * xx + 0.2 * yy), 127 + 60 * np.cos(0.25 * yy),
                    0.5 * xx + 3.3 * yy], axis=-1).astype(np.float32)
    np.testing.assert_allclose(np.asarray(jitted[(4, 9)](img)), fhog_ref(img), rtol=0, atol=PARITY_ATOL)


# ---------------------------------------------------------------------------------------------
# behaviour


@pytest.mark.parametrize("dark_first, signed_bin", [(True, 0), (False, NUM_ORIENTS)])
def test_vertical_edge_votes_horizontal_gradient_bin(jitted, dark_first, signed_bin):
    """d/dcol only: angle 0 (dark -> bright to the right) or pi (bright -> dark): one signed bin."""
    feat = np.asarray(jitted[(4, 9)](_edge_image("vertical", dark_first)))
    sens, insens = feat[..., SENS], feat[..., INSENS]
    assert sens[..., signed_bin].max() > 0.1
    others = np.delete(sens, signed_bin, axis=-1)
    assert np.abs(others).max() < 1e-6  # exact angle 0 / pi: the neighbour bins get weight 0
    assert insens[..., 0].max() > 0.1 and np.abs(insens[..., 1:]).max() < 1e-6
    # energy only in the cell columns next to the edge (column 20 lies between cells 4 and 5)
    col_energy = sens.sum(axis=(0, 2))
    assert set(np.flatnonzero(col_energy > 1e-6)) <= {3, 4, 5, 6}


@pytest.mark.parametrize("dark_first, lower_bin", [(True, 4), (False, 13)])
def test_horizontal_edge_votes_vertical_gradient_bin(jitted, dark_first, lower_bin):
    """d/drow only: angle pi/2 (rows point down) or 3pi/2. With 9 orientations (20 degree bins)
    pi/2 = 4.5 bins lies midway between bins 4 and 5, so each gets half the vote."""
    feat = np.asarray(jitted[(4, 9)](_edge_image("horizontal", dark_first)))
    sens = feat[..., SENS]
    a, b = sens[..., lower_bin], sens[..., lower_bin + 1]
    assert a.max() > 0.05
    # equal halves up to float32 rounding of pi/2 * 18 / (2 pi) (a few ulp of 4.5)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-5)
    others = np.delete(sens, [lower_bin, lower_bin + 1], axis=-1)
    assert np.abs(others).max() < 1e-6
    insens = feat[..., INSENS]
    assert np.abs(np.delete(insens, [4, 5], axis=-1)).max() < 1e-6


def test_horizontal_edge_with_even_orientations_hits_vertical_bin(jitted):
    """With 6 orientations (30 degree bins), pi/2 is bin 3 exactly."""
    feat = np.asarray(jitted[(3, 6)](_edge_image("horizontal", True, shape=(30, 27))))
    sens = feat[..., :12]
    assert sens[..., 3].max() > 0.1
    assert np.abs(np.delete(sens, 3, axis=-1)).max() < 1e-5  # float32 rounding of pi/2 in bins


def test_constant_image_gives_zero(jitted):
    feat = np.asarray(jitted[(4, 9)](np.full((32, 40, 3), 93.0, np.float32)))
    assert np.all(feat == 0.0)  # zero gradient, eps keeps 0 * (1 / sqrt(eps)) = 0, no NaN


def test_invariant_to_added_constant(jitted):
    img = _image((32, 40, 3), seed=3) * 0.5  # values 0..127.5, exact halves
    base = np.asarray(jitted[(4, 9)](img))
    shifted = np.asarray(jitted[(4, 9)](img + 100.0))
    # bit-exact expected: differences of half-integers below 2**22 are exact in float32
    np.testing.assert_array_equal(base, shifted)


def test_texture_channels(jitted):
    img = _image((32, 40, 3), seed=11)
    feat = np.asarray(jitted[(4, 9)](img))
    tex = feat[..., TEXTURE]
    assert np.all(tex >= 0) and np.all(tex <= 0.2357 * NUM_BINS * 0.2 + 1e-6)  # f32 slack
    assert np.all(feat[..., SENS] >= 0) and np.all(feat[..., INSENS] >= 0)


@pytest.mark.parametrize("shape, cell_size", [((33, 37), 4), ((35, 42, 3), 4), ((31, 26, 3), 3), ((27, 33), 5)])
def test_output_shape_odd_sizes(jitted, shape, cell_size):
    num_orients = 6 if cell_size == 3 else 9
    feat = jitted[(cell_size, num_orients)](_image(shape, seed=1))
    assert feat.shape == (shape[0] // cell_size, shape[1] // cell_size, 3 * num_orients + 4)
    assert feat.dtype == jnp.float32


def test_pixels_beyond_whole_cells(jitted):
    """Rows/cols past the last whole cell are not binned; the first of them is still a neighbour
    of the last binned row in the central difference."""
    img = _image((35, 42, 3), seed=5)  # whole cells cover 32 x 40
    base = np.asarray(jitted[(4, 9)](img))
    far = img.copy()
    far[33:, :] = 0.0
    far[:, 41:] = 0.0
    np.testing.assert_array_equal(np.asarray(jitted[(4, 9)](far)), base)
    near = img.copy()
    near[32, :] = 255.0 - near[32, :]
    assert np.abs(np.asarray(jitted[(4, 9)](near)) - base).max() > 1e-3


def test_too_small_image_raises():
    with pytest.raises(ValueError):
        fhog_jax(jnp.zeros((7, 20), jnp.float32))
    with pytest.raises(ValueError):
        fhog_ref(np.zeros((7, 20)))


# ---------------------------------------------------------------------------------------------
# transformations


def test_vmap_equals_loop(jitted, jitted_batch):
    batch = np.stack([_image((32, 40, 3), seed=s) for s in range(4)])
    got = np.asarray(jitted_batch(batch))
    want = np.stack([np.asarray(jitted[(4, 9)](b)) for b in batch])
    # same float32 operations per image; only fusion-dependent rounding can differ
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)


def test_jit_equals_eager(jitted):
    img = _image((32, 40, 3), seed=9)
    with jax.disable_jit():   # fhog is jitted itself: op by op only with jit off
        eager = np.asarray(fhog_jax(jnp.asarray(img)))
    # op-by-op dispatch vs fused XLA loops: rounding only
    np.testing.assert_allclose(np.asarray(jitted[(4, 9)](img)), eager, rtol=0, atol=1e-6)


def test_no_retrace_for_same_shape():
    traced = jax.jit(chex.assert_max_traces(fhog_jax.__wrapped__, n=1))
    for seed in range(3):
        traced(jnp.asarray(_image((16, 24), seed=seed)))
    # fhog is jitted itself (one trace per shape, shared by a step's call sites): its own cache grows by at
    # most one program for three images of one shape (another test may have compiled that shape first)
    before = fhog_jax._cache_size()
    for seed in range(3):
        fhog_jax(jnp.asarray(_image((16, 28), seed=seed)))
    assert fhog_jax._cache_size() - before <= 1


@pytest.mark.parametrize("shape, axis", [((148, 148), 0), ((148, 148), 1), ((37, 37), 0), ((16, 5), 0),
                                         ((17, 3), 0), ((5, 300), 1), ((3, 257, 4), 1)])
def test_histogram_prefix_sum_is_cumsum_bit_for_bit(shape, axis):
    """The centre likelihood's integral image (features/histogram.py `_prefix_sum`) adds in the
    order XLA:CPU's `jnp.cumsum` does, so the colour response is unchanged to the last bit."""
    from jaxstaple.core.features.histogram import _prefix_sum
    x = jnp.asarray(np.random.default_rng(7).random(shape, np.float32))
    expected = jax.jit(lambda v: jnp.cumsum(v, axis=axis))(x)
    got = jax.jit(lambda v: _prefix_sum(v, axis))(x)
    if jax.default_backend() == "cpu":
        np.testing.assert_array_equal(np.asarray(got), np.asarray(expected))
    else:   # another backend may rewrite cumsum in another order: equal up to float32 rounding
        np.testing.assert_allclose(np.asarray(got), np.asarray(expected), rtol=1e-5)
