"""Property-based fuzz of the public API: whatever a user passes to `Tracker.init/step`,
`track` or `CvTracker`, the answer is either a one-line ValueError that names the problem, or, on
every frame, a finite box with w, h >= 1 that overlaps the frame. For `staple` and `ours`.

Two halves:
  * validation only (frames and boxes that must be refused): fully random shapes, dtypes, types and
    values. Nothing is compiled: every check runs on the host before any tracing.
  * tracking: random boxes (inside, straddling, larger than the frame, sub-pixel, fractional), random
    frame contents (noise, constant, black/white, shifted, textured), random per-frame formats for
    the OpenCV wrapper, bad frames injected in the middle of a sequence. Every frame size (and, for
    the shipped "bucketed" geometry, every aspect bucket) is one XLA compile of several seconds, so the
    sizes come from a small fixed set and the randomness is in positions, sizes, contents and formats.

Budgets: JAXSTAPLE_FUZZ_EXAMPLES (default 8) examples per tracking test, and 25x that (at least
200) per validation test. JAXSTAPLE_FUZZ_FRAME_SIZES="8x8,21x34,64x48" (HxW) widens the frame
sizes of the tracking tests (each costs compiles). Examples are derandomized (the same every run, no
database written); JAXSTAPLE_FUZZ_SEED=<int> draws another fixed set instead, for longer runs.
Measured on 2 shared CPU cores: the default budget takes 55-110 s (mostly the ~10 compiles);
JAXSTAPLE_FUZZ_EXAMPLES=60 with five frame sizes about 3.5 minutes.
"""
from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from _fixtures import SMALL_32_FIXED  # noqa: E402
from hypothesis import HealthCheck, assume, given, note, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import jaxstaple as js  # noqa: E402
from jaxstaple.io.validation import check_box, check_frame  # noqa: E402

TRACK_EXAMPLES = int(os.environ.get("JAXSTAPLE_FUZZ_EXAMPLES", "8"))
CHECK_EXAMPLES = max(200, 25 * TRACK_EXAMPLES)
_SEED = os.environ.get("JAXSTAPLE_FUZZ_SEED")


def _sizes(text):
    return [tuple(int(v) for v in s.lower().split("x")) for s in text.split(",") if s.strip()]


FRAME_SIZES = _sizes(os.environ.get("JAXSTAPLE_FUZZ_FRAME_SIZES", "8x8,21x34"))
PRESET_FRAME = (24, 32)          # the shipped presets (bucketed geometry): one frame size, aspect bucket 0
F32_MAX = float(np.finfo(np.float32).max)


def _jnp():
    import jax.numpy as jnp
    return jnp


def fuzz(n):
    """hypothesis settings for CI: fixed examples, no deadline, no example database in the repo."""
    def wrap(f):
        f = settings(max_examples=n, deadline=None, database=None, derandomize=_SEED is None,
                     suppress_health_check=list(HealthCheck), print_blob=True)(f)
        return hypothesis.seed(int(_SEED))(f) if _SEED is not None else f
    return wrap


# Small fixed geometry: every box shape shares one program per frame size.
CONFIGS = {"staple": js.configs.staple(**SMALL_32_FIXED), "ours": js.configs.ours(**SMALL_32_FIXED)}
PRESETS = {"staple": js.configs.staple(), "ours": js.configs.ours()}
pytestmark = pytest.mark.filterwarnings("ignore:Color Names")


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # the Color Names fallback's one-time warning
        yield


# ---------------------------------------------------------------------------------------------------
# invariants


# Two defects this fuzzer found were fixed in jaxstaple/core/tracker.py (and its twin): the tracked size had no
# 1-px floor (a 1-px box shrunk by the scale bounds came back with w = 0), and init kept a centre outside
# the frame (a box straddling a border by a sliver left the frame on a blank frame).
# test_thin_box_keeps_at_least_one_pixel and test_sliver_box_stays_on_a_blank_frame keep them fixed.


def assert_tracked_box(box, frame_hw, where="", unmoved=False):
    """The tracking invariant: finite (x, y, w, h), w, h >= 1, overlapping the H x W frame.
    unmoved: every frame since init was without texture (the box is the initial one, size rounded)."""
    b = np.asarray(box, np.float64)
    H, W = frame_hw
    assert b.shape == (4,), f"{where}: box of shape {b.shape}"
    assert np.all(np.isfinite(b)), f"{where}: non-finite box {b.tolist()}"
    x, y, w, h = b
    assert w >= 1 and h >= 1, f"{where}: box smaller than 1 px {b.tolist()}"
    off = max(x - W, y - H, -(x + w), -(y + h))      # >= 0: off the frame by that much
    assert off < 0, f"{where}: box {b.tolist()} off the {W}x{H} frame"


