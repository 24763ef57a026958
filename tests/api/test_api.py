"""The public API contract: make_tracker/init/step/track, one compile, jit == eager, vmap == loop,
clear errors on bad input, the OpenCV-style wrapper and the CLI."""
import dataclasses
import functools

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _fixtures import SMALL_64 as SMALL
from _fixtures import SMALL_64_FIXED as FIXED  # one program for every box: the compile-once and vmap tests

import jaxstaple as js
from jaxstaple import cli
from jaxstaple.core import tracker as core
from jaxstaple.core.geometry import geometry_for
from jaxstaple.io.synthetic import make_sequence


@pytest.fixture(scope="module")
def trk():
    return js.make_tracker(js.configs.staple(**FIXED))


@pytest.fixture(scope="module")
def seqs():
    return (make_sequence(12, (96, 128), (20, 16), seed=11, speed=2.0),
            make_sequence(12, (96, 128), (14, 30), seed=12, speed=2.0))


@pytest.mark.e2e
def test_step_compiles_once_across_frames_and_box_shapes(trk, seqs):
    step = jax.jit(trk.step)
    for seq in seqs:                       # two sequences, different box sizes and aspect ratios
        state = trk.init(seq.frames[0], seq.boxes_xywh[0])
        for f in seq.frames[1:4]:
            state, out = step(state, f)
    assert step._cache_size() == 1
    for seq in seqs:                       # the library's own jitted step, called directly
        state = trk.init(seq.frames[0], seq.boxes_xywh[0])
        for f in seq.frames[1:4]:
            state, out = trk.step(state, f)
    assert trk._step_jit._cache_size() == 1
    assert trk._init_jit._cache_size() == 1


@pytest.mark.e2e
def test_jit_equals_eager(trk, seqs):
    seq = seqs[0]
    state = trk.init(seq.frames[0], seq.boxes_xywh[0])
    s_jit, o_jit = trk.step(state, seq.frames[1])
    with jax.disable_jit():
        s_eager, o_eager = core.step(trk.config, trk.geometry, state, jnp.asarray(seq.frames[1]))
    # same float32 program, op by op instead of fused: differences are rounding only (~1e-6 relative)
    np.testing.assert_allclose(o_jit.box_xywh, o_eager.box_xywh, atol=1e-3)
    np.testing.assert_allclose(np.abs(s_jit.cf_num_f), np.abs(s_eager.cf_num_f), rtol=1e-4, atol=1e-6)


def test_vmap_equals_loop(trk, seqs):
    states = [trk.init(s.frames[0], s.boxes_xywh[0]) for s in seqs]
    frames = np.stack([s.frames for s in seqs])                        # [B, T, H, W, 3]
    batched = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *states)
    vstep = jax.jit(jax.vmap(trk.step))
    loop_boxes, vmap_boxes = [], []
    for t in range(1, frames.shape[1]):
        batched, out = vstep(batched, frames[:, t])
        vmap_boxes.append(np.asarray(out.box_xywh))
        row = []
        for b in range(len(states)):
            states[b], o = trk.step(states[b], frames[b, t])
            row.append(np.asarray(o.box_xywh))
        loop_boxes.append(np.stack(row))
    # vmap changes only the batching of the same float32 ops: boxes agree to rounding
    np.testing.assert_allclose(np.stack(vmap_boxes), np.stack(loop_boxes), atol=1e-2)


def test_config_splits_into_static_fields_and_traced_numbers():
    import pickle

    from jaxstaple.core.config import STATIC_FIELDS, TRACED_FIELDS, StapleConfig, StaticConfig, TrackerParams
    names = [f.name for f in dataclasses.fields(StapleConfig)]
    assert sorted(STATIC_FIELDS + TRACED_FIELDS) == sorted(names) and not set(STATIC_FIELDS) & set(TRACED_FIELDS)
    cfg = js.configs.ours()
    static, params = cfg.static(), cfg.params()
    assert isinstance(static, StaticConfig) and isinstance(params, TrackerParams)
    assert [f.name for f in dataclasses.fields(StaticConfig)] == list(STATIC_FIELDS)
    assert not any(hasattr(static, n) for n in TRACED_FIELDS)          # numbers are read from params only
    assert static.scale_taps == cfg.scale_taps
    for name, value in zip(TRACED_FIELDS, params):
        assert value.dtype == (np.int32 if name in ("template_interval", "redetect_min_unreliable",
                                                    "redetect_max_coast", "history_reset_after") else np.float32), name
    assert params.template_ano_gammas.shape == (4,) and params.fusion_weight_bounds.shape == (2,)
    # numbers only: the same static part, hash and all; a switch or a size: another one
    assert dataclasses.replace(cfg, lambda_apce=0.35, learning_rate_cf=0.02).static() == static
    assert hash(dataclasses.replace(cfg, lambda_apce=0.35).static()) == hash(static)
    assert dataclasses.replace(cfg, num_scales=17).static() != static
    assert pickle.loads(pickle.dumps(static)) == static
    parts = dataclasses.replace(cfg, lambda_apce=0.375, template_interval=3)
    joined = StapleConfig.from_parts(parts.static(), parts.params())      # host values: float32 as Python floats
    assert (joined.lambda_apce, joined.template_interval, joined.lambda_f) == (0.375, 3, float(np.float32(0.3)))
    assert isinstance(joined.template_interval, int) and joined.template_ano_gammas == tuple(
        float(np.float32(g)) for g in cfg.template_ano_gammas)
    back = StapleConfig.from_parts(static, params)
    assert back.static() == static and back.params()._asdict().keys() == params._asdict().keys()
    assert all(np.array_equal(a, b) for a, b in zip(back.params(), params))


