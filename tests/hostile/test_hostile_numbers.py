"""Numbers outside their type, and the CLI's own messages (one line, nothing printed before an error).

One check per field, made when a value is made (`core.config.check_field`, from StapleConfig's
__post_init__, so dataclasses.replace, the presets, `sweep --set`, `evaluate(config_overrides=)` and the
TraX server's --set all meet it; `parse_field` reads --set text): an int32 count must fit int32 and its
domain, a traced f32 number must be finite AS FLOAT32, a static size must be a sane integer, a switch a
bool, each refusal naming the field, the value and the allowed range. The dtype of each traced number is
read off TrackerParams' annotations (`PARAM_LEAVES`), the one table `params()` casts with.

The CLI rows (tests/hostile/_hostile.py's Case table) run `jaxstaple sweep` against _hostile's tiny tree;
none tracks: a refusal comes before any work, and a value that passes is shown passing by a run that
then stops at an OUT another run holds. The library tests compile nothing either (`js.track` with a
preset name runs against a stub tracker).
"""
from __future__ import annotations

import dataclasses
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from _hostile import Case, case_ids, held_out, no_out, run_case, tree, write_tree

import jaxstaple
from jaxstaple import api, configs
from jaxstaple.cli import streams
from jaxstaple.core import config as cfgmod
from jaxstaple.core.config import FIELD_KINDS, PARAM_LEAVES, StapleConfig, TrackerParams, check_field, parse_field
from jaxstaple.io.errors import UserError
from jaxstaple.io.validation import check_box
from jaxstaple.run import compilation_cache
from jaxstaple.run import evaluation as runner
from jaxstaple.run import sweep as sw
from jaxstaple.run.options import RunOptions

I32_MAX = 2**31 - 1
F32_MAX = float(np.finfo(np.float32).max)      # 3.4028235e+38


@pytest.fixture(autouse=True)
def _no_persistent_cache(monkeypatch):
    monkeypatch.setenv("JAXSTAPLE_CACHE_DIR", "")      # the CLI must not write the user's JAX cache


def sweep(*sets, tracker="ours_plus", extra=()):
    """`jaxstaple sweep` argv (ours_plus: every int32 count acts there, so none is refused as unused)."""
    argv = ["sweep", "{root}", "--out", "{out}", "--tracker", tracker, "--no-progress", *extra]
    for s in sets:
        argv += ["--set", s]
    return argv


INT32 = ("template_interval", "redetect_min_unreliable", "redetect_max_coast", "history_reset_after")