def assert_clear(err: BaseException, *keywords, mentions=()):
    """A one-line ValueError containing one of `keywords` (the problem) and every string of `mentions`
    (what was passed)."""
    msg = str(err)
    assert isinstance(err, ValueError), f"{type(err).__name__}: {msg}"
    assert "\n" not in msg and msg.strip(), repr(msg)
    assert any(k.lower() in msg.lower() for k in keywords), f"none of {keywords} in {msg!r}"
    for m in mentions:
        assert m in msg, f"{m!r} not in {msg!r}"


def raises(fn, *args, **kwargs) -> BaseException:
    try:
        fn(*args, **kwargs)
    except Exception as e:     # noqa: BLE001 - the point is to see which one
        return e
    raise AssertionError(f"{getattr(fn, '__qualname__', fn)} accepted the input")


# ---------------------------------------------------------------------------------------------------
# validation only: random frames and boxes, nothing compiled

DTYPES = [np.uint8, np.int8, np.uint16, np.int16, np.int32, np.int64, np.float16, np.float32, np.float64,
          np.bool_, np.complex64, np.object_]


def frame_problems(frame, cv=False):
    """The oracle: {problem: (keywords, what the message must mention)} of a frame; empty when valid.
    cv=True: the OpenCV wrapper's contract (grey, [H, W, 1] and BGRA accepted)."""
    shape, dtype = getattr(frame, "shape", None), getattr(frame, "dtype", None)
    if shape is None or dtype is None:
        return {"type": (("none", "array"), (type(frame).__name__ if frame is not None else "None",))}
    shape, dtype = tuple(shape), np.dtype(dtype)
    found = {}
    shapes_ok = ((2, 3) if cv else (3,))
    if len(shape) not in shapes_ok:
        found["ndim"] = (("greyscale", "shape"), (str(shape),))
    elif len(shape) == 3 and shape[2] not in ((1, 3, 4) if cv else (3,)):
        found["channels"] = (("channels", "rgba", "shape"), (str(shape),))
    if dtype != np.uint8:
        found["dtype"] = (("dtype",), (str(dtype),))
    if len(shape) >= 2 and (shape[0] < 8 or shape[1] < 8):
        found["small"] = (("too small",), (f"{shape[0]}x{shape[1]}",))
    return found


def arrays(draw, max_side):
    ndim = draw(st.integers(0, 4))
    dims = [draw(st.integers(0, max_side)) for _ in range(ndim)]
    if ndim == 3 and draw(st.booleans()):
        dims[2] = draw(st.sampled_from([1, 2, 3, 4, 5]))
    dtype = draw(st.sampled_from(DTYPES))
    a = np.zeros(dims, dtype)
    if a.ndim >= 2 and draw(st.booleans()):
        a = a.swapaxes(0, -1)                        # non-contiguous views are arrays too
    return a


@st.composite
def any_frame(draw):
    """Anything a user might pass as a frame: arrays of any rank, dtype and size, nested lists,
    tuples, None, strings, numbers, JAX arrays."""
    kind = draw(st.sampled_from(["array", "array", "array", "list", "tuple", "jax", "other"]))
    if kind == "other":
        return draw(st.sampled_from([None, "frame.png", b"\xff\xd8", 3, 2.5, {"frame": 1}, object()]))
    a = arrays(draw, 12 if kind in ("list", "tuple") else 40)
    if kind == "list":
        return a.tolist() if a.dtype != np.object_ else [[0] * 9] * 9
    if kind == "tuple":
        return tuple(a.tolist()) if a.ndim and a.dtype != np.object_ else (1, 2)
    if kind == "jax":
        import jax.numpy as jnp
        if a.dtype not in (np.uint8, np.float32, np.int32, np.bool_):
            a = a.astype(np.float32)
        return jnp.asarray(a)
    return a


@pytest.fixture(scope="module")
def stepped():
    """A state of each small fixed config on an 8x8 frame (compiles init; step is refused before it
    would compile)."""
    f = np.random.default_rng(0).integers(0, 256, (8, 8, 3), dtype=np.uint8)
    out = {}
    for name, cfg in CONFIGS.items():
        trk = js.make_tracker(cfg)
        out[name] = trk, trk.init(f, (2, 2, 4, 4))
    return out