def test_configs_differing_only_in_numbers_share_one_program(trk, seqs):
    """The numbers of a config (config.params(): learning rates, lambdas, ...) are a traced argument of the
    jitted init and step; only config.static() keys the compiled program. Another learning rate, merge
    factor or lambda reuses it, its numbers reach the program, and the result is the one a program
    compiled with those numbers as constants gives, bit for bit (docs/design.md, "Static shapes, traced
    numbers")."""
    other = js.make_tracker(dataclasses.replace(trk.config, learning_rate_cf=0.2, merge_factor=0.6,
                                                lambda_f=0.9, scale_step=1.05))
    assert other.config.static() == trk.config.static() and other.config != trk.config
    seq = seqs[0]
    runs = {}
    for name, t in (("trk", trk), ("other", other)):
        state = t.init(seq.frames[0], seq.boxes_xywh[0])
        outs = []
        for f in seq.frames[1:8]:
            state, out = t.step(state, f)
            outs.append(out)
        runs[name] = outs
    assert other._step_jit is trk._step_jit and trk._step_jit._cache_size() == 1
    assert other._init_jit is trk._init_jit and trk._init_jit._cache_size() == 1
    boxes = {k: np.stack([np.asarray(o.box_xywh) for o in v]) for k, v in runs.items()}
    assert not np.array_equal(boxes["trk"], boxes["other"])
    # the numbers as compile-time constants (the whole StapleConfig static): the same boxes, bit for bit
    init = jax.jit(functools.partial(core.init, other.config, other.geometry))
    step = jax.jit(functools.partial(core.step, other.config, other.geometry))
    state = init(seq.frames[0], seq.boxes_xywh[0])
    for t, f in enumerate(seq.frames[1:8]):
        state, out = step(state, f)
        for field in out._fields:
            np.testing.assert_array_equal(np.asarray(getattr(out, field)), np.asarray(getattr(runs["other"][t], field)),
                                          err_msg=f"frame {t + 1}: {field}")


def test_a_static_config_needs_its_numbers(trk, seqs):
    seq = seqs[0]
    state = trk.init(seq.frames[0], seq.boxes_xywh[0])
    with pytest.raises(TypeError, match="pass params="):
        core.locate(trk.config.static(), trk.geometry, state, jnp.asarray(seq.frames[1]))
    located = jax.jit(functools.partial(core.locate, trk.config.static(), trk.geometry))(
        state, seq.frames[1], trk.config.params())
    constants = jax.jit(functools.partial(core.locate, trk.config, trk.geometry))(state, seq.frames[1])
    for field in ("center_yx", "apce", "fmax", "reliable", "response_peak"):
        np.testing.assert_array_equal(getattr(located, field), getattr(constants, field), err_msg=field)


def test_track_returns_one_box_per_frame(trk, seqs):
    seq = seqs[0]
    boxes = js.track(trk.config, seq.frames, seq.boxes_xywh[0])
    assert boxes.shape == (len(seq.frames), 4) and boxes.dtype == np.float32
    np.testing.assert_allclose(boxes[0], seq.boxes_xywh[0])


@pytest.mark.e2e
def test_exact_geometry_tracks(seqs):
    seq = seqs[1]
    boxes = js.track(js.configs.staple(geometry="exact", **SMALL), seq.frames, seq.boxes_xywh[0])
    assert np.all(np.isfinite(boxes))