CASES = [
    # --- the cases
    # before (e4c19d0): OverflowError traceback from .params() after the plan line, exit 1
    Case("sweep-template-interval-2^40", sweep("template_interval=1099511627776"),
         says=r"--set template_interval=1099511627776: template_interval must be >= 1 and <= 2147483647 \(int32\)",
         setup=tree(), check=no_out),
    # before (e4c19d0): OverflowError traceback, exit 1
    Case("sweep-redetect-max-coast-3e9", sweep("redetect_max_coast=3000000000"),
         says=r"redetect_max_coast must be >= 0 and <= 2147483647 \(int32\), got 3000000000", setup=tree(), check=no_out),
    Case("sweep-redetect-max-coast-3e9-as-float-text", sweep("redetect_max_coast=3e9"),
         says=r"redetect_max_coast: '3e9' is not an integer", setup=tree(), check=no_out),
    # before (e4c19d0): passed the finite check, ran as inf, scored and labelled 1e+308
    Case("sweep-lambda-apce-1e308", sweep("lambda_apce=1e308"),
         says=r"lambda_apce=1e\+308: lambda_apce must be >= 0.0 and <= 3.4028235e\+38 .*float32", setup=tree(),
         check=no_out),
    # before (e4c19d0): passed, ran as inf, the run was scored and labelled `1e+39`
    Case("sweep-lambda-1e39", sweep("lambda_=1e39"), says=r"lambda_ must be > 0.0 and <= 3.4028235e\+38 .*float32",
         setup=tree(), check=no_out),
    # before (e4c19d0): the plan line 'sweep ours: 1,000 settings x 2 sequences = 2,000 jobs', then the error
    Case("sweep-plan-line-not-before-its-error", sweep("lambda_apce=0.2,0.3", extra=("--yes",)),
         says=r"^jaxstaple: error: another jaxstaple eval", setup=held_out),
    # --- every int32 count at 2**31, and at its largest value (passes: the run stops at the held OUT)
    *[Case(f"sweep-{name}-2^31", sweep(f"{name}=2147483648"), says=fr"{name} must be .*<= 2147483647 \(int32\)",
           setup=tree(), check=no_out) for name in INT32],
    *[Case(f"sweep-{name}-int32-max-passes", sweep(f"{name}={I32_MAX}"), says=r"another jaxstaple eval",
           setup=held_out) for name in INT32],
    # --- counts below their domain
    Case("sweep-history-reset-negative", sweep("history_reset_after=-1"), says=r"history_reset_after must be >= 0",
         setup=tree()),
    Case("sweep-max-coast-negative", sweep("redetect_max_coast=-1"), says=r"redetect_max_coast must be >= 0",
         setup=tree()),
    Case("sweep-min-unreliable-zero", sweep("redetect_min_unreliable=0"), says=r"redetect_min_unreliable must be >= 1",
         setup=tree()),
    Case("sweep-template-interval-minus-2^31", sweep("template_interval=-2147483649"),
         says=r"template_interval must be >= 1", setup=tree()),
    # --- f32 numbers past float32's largest (3.5e38) and at it (passes)
    Case("sweep-lambda-f-3.5e38", sweep("lambda_f=3.5e38"), says=r"lambda_f must be .*float32", setup=tree()),
    Case("sweep-spiral-b-3.5e38", sweep("mfo_spiral_b=3.5e38"),
         says=r"mfo_spiral_b must be within \[-3.4028235e\+38, 3.4028235e\+38\]", setup=tree()),
    Case("sweep-accept-margin-minus-3.5e38", sweep("redetect_accept_margin=-3.5e38"),
         says=r"redetect_accept_margin must be within", setup=tree()),
    Case("sweep-merge-factor-3.5e38", sweep("merge_factor=3.5e38"), says=r"merge_factor must lie in \[0, 1\]",
         setup=tree()),
    Case("sweep-lambda-f-3.4e38-passes", sweep("lambda_f=3.4e38"), says=r"another jaxstaple eval", setup=held_out),
    # --- values that round to another value in float32
    Case("sweep-lambda-underflows-to-zero", sweep("lambda_=1e-50"), says=r"lambda_ must be > 0.0, got 1e-50 \(0.0 as float32\)",
         setup=tree()),
    Case("sweep-scale-step-rounds-to-one", sweep("scale_step=1.00000001"), says=r"scale_step must be > 1.0.*1.0 as float32",
         setup=tree()),
    # --- text that is no number of the field's type
    Case("sweep-NaN-capital", sweep("lambda_apce=NaN"), says=r"lambda_apce: NaN is not a setting", setup=tree()),
    Case("sweep-Infinity", sweep("lambda_apce=Infinity"), says=r"Infinity is not a setting", setup=tree()),
    Case("sweep-plus-inf", sweep("lambda_f=+inf"), says=r"\+inf is not a setting", setup=tree()),
    Case("sweep-1e", sweep("lambda_apce=1e"), says=r"lambda_apce: '1e' is not a number", setup=tree()),
    Case("sweep-hex-float", sweep("lambda_apce=0x10"), says=r"'0x10' is not a number", setup=tree()),
    Case("sweep-hex-int", sweep("template_interval=0x10"), says=r"template_interval: '0x10' is not an integer",
         setup=tree()),
    Case("sweep-int-1e3", sweep("template_interval=1e3"), says=r"'1e3' is not an integer", setup=tree()),
    Case("sweep-int-4.0", sweep("template_interval=4.0"), says=r"'4\.0' is not an integer", setup=tree()),
    Case("sweep-underscores", sweep("template_interval=1_000"), says=r"'1_000' is not an integer", setup=tree()),
    Case("sweep-bool-for-number", sweep("lambda_apce=True"), says=r"'True' is not a number", setup=tree()),
    Case("sweep-bool-for-count", sweep("template_interval=true"), says=r"'true' is not an integer", setup=tree()),
    Case("sweep-fullwidth-digits", sweep("template_interval=\uff14"), says=r"is not an integer", setup=tree()),
    Case("sweep-huge-int-text", sweep("history_reset_after=" + "9" * 400),
         says=r"history_reset_after must be >= 0 and <= 2147483647 \(int32\), got 9{40}\.\.\.9{12} \(400 characters\)",
         setup=tree()),
    Case("sweep-huge-float-text", sweep("lambda_apce=1" + "0" * 400),
         says=r"lambda_apce: 1000.*\(401 characters\) overflows to inf .*float32", setup=tree()),
    # --- every subcommand's usage error: one line, exit 2
    Case("usage-no-command", [], says=r"^jaxstaple: error: the following arguments are required: command"),
    Case("usage-unknown-command", ["trak"], says=r"invalid choice: 'trak'"),
    Case("usage-track-no-box", ["track", "x"], says=r"required: --box \(see `jaxstaple track -h`\)"),
    Case("usage-track-box-no-value", ["track", "x", "--box"], says=r"argument --box: expected one argument"),
    Case("usage-demo-frames-letters", ["demo", "--frames", "x"], says=r"argument --frames"),
    Case("usage-eval-no-out", ["eval", "r"], says=r"^jaxstaple eval: error: .*required: --out"),
    Case("usage-report-no-root", ["report", "o"], says=r"required: --root"),
    # before (abf1351, the hostile round's F-203): both taken, the last one silently winning
    Case("usage-report-one-and-zero-based", ["report", "o", "--root", "r", "--one-based", "--zero-based"],
         says=r"argument --zero-based: not allowed with argument --one-based"),
    # before (abf1351, the hostile round's F-395): a MemoryError traceback (210 TiB of frames), exit 1
    Case("usage-demo-frames-huge", ["demo", "--frames", "1000000000", "--out", "o"],
         says=r"--frames must be at most 5,000 .*got 1,000,000,000"),
    Case("usage-report-protocol", ["report", "o", "--root", "r", "--protocol", "x"], says=r"argument --protocol"),
    Case("usage-sweep-no-set", ["sweep", "r"], says=r"required: --set, --out"),
    Case("usage-sweep-unknown-flag", ["sweep", "r", "--out", "o", "--set", "a=1", "--bogus"],
         says=r"unrecognized arguments: --bogus"),
    Case("usage-show-tiles-letters", ["show", "o", "--root", "r", "--seq", "s", "--tiles", "x"], says=r"argument --tiles"),
    Case("usage-export-no-to", ["export", "o", "--root", "r"], says=r"required: --to"),
    Case("usage-export-bad-target", ["export", "o", "--root", "r", "--to", "nope"], says=r"argument --to: invalid choice"),
]