@fuzz(CHECK_EXAMPLES)
@given(frame=any_frame(), name=st.sampled_from(sorted(CONFIGS)))
def test_any_frame_is_accepted_or_refused_clearly(stepped, frame, name):
    problems = frame_problems(frame)
    trk, state = stepped[name]
    if not problems:
        check_frame(frame)                           # valid: passes the check (and would track)
        return
    note(f"problems: {sorted(problems)}")
    keywords = [k for kws, _ in problems.values() for k in kws]

    def clear(err):
        assert_clear(err, *keywords)
        assert any(all(m in str(err) for m in ms) for _, ms in problems.values()), \
            f"{err} does not say what was passed ({problems})"

    clear(raises(check_frame, frame))
    clear(raises(trk.init, frame, (1, 1, 4, 4)))
    clear(raises(trk.step, state, frame))
    clear(raises(js.track, trk.config, [frame], (1, 1, 4, 4)))
    clear(raises(js.track, trk.config, [np.zeros((8, 8, 3), np.uint8), frame], (1, 1, 4, 4)))
    cv_problems = frame_problems(frame, cv=True)
    if cv_problems:                                  # the wrapper accepts grey and BGRA: only refusals here
        err = raises(js.CvTracker(trk.config).init, frame, (1, 1, 4, 4))
        assert_clear(err, *[k for kws, _ in cv_problems.values() for k in kws])


@fuzz(CHECK_EXAMPLES)
@given(name=st.sampled_from(sorted(CONFIGS)), h=st.integers(8, 60), w=st.integers(8, 60),
       mistake=st.sampled_from(["tuple", "none", "dict", "out"]))
def test_step_refuses_what_is_not_a_state_or_a_frame_of_its_size(stepped, name, h, w, mistake):
    trk, state = stepped[name]
    assume((h, w) != (8, 8))
    frame = np.zeros((h, w, 3), np.uint8)
    assert_clear(raises(trk.step, state, frame), "size", mentions=(f"{w}x{h}",))
    bad = {"tuple": (state, None), "none": None, "dict": state._asdict(), "out": state[:3]}[mistake]
    assert_clear(raises(trk.step, bad, np.zeros((8, 8, 3), np.uint8)), "TrackerState")


@st.composite
def any_box(draw):
    """Anything but 4 real numbers: None, scalars, strings, wrong lengths, nested, complex, booleans,
    mappings, None inside a list."""
    n = draw(st.integers(0, 7).filter(lambda n: n != 4))
    num = st.floats(allow_nan=True, allow_infinity=True) | st.integers(-10**6, 10**6)
    kind = draw(st.sampled_from(["none", "scalar", "str", "short", "short", "array", "complex", "bool",
                                 "dict", "none_inside", "str_inside", "nested"]))
    if kind == "none":
        return None
    if kind == "scalar":
        return draw(num)
    if kind == "str":
        return draw(st.sampled_from(["50,46,25,62", "50 46 25 62", "", "x"]))
    if kind == "short":
        return draw(st.sampled_from([list, tuple]))(draw(st.lists(num, min_size=n, max_size=n)))
    if kind == "array":
        return np.zeros(draw(st.sampled_from([(), (3,), (5,), (2, 3), (1, 5), (0,)])), draw(st.sampled_from(DTYPES[:9])))
    if kind == "complex":
        return [1 + 2j, 2, 3, 4]
    if kind == "bool":
        return (True, False, True, True)
    if kind == "dict":
        return {"x": 1, "y": 2, "w": 3, "h": 4}
    if kind == "none_inside":
        return [1.0, 2.0, None, 4.0]
    if kind == "str_inside":
        return [1, 2, "3", 4]
    return [1, [2, 3], 4]


@fuzz(CHECK_EXAMPLES)
@given(box=any_box(), hw=st.tuples(st.integers(8, 4000), st.integers(8, 4000)))
def test_anything_but_four_numbers_is_refused_saying_what_it_got(box, hw):
    err = raises(check_box, box, hw)
    assert_clear(err, "4 numbers")
    got = str(err).split(" got ", 1)[1]
    assert got and (type(box).__name__ in got or got == "None"), str(err)