@pytest.mark.e2e
def test_default_tracker_binds_the_geometry_of_its_first_box(seqs):
    trk = js.make_tracker(js.configs.staple(**SMALL))        # default geometry: "bucketed"
    assert trk.geometry is None
    with pytest.raises(RuntimeError, match="init first"):
        trk.active_geometry
    a, b = seqs                                               # 20x16 and 14x30 boxes: two aspect buckets
    state_a = trk.init(a.frames[0], a.boxes_xywh[0])
    assert trk.active_geometry == geometry_for(trk.config, a.boxes_xywh[0], a.frames[0].shape[:2])
    state_a, out = trk.step(state_a, a.frames[1])
    np.testing.assert_allclose(out.box_xywh, js.track(trk.config, a.frames[:2], a.boxes_xywh[0])[1], atol=1e-4)
    trk.init(b.frames[0], b.boxes_xywh[0])                   # rebinds to b's bucket
    with pytest.raises(ValueError, match="another geometry"):
        trk.step(state_a, a.frames[2])


@pytest.mark.parametrize("box, message", [
    ((10, 10, 0, 5), "width and height"),
    ((10, 10, 5, -1), "width and height"),
    ((np.nan, 10, 5, 5), "non-finite"),
    ((500, 10, 5, 5), "outside"),
    ((-50, -50, 10, 10), "outside"),
    ((1, 2, 3), "4 numbers"),
])
def test_bad_boxes(trk, seqs, box, message):
    with pytest.raises(ValueError, match=message):
        trk.init(seqs[0].frames[0], box)


@pytest.mark.parametrize("make, message", [
    (lambda f: f[..., 0], "greyscale"),
    (lambda f: np.concatenate([f, f[..., :1]], axis=-1), "RGBA"),
    (lambda f: f.astype(np.float32) / 255, "uint8"),
])
def test_bad_frames(trk, seqs, make, message):
    f = seqs[0].frames[0]
    with pytest.raises(ValueError, match=message):
        trk.init(make(f), (10, 10, 20, 20))
    state = trk.init(f, (10, 10, 20, 20))
    with pytest.raises(ValueError, match=message):
        trk.step(state, make(f))


def test_frame_of_another_size(trk, seqs):
    state = trk.init(seqs[0].frames[0], (10, 10, 20, 20))
    with pytest.raises(ValueError, match="size"):
        trk.step(state, np.zeros((64, 64, 3), np.uint8))
    with pytest.raises(ValueError, match="frame 2"):
        js.track(trk.config, [seqs[0].frames[0], seqs[0].frames[1], np.zeros((64, 64, 3), np.uint8)], (10, 10, 20, 20))
    with pytest.raises(ValueError, match="empty"):
        js.track(trk.config, [], (10, 10, 20, 20))


def test_cv_tracker_matches_track(seqs):
    seq = seqs[0]
    cfg = js.configs.staple(**SMALL)
    cvt = js.CvTracker(cfg)
    assert cvt.init(np.ascontiguousarray(seq.frames[0][..., ::-1]), tuple(seq.boxes_xywh[0]))
    got, floats = [], []
    for f in seq.frames[1:]:
        got.append(cvt.update(np.ascontiguousarray(f[..., ::-1])))
        floats.append(cvt.last_box_xywh)
    assert all(ok for ok, _ in got)
    assert all(isinstance(v, int) for _, b in got for v in b)        # OpenCV's Rect, as cv2.rectangle takes it
    ref = js.track(cfg, seq.frames, seq.boxes_xywh[0])
    np.testing.assert_allclose(np.array(floats), ref[1:], atol=1e-3)
    np.testing.assert_array_equal(np.array([b for _, b in got]), np.floor(ref[1:] + 0.5).astype(int))
    img = np.ascontiguousarray(seq.frames[1][..., ::-1])
    cv2.rectangle(img, got[0][1], (0, 255, 0), 2)                    # would raise on float coordinates


@pytest.fixture(scope="module")
def frame_folder(tmp_path_factory, seqs):
    folder = tmp_path_factory.mktemp("frames")
    for i, f in enumerate(seqs[0].frames):
        cv2.imwrite(str(folder / f"{i:04d}.png"), f[..., ::-1])
    return folder


@pytest.mark.e2e
def test_cli_track_writes_boxes_and_diagnostics(frame_folder, tmp_path, seqs, monkeypatch):
    monkeypatch.setenv("JAXSTAPLE_CACHE_DIR", "")
    out = tmp_path / "boxes.txt"
    diag = tmp_path / "diag.csv"
    b = ",".join(f"{v:.3f}" for v in seqs[0].boxes_xywh[0])
    rc = cli.main(["track", str(frame_folder), "--box", b, "--out", str(out), "--diagnostics", str(diag),
                   "--render", str(tmp_path / "r.png")])
    assert rc == 0
    boxes = np.loadtxt(out, delimiter=",")
    assert boxes.shape == (len(seqs[0].frames), 4)
    assert diag.read_text().splitlines()[0].startswith("frame,")
    assert (tmp_path / "r.png").stat().st_size > 1000