@pytest.mark.parametrize("case", CASES, ids=case_ids(CASES))
def test_hostile_numbers(case, tmp_path):
    run_case(case, tmp_path)


# ----------------------------------------------------------------------------- the library: StapleConfig

def test_int32_count_is_refused_when_the_config_is_made():
    # before (e4c19d0): StapleConfig(template_interval=2**40) was made; .params() raised OverflowError
    with pytest.raises(ValueError, match=r"^template_interval must be >= 1 and <= 2147483647 \(int32\), "
                                         r"got 1099511627776$"):
        StapleConfig(template_interval=1099511627776)
    with pytest.raises(ValueError, match=r"redetect_max_coast .*got 3000000000"):
        dataclasses.replace(configs.ours(), redetect_max_coast=3_000_000_000)
    for name in INT32:
        with pytest.raises(ValueError, match=fr"^{name} must be .*\(int32\), got 2147483648$"):
            StapleConfig(**{name: 2**31})
        assert StapleConfig(**{name: I32_MAX}).params()._asdict()[name] == I32_MAX   # the largest int32 is kept


@pytest.mark.parametrize("field, value", [("lambda_apce", 1e308), ("lambda_", 1e39), ("lambda_f", 3.5e38),
                                          ("mfo_spiral_b", -3.5e38), ("inner_padding", 10**400)])