def box_problems(box, hw):
    """Oracle for 4 real numbers: the problems (message keywords) check_box must report; empty: valid."""
    b = np.asarray(box, np.float64)
    if not np.all(np.isfinite(b)):
        return ["non-finite"]
    if np.any(np.abs(b) > F32_MAX):
        return ["float32"]
    x, y, w, h = (float(v) for v in b.astype(np.float32))
    found = []
    if w <= 0 or h <= 0:
        found.append("width and height")
    H, W = hw
    if x >= W or y >= H or x + w <= 0 or y + h <= 0:
        found.append("outside")
    return found


extreme = st.floats(allow_nan=True, allow_infinity=True, width=64)
coords = st.floats(-200, 200) | st.integers(-200, 200) | extreme


@fuzz(CHECK_EXAMPLES)
@given(box=st.tuples(coords, coords, coords, coords), hw=st.tuples(st.integers(8, 300), st.integers(8, 300)),
       as_type=st.sampled_from(["tuple", "list", "f64", "f32", "i64", "jax"]))
def test_four_numbers_are_checked_against_the_frame(box, hw, as_type):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if as_type == "i64" or as_type == "jax":
            assume(all(math.isfinite(v) and abs(v) < 2**31 for v in box))
            box = tuple(float(int(v)) for v in box)
        make = {"tuple": tuple, "list": list, "f64": np.array, "f32": lambda b: np.array(b, np.float32),
                "i64": lambda b: np.array(b, np.int64), "jax": lambda b: _jnp().asarray(np.array(b, np.float32))}
        value = make[as_type](box)
        if as_type == "f32":
            box = tuple(float(v) for v in value)
    problems = box_problems(box, hw)
    if problems:
        assert_clear(raises(check_box, value, hw), *problems)
        return
    got = check_box(value, hw)
    assert got.dtype == np.float32 and got.shape == (4,)
    np.testing.assert_array_equal(got, np.asarray(box, np.float32))


@fuzz(CHECK_EXAMPLES)
@given(key=st.one_of(st.none(), st.integers(0, 2**31 - 1), st.just("seed"), st.floats(),
                     st.sampled_from([np.zeros(3, np.uint32), np.zeros(2, np.float32), (1, 2)])))
def test_init_key(stepped, key):
    trk, _ = stepped["staple"]
    f = np.zeros((8, 8, 3), np.uint8)
    if key is None or isinstance(key, int):
        trk.init(f, (1, 1, 4, 4), key=key)
    else:
        assert_clear(raises(trk.init, f, (1, 1, 4, 4), key=key), "key")


# ---------------------------------------------------------------------------------------------------
# tracking: a small fixed set of frame sizes, everything else random

FRAME_KINDS = ["noise", "constant", "black", "white", "shift", "shift", "texture", "half", "target"]
BAD_FRAMES = {                     # an injected bad frame: (make it from a good one, message keywords)
    "float": (lambda f: f.astype(np.float32) / 255, ("dtype",)),
    "bool": (lambda f: f > 127, ("dtype",)),
    "grey": (lambda f: f[..., 0], ("greyscale",)),
    "rgba": (lambda f: np.concatenate([f, f[..., :1]], -1), ("rgba",)),
    "one_channel": (lambda f: f[..., :1], ("channels",)),
    "bigger": (lambda f: np.pad(f, ((0, 1), (0, 2), (0, 0))), ("size",)),
    "list": (lambda f: f.tolist(), ("list",)),
    "none": (lambda f: None, ("none",)),
}