@pytest.mark.parametrize("argv, message", [
    (["track", "/no/such/video.mp4", "--box", "1,2,3,4"], "no such file"),
    (["track", "{folder}", "--box", "1,2,3"], "four numbers"),
    (["track", "{folder}", "--box", "1,2,0,4"], "width and height"),
    (["track", "{empty}", "--box", "1,2,3,4"], "no images"),
    (["track", "{notvideo}", "--box", "1,2,3,4"], "cannot read video"),
])
def test_cli_errors_are_one_line_exit_2(argv, message, frame_folder, tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    (tmp_path / "notvideo.mp4").write_bytes(b"not a video")
    argv = [a.format(folder=frame_folder, empty=tmp_path / "empty", notvideo=tmp_path / "notvideo.mp4") for a in argv]
    rc = cli.main(argv + ["--out", str(tmp_path / "b.txt")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and message in err and len(err.splitlines()) == 1


# ----------------------------------------------------------------------------- what was passed

@pytest.mark.parametrize("box, said", [
    (None, "got None"),
    (3.0, "got 1 value: float 3.0"),
    ("50 46 25 62", "got str '50 46 25 62'"),
    ({"x": 1}, "got dict"),
    ([1, 2, None, 4], "got list [1, 2, None, 4]"),
    ([1, 2, 3, 4, 5], "got 5 values: list [1, 2, 3, 4, 5]"),
])
def test_a_box_that_is_not_four_numbers_says_what_it_got(trk, seqs, box, said):
    with pytest.raises(ValueError, match="box must be 4 numbers") as err:
        trk.init(seqs[0].frames[0], box)
    assert said in str(err.value)


def test_a_python_list_frame_is_refused_naming_the_list_and_its_shape(trk, seqs):
    """The contract: frames are arrays (NumPy, JAX); a nested list is refused with its type and the
    shape and dtype np.asarray would give, not converted (it would be int64, not uint8)."""
    frame = seqs[0].frames[0]
    said = "got a Python list (np.asarray gives int64 with shape (96, 128, 3))"
    with pytest.raises(ValueError, match="must be an array") as err:
        trk.init(frame.tolist(), (10, 10, 20, 20))
    assert said in str(err.value)
    state = trk.init(frame, (10, 10, 20, 20))
    with pytest.raises(ValueError, match="must be an array") as err:
        trk.step(state, frame.tolist())
    assert said in str(err.value)
    with pytest.raises(ValueError, match="frame 1 must be an array") as err:
        js.track(trk.config, [frame, frame.tolist()], (10, 10, 20, 20))
    assert said in str(err.value)
    with pytest.raises(ValueError, match=r"frame is None.*VideoCapture"):
        js.CvTracker(trk.config).init(None, (10, 10, 20, 20))


def test_track_needs_a_time_axis(trk, seqs):
    with pytest.raises(ValueError, match=r"time first.*got shape \(96, 128, 3\); for one frame pass frames\[None\]"):
        js.track(trk.config, seqs[0].frames[0], (10, 10, 20, 20))
    with pytest.raises(ValueError, match="got None"):
        js.track(trk.config, None, (10, 10, 20, 20))


def test_step_says_when_it_gets_its_own_output_back(trk, seqs):
    frame = seqs[0].frames[0]
    both = trk.step(trk.init(frame, (10, 10, 20, 20)), frame)
    with pytest.raises(ValueError, match=r"got tuple.*state, out = tracker.step"):
        trk.step(both, frame)


def test_init_takes_an_int_seed_as_key(trk, seqs):
    frame = seqs[0].frames[0]
    a = trk.init(frame, (10, 10, 20, 20), key=7)
    b = trk.init(frame, (10, 10, 20, 20), key=jax.random.PRNGKey(7))
    np.testing.assert_array_equal(a.key, b.key)
    with pytest.raises(ValueError, match="key must be"):
        trk.init(frame, (10, 10, 20, 20), key="seven")


def test_a_box_beyond_float32_is_refused(trk, seqs):
    with pytest.raises(ValueError, match="float32"):
        trk.init(seqs[0].frames[0], (0, 0, 1e39, 10))
    with pytest.raises(ValueError, match="width and height"):
        trk.init(seqs[0].frames[0], (0, 0, 1e-50, 10))      # > 0 in float64, 0 as the tracker's float32


def test_cv_tracker_takes_one_channel_grey(seqs):
    f = seqs[0].frames[0]
    cvt = js.CvTracker(js.configs.staple(**FIXED))
    assert cvt.init(f[..., 1:2], (10, 10, 20, 20))
    ok, box = cvt.update(f[..., 1])
    assert np.all(np.isfinite(box))