def test_f32_numbers_must_be_finite_as_float32(field, value):
    # before (e4c19d0): lambda_apce=1e308 and lambda_=1e39 passed the finite check and ran as inf
    with pytest.raises(ValueError, match=fr"^{field} must be .*float32, where it is inf\), got "):
        StapleConfig(**{field: value})


def test_values_are_checked_as_float32_sees_them():
    with pytest.raises(ValueError, match=r"lambda_ must be > 0.0, got 1e-50 \(0.0 as float32\)"):
        StapleConfig(lambda_=1e-50)
    cfg = StapleConfig(lambda_f=F32_MAX)          # float32's largest is a float32
    assert np.isfinite(cfg.params().lambda_f)


@pytest.mark.parametrize("field, value, words", [
    # before (e4c19d0): accepted; 'False' is a true string, so re-detection ran
    ("redetection", "False", r"redetection must be True or False, got 'False' \(str\)"),
    ("adaptive_fusion", 1, r"adaptive_fusion must be True or False"),
    # before (e4c19d0): accepted, the string cast to float32 at .params()
    ("lambda_f", "0.3", r"lambda_f must be a number, got '0.3' \(str\)"),
    ("lambda_apce", True, r"lambda_apce must be a number, got True \(bool\)"),
    # before (e4c19d0): accepted, then np.int32(True) = 1
    ("template_interval", True, r"template_interval must be an integer, got True \(bool\)"),
    # before (e4c19d0): accepted, then truncated to 2 by the int32 cast
    ("template_interval", 2.5, r"template_interval must be an integer, got 2.5 \(float\)"),
    ("history_reset_after", 4.0, r"history_reset_after must be an integer"),
    ("history_reset_after", -1, r"history_reset_after must be >= 0"),
    ("redetect_min_unreliable", 0, r"redetect_min_unreliable must be >= 1"),
    # before (e4c19d0): int(2.5) = 2 passed the size check
    ("n_bins", 2.5, r"n_bins must be an integer"),
    ("n_bins", 1000, r"n_bins must be >= 1 and <= 256, got 1000"),
    ("hog_cell_size", 0, r"hog_cell_size must be >= 1"),
    ("num_scales", 2**31 + 1, r"num_scales must be >= 1 and <= 255"),
    ("num_scales", 32, r"num_scales must be odd"),
    # before (e4c19d0): not checked (0 moths has no best moth)
    ("mfo_num_moths", 0, r"mfo_num_moths must be >= 1"),
    ("mfo_num_iters", 10**9, r"mfo_num_iters must be >= 1 and <= 10000"),
    ("template_cells", True, r"template_cells must be an integer"),
    # before (e4c19d0): not checked
    ("fixed_area", float("inf"), r"fixed_area must be finite"),
    ("fixed_area", -1.0, r"fixed_area must be > 0.0"),
    ("scale_model_max_area", float("nan"), r"scale_model_max_area must be finite"),
    ("scale_subwindow_taps", 0, r"scale_subwindow_taps must be >= 1"),
    ("subwindow_taps", 2.0, r"subwindow_taps must be an integer"),
    ("template_ano_gammas", (0.04, 0.1, 1e39, 0.75), r"template_ano_gammas must be within .*got 1e\+39 \(item 2 of"),
    ("template_ano_gammas", (0.04, 0.1, -45.0), r"template_ano_gammas must be a tuple of 4 numbers"),
    ("fusion_weight_bounds", (0.0, True), r"fusion_weight_bounds must be a number, got True \(bool\) \(item 1"),
    ("geometry", 3, r"geometry must be one of"),
    ("color_names_path", 3, r"color_names_path must be a path"),
])
def test_every_field_is_checked_by_its_kind(field, value, words):
    with pytest.raises(ValueError, match=words) as info:
        StapleConfig(**{field: value})
    assert "\n" not in str(info.value) and field in str(info.value)


def test_numpy_scalars_and_lists_keep_working():
    cfg = StapleConfig(template_interval=np.int64(3), lambda_f=np.float32(0.5), redetection=np.bool_(False),
                       template_ano_gammas=[0.04, 0.1, -45.0, 0.75])
    assert cfg.template_ano_gammas == (0.04, 0.1, -45.0, 0.75) and hash(cfg)     # the list stored as its tuple
    assert cfg.params().template_interval.dtype == np.int32