def texture(rng, hw):
    """Smooth random texture: a coarse random image enlarged (blocky blobs)."""
    H, W = hw
    k = int(rng.integers(2, 6))
    small = rng.integers(0, 256, (H // k + 1, W // k + 1, 3)).astype(np.uint8)
    return np.kron(small, np.ones((k, k, 1), np.uint8))[:H, :W]


def make_frames(seed, hw, kinds, box):
    rng = np.random.default_rng(seed)
    H, W = hw
    first = texture(rng, hw)
    frames = [first]
    for kind in kinds:
        if kind == "noise":
            f = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
        elif kind in ("constant", "black", "white"):
            v = {"black": 0, "white": 255}.get(kind, int(rng.integers(0, 256)))
            f = np.full((H, W, 3), v, np.uint8)
        elif kind == "shift":
            f = np.roll(frames[-1], (int(rng.integers(-3, 4)), int(rng.integers(-3, 4))), axis=(0, 1))
        elif kind == "texture":
            f = texture(rng, hw)
        elif kind == "half":
            f = frames[-1].copy()
            f[: H // 2] = int(rng.integers(0, 256))
        else:                                         # the first frame with a bright block moved around
            f = first.copy()
            y, x = int(rng.integers(0, H)), int(rng.integers(0, W))
            f[y:y + max(1, H // 4), x:x + max(1, W // 4)] = 255
        frames.append(np.ascontiguousarray(f))
    return frames


def _box_in(draw, hw, category):
    H, W = hw
    pos = lambda lo, hi: draw(st.floats(lo, hi, allow_nan=False))   # noqa: E731
    if category == "inside":
        w, h = pos(1, W), pos(1, H)
        return pos(0, W - w), pos(0, H - h), w, h
    if category == "tiny":                             # sub-pixel boxes anywhere on the frame
        w, h = pos(1e-6, 1), pos(1e-6, 1)
        return pos(-w / 2, W - w), pos(-h / 2, H - h), w, h
    if category == "straddle":                         # crossing a border, overlapping by as little as 0.01 px
        w, h = pos(1, 3 * W), pos(1, 3 * H)
        return pos(-w + 0.01, W - 0.01), pos(-h + 0.01, H - 0.01), w, h
    if category == "large":                            # larger than the frame, up to 100x
        w, h = pos(W, 100 * W), pos(H, 100 * H)
        return pos(-w + 1, W - 1), pos(-h + 1, H - 1), w, h
    if category == "huge":                             # absurd sizes that are still finite in float32
        w, h = pos(1e3, 1e30), pos(1e3, 1e30)
        return -w / 2, -h / 2, w, h
    if category == "outside":                          # must be refused
        w, h = pos(0.5, 2 * W), pos(0.5, 2 * H)
        side = draw(st.sampled_from("lrtb"))
        x = {"l": -w - pos(0, 50), "r": W + pos(0, 50)}.get(side, pos(0, W - 1))
        y = {"t": -h - pos(0, 50), "b": H + pos(0, 50)}.get(side, pos(0, H - 1))
        return x, y, w, h
    return pos(0, W - 2), pos(0, H - 2), draw(st.sampled_from([0.0, -1.0, math.nan])), 1.0   # "degenerate"


BOX_CATEGORIES = ["inside", "inside", "tiny", "straddle", "straddle", "large", "huge", "outside", "degenerate"]


@st.composite
def sequences(draw, sizes, categories=BOX_CATEGORIES, bucket0=False):
    """(frame_hw, box, frame kinds, seed, injected bad frames {index: kind}, key, frame holders)."""
    hw = draw(st.sampled_from(sizes))
    category = draw(st.sampled_from(categories))
    box = _box_in(draw, hw, category)
    if bucket0:            # keep the shipped presets in aspect bucket 0 (one compile): h / w within 2^(1/8)
        x, y, w, _ = box
        box = (x, y, w, w * draw(st.floats(0.93, 1.07)))
    kinds = draw(st.lists(st.sampled_from(FRAME_KINDS), min_size=1, max_size=6))
    bad = draw(st.dictionaries(st.integers(1, len(kinds)), st.sampled_from(sorted(BAD_FRAMES)), max_size=2))
    holders = draw(st.lists(st.sampled_from(sorted(HOLDERS)), min_size=len(kinds) + 1, max_size=len(kinds) + 1))
    return hw, box, kinds, draw(st.integers(0, 2**31 - 1)), bad, draw(st.integers(0, 2**16)), holders


def _view(f):
    """The same pixels as a non-contiguous view into a larger array."""
    big = np.zeros((f.shape[0] + 2, f.shape[1] + 3) + f.shape[2:], f.dtype)
    big[1:-1, 2:-1] = f
    return big[1:-1, 2:-1]


# how a valid frame is held: all of these are uint8[H, W, 3] and share one compiled program
HOLDERS = {"numpy": lambda f: f, "view": _view, "fortran": np.asfortranarray,
           "jax": lambda f: _jnp().asarray(f)}


def run_tracker(trk, hw, box, kinds, seed, bad, key, holders):
    """init + step over the sequence, checking each answer; bad frames are refused and skipped."""
    frames = [HOLDERS[h](f) for h, f in zip(holders, make_frames(seed, hw, kinds, box))]
    problems = box_problems(box, hw)
    if problems:
        assert_clear(raises(trk.init, frames[0], box, key=key), *problems)
        return None
    state = trk.init(frames[0], box, key=key)
    boxes = []
    unmoved = True
    for t, f in enumerate(frames[1:], start=1):
        if t in bad:
            make, keywords = BAD_FRAMES[bad[t]]
            assert_clear(raises(trk.step, state, make(np.asarray(f))), *keywords)
        state, out = trk.step(state, f)
        unmoved = unmoved and not bool(out.usable)
        assert_tracked_box(out.box_xywh, hw, f"frame {t} ({kinds[t - 1]})", unmoved)
        boxes.append(np.asarray(out.box_xywh))
    return frames, np.array(boxes)


@pytest.mark.parametrize("name", sorted(CONFIGS))
@fuzz(TRACK_EXAMPLES)
@given(seq=sequences(FRAME_SIZES))
def test_tracker_boxes_stay_finite_and_on_the_frame(name, seq):
    hw, box, kinds, seed, bad, key, holders = seq
    got = run_tracker(js.make_tracker(CONFIGS[name]), hw, box, kinds, seed, bad, key, holders)
    if got is not None:            # `track` gives the same boxes (row 0: the box given)
        frames, boxes = got
        rows = js.track(CONFIGS[name], frames, box, key=key)
        np.testing.assert_allclose(rows[1:], boxes, atol=1e-3)


CV_FORMATS = {"bgr": lambda f: np.ascontiguousarray(f[..., ::-1]), "grey": lambda f: f[..., 1].copy(),
              "grey1": lambda f: f[..., 1:2].copy(), "bgra": lambda f: np.concatenate([f[..., ::-1], f[..., :1]], -1)}


@pytest.mark.parametrize("name", sorted(CONFIGS))
@fuzz(TRACK_EXAMPLES)
@given(seq=sequences(FRAME_SIZES), formats=st.lists(st.sampled_from(sorted(CV_FORMATS)), min_size=7, max_size=7))
def test_cv_tracker_with_mixed_frame_formats(name, seq, formats):
    hw, box, kinds, seed, _, _, holders = seq
    frames = make_frames(seed, hw, kinds, box)
    cvt = js.CvTracker(CONFIGS[name])
    problems = box_problems(box, hw)
    first = HOLDERS[holders[0]](CV_FORMATS[formats[0]](frames[0]))
    if problems:
        assert_clear(raises(cvt.init, first, box), *problems)
        return
    assert cvt.init(first, box)
    unmoved = True
    for t, f in enumerate(frames[1:], start=1):
        ok, b = cvt.update(HOLDERS[holders[t]](CV_FORMATS[formats[t]](f)))
        assert isinstance(ok, bool) and isinstance(b, tuple) and all(isinstance(v, int) for v in b)
        unmoved = unmoved and not bool(cvt.last_output.usable)
        assert_tracked_box(cvt.last_box_xywh, hw, f"frame {t} ({formats[t]}, {kinds[t - 1]})", unmoved)


@pytest.mark.parametrize("name", sorted(PRESETS))
@fuzz(max(2, TRACK_EXAMPLES // 2))
@given(seq=sequences([PRESET_FRAME], categories=["inside", "tiny", "straddle", "large"], bucket0=True))
def test_shipped_presets(name, seq):
    """The presets as shipped (bucketed geometry, 150^2 patch): one frame size, one aspect bucket."""
    hw, box, kinds, seed, bad, key, holders = seq
    run_tracker(js.make_tracker(PRESETS[name]), hw, box, kinds, seed, bad, key, holders)


def test_thin_box_keeps_at_least_one_pixel():
    """The reproducer the fuzzer found: a 1x16 box on an 8x8 frame; Staple's scale bounds give
    max_scale_factor = 1.02^-36 = 0.49, so round(1 * 0.49) = 0 and every box has w = 0."""
    trk = js.make_tracker(CONFIGS["staple"])
    f = np.random.default_rng(0).integers(0, 256, (8, 8, 3), dtype=np.uint8)
    state, out = trk.step(trk.init(f, (0, 0, 1, 16)), f)
    assert float(out.box_xywh[2]) >= 1, np.asarray(out.box_xywh).tolist()


def test_sliver_box_stays_on_a_blank_frame():
    """The reproducer the fuzzer found: a 41x42.28 box reaching 0.03 px into a 34x21 frame at the top;
    its height rounds to 42 about the same centre, and a constant frame keeps it there: y + h < 0."""
    trk = js.make_tracker(CONFIGS["staple"])
    f = np.random.default_rng(0).integers(0, 256, (21, 34, 3), dtype=np.uint8)
    state, out = trk.step(trk.init(f, (0.0, -42.25, 41.0, 42.28125)), np.full_like(f, 7))
    x, y, w, h = np.asarray(out.box_xywh).tolist()
    assert y + h > 0, (x, y, w, h)