def test_presets_construct_unchanged_and_params_keep_their_dtypes():
    """The one dtype table is TrackerParams' annotations: the int32 counts are the four they were, the rest
    float32, the tuples f32[4] / f32[2] (so the lowered programs do not change)."""
    assert {n for n, leaf in PARAM_LEAVES.items() if leaf.dtype == np.int32} == set(INT32)
    assert {n: leaf.shape for n, leaf in PARAM_LEAVES.items() if leaf.shape} == {
        "template_ano_gammas": (4,), "fusion_weight_bounds": (2,)}
    for name in configs.PRESETS:
        cfg = configs.by_name(name)
        params = cfg.params()
        for field, value in params._asdict().items():
            leaf = PARAM_LEAVES[field]
            assert value.dtype == leaf.dtype and value.shape == leaf.shape, (name, field)
        assert StapleConfig.from_parts(cfg.static(), params).params()._asdict().keys() == params._asdict().keys()
        for f in dataclasses.fields(cfg):
            assert check_field(f.name, getattr(cfg, f.name)) == getattr(cfg, f.name)


def test_a_params_leaf_without_a_dtype_is_refused_at_import():
    """A new TrackerParams field must say its dtype (the table cannot drift from the cast)."""
    from typing import NamedTuple

    class Params(NamedTuple):
        a: cfgmod.F32
        b: np.ndarray

    with pytest.raises(TypeError, match=r"TrackerParams.b: annotate it F32, I32"):
        cfgmod._leaves(Params)
    assert set(FIELD_KINDS) == {f.name for f in dataclasses.fields(StapleConfig)}
    assert all(FIELD_KINDS[n] in ("f32", "i32", "f32[2]", "f32[4]") for n in TrackerParams._fields)


@pytest.mark.parametrize("field, text, expected", [
    ("template_interval", " 4 ", 4), ("lambda_", "1e-05", 1e-05), ("lambda_apce", ".5", 0.5), ("lambda_f", "+0.3", 0.3),
    ("redetection", "False", False), ("redetection", "TRUE", True), ("scale_subwindow_taps", "none", None),
    ("fusion_weight_bounds", "0.1,0.9", (0.1, 0.9)), ("fusion_weight_bounds", "(0.1, 0.9)", (0.1, 0.9)),
    ("geometry", "fixed", "fixed"), ("color_names_path", "", None), ("fixed_area", "4096", 4096.0),
])
def test_parse_field_reads_each_kind(field, text, expected):
    value = parse_field(field, text)
    assert value == expected and type(value) is type(expected)


@pytest.mark.parametrize("field, text, words", [
    ("template_interval", "0x10", r"^template_interval: '0x10' is not an integer$"),
    ("template_interval", "2147483648", r"^template_interval=2147483648: template_interval must be >= 1 and <= 2147483647"),
    ("lambda_", "1e39", r"^lambda_=1e\+39: lambda_ must be > 0.0 and <= 3.4028235e\+38"),
    ("lambda_", "1e", r"'1e' is not a number"), ("lambda_", "nan", r"NaN is not a setting"),
    ("lambda_", "-Infinity", r"-Infinity is not a setting"), ("redetection", "yes", r"'yes' is not true or false"),
    ("fusion_weight_bounds", "0.1", r"takes 2 numbers"), ("geometry", "round", r"geometry must be one of"),
    ("nosuch", "1", r"'nosuch' is no StapleConfig field"),
])
def test_parse_field_refuses_naming_the_field(field, text, words):
    with pytest.raises(ValueError, match=words):
        parse_field(field, text)


def test_library_runs_reach_the_same_check(tmp_path):
    root = write_tree(tmp_path / "data")
    with pytest.raises(UserError, match=r"template_interval=1099511627776: template_interval must be .*int32"):
        sw.sweep(root, "ours", {"template_interval": [2**40]}, tmp_path / "out")
    with pytest.raises(UserError, match=r"lambda_apce: 'True' is not a number"):
        sw.sweep(root, "ours", {"lambda_apce": [True]}, tmp_path / "out")
    with pytest.raises(ValueError, match=r"redetect_max_coast must be >= 0 and <= 2147483647 \(int32\)"):
        runner.evaluate(root, "ours", tmp_path / "out", RunOptions(config_overrides={"redetect_max_coast": 3 * 10**9}))
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- the library: API entries

def test_track_takes_a_preset_name(monkeypatch):
    # before (e4c19d0): js.track("staple", frames, box) was AttributeError: 'str' object has no attribute 'geometry'
    made = []

    class Stub:
        def init(self, frame, box, key=None):
            return "state"

        def step(self, state, frame):
            return state, type("Out", (), {"box_xywh": np.asarray([1, 2, 3, 4], np.float32)})()

    def make(config, geometry=None):
        made.append(config)
        return Stub()
    monkeypatch.setattr(api, "make_tracker", make)
    frames = np.zeros((3, 32, 32, 3), np.uint8)
    boxes = jaxstaple.track("staple", frames, (4, 4, 10, 10))
    assert made == [configs.staple()] and boxes.shape == (3, 4)
    jaxstaple.track("ours", frames, (4, 4, 10, 10))
    assert made[-1] == configs.ours()


def test_unknown_preset_and_non_configs_are_clear_value_errors():
    with pytest.raises(ValueError, match=r"unknown tracker 'stapel'; known: ours, ours_occlusion, ours_plus, staple"):
        jaxstaple.track("stapel", np.zeros((2, 32, 32, 3), np.uint8), (4, 4, 10, 10))
    with pytest.raises(ValueError, match=r"config must be a StapleConfig, a preset name \(ours, .*got dict"):
        jaxstaple.make_tracker({"lambda_": 1e-3})
    with pytest.raises(ValueError, match=r"StaticConfig has no numbers"):
        jaxstaple.make_tracker(configs.staple().static())
    assert jaxstaple.make_tracker("ours_plus").config == configs.ours_plus()
    assert jaxstaple.CvTracker("staple_mf")._config == configs.staple_mf()
    with pytest.raises(ValueError, match=r"unknown tracker 'x'"):
        jaxstaple.CvTracker("x")
    # before (abf1351, the hostile round's F-570): geometry='x' was taken; init failed with AttributeError:
    # 'str' object has no attribute 'norm_bg_hw'
    with pytest.raises(ValueError, match=r"geometry must be a jaxstaple\.core\.geometry\.Geometry .*got str"):
        jaxstaple.make_tracker(configs.staple(), geometry="x")


@pytest.mark.parametrize("box", [np.array([[1, 2], [30, 40]]), [[1, 2], [30, 40]], [[1, 2, 30, 40]],
                                 np.zeros((4, 1)) + 5])
def test_a_box_not_of_shape_4_is_refused(box):
    # before (e4c19d0): a 2x2 array was flattened and read as x, y, w, h
    with pytest.raises(ValueError, match=r"box must be 4 numbers \(x, y, w, h\) of shape \(4,\), got shape \("):
        check_box(box, (100, 100))


@pytest.mark.parametrize("entry", ["track", "init", "cv"])
def test_every_api_entry_refuses_a_2x2_box(entry):
    frame = np.zeros((32, 32, 3), np.uint8)
    box = np.array([[4, 4], [20, 20]], np.float32)
    with pytest.raises(ValueError, match=r"of shape \(4,\), got shape \(2, 2\)"):
        if entry == "track":
            jaxstaple.track("staple", frame[None].repeat(2, 0), box)
        elif entry == "init":
            jaxstaple.make_tracker("staple").init(frame, box)        # refused on the host, before any compile
        else:
            jaxstaple.CvTracker().init(frame, box)


# ----------------------------------------------------------------------------- messages: the compilation cache

@pytest.fixture
def cache_note(monkeypatch, tmp_path):
    """The CLI's cache notes pointed at a folder under a file (unwritable even for root); restored after."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("JAXSTAPLE_CACHE_DIR", str(blocker / "cache"))
    yield blocker / "cache"
    compilation_cache._NOTE.update(folder=None, problem=None, said=False)


def test_unwritable_cache_folder_is_one_line_at_the_first_compile(cache_note, capsys):
    # before (e4c19d0): JAX's two-line UserWarning ('Error reading persistent compilation cache entry ...'
    # and the '  warnings.warn(' source line) for every program compiled
    import jax
    compilation_cache.enable_compilation_cache(streams.cache_note)
    assert capsys.readouterr().err == ""                   # nothing before the command has run
    jax.jit(lambda x: x * 3 + 17)(np.float32(2.0))         # a program no other test compiles
    jax.jit(lambda x: x * 5 + 19)(np.float32(2.0))
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("jaxstaple: note: compiled programs are not cached ("), err
    assert str(cache_note) in err[0] and "Not a directory" in err[0]


def test_a_usage_error_under_an_unwritable_cache_is_only_the_error(cache_note, tmp_path):
    case = Case("cache-unwritable-usage-error", ["track", str(tmp_path / "none"), "--box", "1,2,3,4"],
                says=r"^jaxstaple: error: ")
    run_case(case, tmp_path)


def test_failing_cache_entries_are_one_line_once(tmp_path):
    """A cache that fails later (the disk fills): JAX warns per entry (two lines each); the CLI says one
    line, once. In a fresh interpreter: pytest records warnings with its own showwarning."""
    code = """if True:
        import warnings
        from jaxstaple.cli.streams import cache_note
        from jaxstaple.run import compilation_cache
        compilation_cache.enable_compilation_cache(cache_note)
        compilation_cache._NOTE.update(folder="/cache", problem=None, said=False)
        for name in ("jit_a", "jit_b"):
            warnings.warn(f"Error writing persistent compilation cache entry for '{name}': OSError: [Errno 28] No "
                          f"space left on device: '/cache/x'", stacklevel=1)
        warnings.warn("something else", stacklevel=1)
    """
    env = {**os.environ, "JAXSTAPLE_CACHE_DIR": str(tmp_path / "cache")}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    err = done.stderr.splitlines()
    assert err[0] == ("jaxstaple: note: the compilation cache in /cache failed (OSError: [Errno 28] No space left on "
                      "device: '/cache/x'): what it misses compiles again; set JAXSTAPLE_CACHE_DIR to a writable "
                      "folder, or to '' to turn the cache off"), done.stderr
    assert "UserWarning: something else" in err[1] and len(err) == 2, done.stderr   # others pass on unchanged


def test_bench_sweep_still_imports_the_cache_switch():
    src = (pathlib.Path(__file__).parents[2] / "experiments" / "bench_sweep.py").read_text()
    assert "from jaxstaple.run.compilation_cache import enable_compilation_cache" in src


def test_check_params_refuses_a_hand_built_params():
    from jaxstaple.core.config import check_params
    good = configs.ours_plus().params()
    check_params(good)
    with pytest.raises(ValueError, match=r"lambda_f must be finite, got inf"):
        check_params(good._replace(lambda_f=np.float32(np.inf)))
    with pytest.raises(ValueError, match=r"template_interval must be an integer, got 4.0"):
        check_params(good._replace(template_interval=np.float64(4.0)))
    with pytest.raises(ValueError, match=r"fusion_weight_bounds must have shape \(2,\)"):
        check_params(good._replace(fusion_weight_bounds=np.zeros(3, np.float32)))


def test_trax_set_reaches_the_field_check(capsys):
    # before (e4c19d0): the TraX session died at the first frame with "out of bounds for int32", no field named
    from jaxstaple.integrations import trax_server
    assert trax_server.main(["--tracker", "staple", "--set", "template_interval=1099511627776"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "template_interval must be >= 1 and <= 2147483647 (int32)" in err[0], err


def test_the_got10k_adapter_refuses_a_2x2_box():
    # before (this review): Got10kTracker.init flattened a 2x2 array into x, y, w, h, the path the box check
    # of the other entries refuses
    from jaxstaple.integrations.got10k import Got10kTracker
    with pytest.raises(ValueError, match=r"box must be \(x, y, w, h\), got \(2, 2\)"):
        Got10kTracker("staple").init(np.zeros((48, 64, 3), np.uint8), np.array([[1, 2], [30, 40]]))
