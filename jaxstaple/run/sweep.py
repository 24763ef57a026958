"""`jaxstaple sweep`: a grid of a tracker's numbers over a dataset, as lanes of one compiled program.

    jaxstaple sweep ROOT --set lambda_apce=0.2,0.3,0.4 --set lambda_f=0.3,0.5 --out OUT [--tracker ours]
                         [--sequences a,b,...] [--format F] [--batch-size N] [--workers N] [--shard]
                         [--procs N|auto] [--engine local|ray [--address ADDR]]

    summary = sweep("ROOT", "ours", {"lambda_apce": [0.2, 0.3, 0.4], "lambda_f": [0.3, 0.5]}, "OUT")

- The grid is the cartesian product of the `--set` values, in the order given (the last field varies
  fastest). Only the config's traced numbers can be set (`jaxstaple.core.config.TRACED_FIELDS`: learning
  rates, lambdas, merge factor, fusion delta, acceptance ratios, ...): a field that fixes shapes or
  code (num_scales, redetection, ...) is refused with a one-line error, since it would need a program of
  its own (run `jaxstaple eval` with that config instead).
- A field the preset does not use (`unused_reason`: lambda_apce in `staple`, which has no re-detection
  and learns on every frame whatever R says) is refused: every value would give the same boxes. Every
  setting is checked by the config's own checks (finite numbers, inside their ranges).
- Every value is checked as it is read (`core.config.parse_field`, the check StapleConfig makes: int32
  counts, numbers finite as float32, each field's range), naming the field, the value and the range.
- The job count (settings x sequences) is printed before any tracking (`on_plan`), once nothing can
  refuse the run any more (a refused sweep prints its one error line only); above
  `CONFIRM_JOBS` (1,000) jobs the run needs `yes=True` (`--yes`), and a grid of more than
  `MAX_SETTINGS` settings is refused outright.
- Every setting x sequence is one job of the lane scheduler (`batch.GeometryScheduler`), carrying its
  setting's `TrackerParams` (`batch.Job.params`). All settings share the preset's static config, so
  the whole grid runs in ONE compiled program per geometry (one per aspect bucket met with the
  default geometry), whatever the number of settings, plus the smaller programs its tail shrinks to
  (`batch.tail_widths`); `summary.sweep.traces` counts the traces.
- Results: OUT/<tracker>@<field>=<value>+<field>=<value>/<seq>.txt (e.g.
  `ours@lambda_apce=0.2+lambda_f=0.3/bag.txt`) and times/<seq>_time.txt, written by
  `scoring.results.write_result` exactly as `jaxstaple eval` writes OUT/<tracker>/ (the same box files as an
  eval of that setting), so `jaxstaple report OUT --root ROOT` ranks the settings side by side. Folder
  names use no comma (the list separator of `report --trackers` and `--compare`); values are written
  in Python's shortest form (0.2, 0.001, 1e-05); OUT/sweep.json lists every folder with its values.
- Resumable as eval: a rerun skips the setting x sequence pairs whose result file is complete
  (`results.is_done`); OUT is held for the run (`results.exclusive_out`); progress on stderr.
- Jobs run sequence by sequence, each sequence's settings one after the other, longest sequence first.
  With B lanes >= the number of settings, a sequence's settings start on the same call and step in
  lockstep; they then share one decoder (each frame is decoded once for all of them, `io.shared_frames.SharedFrames`).
- `RunOptions(procs=N)` (`--procs N|auto`) > 1: the setting x sequence jobs, in the same order, are spread over N
  worker processes pinned to their own cores (`procs.ProcsEngine`, as `jaxstaple eval --procs`):
  each job carries its setting's TrackerParams and result folder, each worker compiles one program
  per geometry before the clock starts (`compile_s`) and writes its result files itself (the same
  bytes as procs=1); every job decodes its own frames there. Default 1: everything in this process.
- `RunOptions(engine="ray")` (`--engine ray [--address ADDR]`): the same jobs, in the same order, on the actors of
  a Ray cluster (`ray_engine.RayEngine`, as `jaxstaple eval --engine ray`; procs > 1 is then
  the number of actors): each actor compiles one program per geometry, the driver writes the result
  files (the same bytes as the local engine).

Contract: `sweep` takes one checked `RunOptions` (`run.options`), checks the root and the grid (in the
order its docstring gives) and hands the setting x sequence jobs (`tasks.RunJob`s carrying each setting's
params and folder) to one engine (`engines.engine_for`), whose `on_end` calls fill the `RunSummary`.
"""
from __future__ import annotations

import concurrent.futures
import dataclasses
import itertools
import json
import pathlib
import sys
import time
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any, NamedTuple, cast

import numpy as np

from ..io.errors import UserError, one_line
from ..io.frames import FrameReader, canvas_for, first_frame_sizes, read_ahead_depth
from ..io.interrupts import check as check_interrupt
from ..io.progress import SequenceProgress
from ..io.shared_frames import SharedFrames
from ..scoring import results
from ..scoring.report import ReportOptions, report_or_error
from . import provenance
from .engines import LocalEngine, engine_for
from .options import RunOptions, check_root, check_root_outside_result_folders, load_selected
from .summary import RunSummary, SettingRun, SweepRun
from .tasks import Jobs, RunJob

if TYPE_CHECKING:
    from ..core.config import StapleConfig
    from ..datasets.sequence import Sequence
    from ..io.outputs import StrPath

# a `_USED_WHEN` rule: (whether the field acts with a config or its static part, words for the message)
_Rule = tuple[Callable[[Any], bool], str]

__all__ = ["sweep", "parse_settings", "grid", "setting_name", "Setting"]

TRACKER_SEP = "@"       # <tracker>@<settings>
# Above this many setting x sequence jobs a sweep needs --yes: on a CPU (50-150 frames/s, docs/batch.md)
# 1,000 jobs of an average UAV123 sequence (~900 frames) are 2-5 hours of tracking, the most a typed
# mistake (one value too many in each of four fields) should start unasked; the 31 dev sequences x
# 32 settings (992 jobs) still run without it.
CONFIRM_JOBS = 1000
# A grid larger than this is refused even with --yes: its folder names alone would flood OUT and the
# report (and building it takes as long as the user waits for the refusal).
MAX_SETTINGS = 100_000
FIELD_SEP = "+"         # <field>=<value>+<field>=<value>
MANIFEST = "sweep.json"


class Setting(NamedTuple):
    """One point of the grid: its result folder name, its values and the whole config."""

    name: str             # OUT/<name>/<seq>.txt
    values: dict[str, Any]    # {field: value}
    config: StapleConfig      # the preset with these values


# ----------------------------------------------------------------------------- the grid

def _field_kind(name: str) -> str:
    """The kind of a traced StapleConfig field ('f32' or 'i32': `core.config.FIELD_KINDS`, read off its
    TrackerParams leaf); UserError for an unknown, static or tuple field."""
    from ..core.config import FIELD_KINDS, STATIC_FIELDS, TRACED_FIELDS
    traced = ", ".join(f for f in TRACED_FIELDS if FIELD_KINDS[f] in ("f32", "i32"))
    if name in STATIC_FIELDS:
        raise UserError(f"--set {name}: a static field (it fixes array shapes or code paths, so each value "
                        f"needs a program of its own); a sweep sets only traced numbers: {traced}")
    if name not in TRACED_FIELDS:
        raise UserError(f"--set {name}: no such config field; a sweep sets the traced numbers: {traced}")
    kind = FIELD_KINDS[name]
    if kind not in ("f32", "i32"):
        raise UserError(f"--set {name}: the field holds a tuple ({kind}); a sweep sets one number per "
                        f"field: {traced}")
    return kind


def _parse_value(name: str, text: str) -> int | float:
    """The value of `text` for the traced field `name`, checked by the config's own field check
    (`core.config.parse_field`: its dtype's range and the field's domain, as StapleConfig checks it)."""
    from ..core.config import parse_field
    try:
        return parse_field(name, text)
    except ValueError as exc:
        raise UserError(f"--set {one_line(exc)}") from None


def _any_of(*switches: tuple[str, Any]) -> _Rule:
    """A `_USED_WHEN` rule: the field acts when any of the static `switches` (name, value that enables
    it; value None: any truthy value) holds; returns (rule, words for the message)."""
    def rule(config: Any) -> bool:
        return any((bool(getattr(config, n)) if v is None else getattr(config, n) != v) for n, v in switches)
    words = " or ".join(n if v is None else f"{n} != {v!r}" for n, v in switches)
    return rule, words


def _all_of(*switches: tuple[str, Any]) -> _Rule:
    """A `_USED_WHEN` rule: every one of `switches` ((name, wanted value)) holds."""
    def rule(config: Any) -> bool:
        return all(getattr(config, n) == v for n, v in switches)
    words = " and ".join(n if v is True else f"not {n}" if v is False else f"{n} == {v!r}" for n, v in switches)
    return rule, words


_REDETECTION = (("redetection", True),)
# When a traced number can change a box (read off jaxstaple.core.tracker); a field not listed always acts. The
# confidence R (lambda_apce, lambda_f) changes boxes only through re-detection, the learning rates while
# unreliable or the frozen scale: `staple` reports R and ignores it.
_R_ACTS = _any_of(("redetection", None), ("unreliable_update", "normal"), ("freeze_scale_while_unreliable", None))
_USED_WHEN = {
    **{name: _R_ACTS for name in ("lambda_apce", "lambda_f", "history_reset_after")},   # the last moves R's reference
    "fusion_delta": _all_of(("adaptive_fusion", True)),
    "learning_rate_scale": _all_of(("scale_adaptation", True)),
    "scale_sigma_factor": _all_of(("scale_adaptation", True)),
    "scale_step": _all_of(("scale_adaptation", True)),
    "degenerate_std": _all_of(("skip_degenerate_frames", True)),
    "unreliable_lr_factor": _all_of(("unreliable_update", "slow")),
    "mfo_velocity_factor": _all_of(*_REDETECTION, ("redetect_motion_prior", False)),
    "search_velocity_gain": _all_of(("motion_search", True)),
    "redetect_motion_radius": _all_of(*_REDETECTION, ("redetect_motion_gate", True)),
    **{name: _all_of(*_REDETECTION, ("redetect_motion_prior", True))
       for name in ("redetect_max_coast", "redetect_sigma_growth", "redetect_sigma_max_growth", "velocity_rate")},
    **{name: _all_of(*_REDETECTION)
       for name in ("mfo_spiral_b", "mfo_sigma_factor", "template_interval", "template_lr_stable", "redetect_accept_margin",
                    "redetect_min_ratio", "match_fitness_rate", "redetect_min_unreliable")},
}


def unused_reason(config: Any, name: str) -> str | None:
    """Why the traced field `name` cannot change a box of `config` (a StapleConfig or its static part),
    or None when it can (every field `_USED_WHEN` does not list)."""
    if name not in _USED_WHEN:
        return None
    rule, words = _USED_WHEN[name]
    return None if rule(config) else f"it acts only with {words}"


def parse_settings(items: dict | Iterable[str]) -> dict:
    """{field: [values]} from `--set FIELD=V1,V2,...` strings (or a dict of value lists, checked the same
    way). Values are read and checked by the config's own field parser (`core.config.parse_field`: an
    int32 count or a number finite as float32, inside the field's range). UserError, one line, for a
    static or unknown field, a field set twice, a value that does not parse or is out of range, or a
    repeated value."""
    if isinstance(items, dict):
        pairs = [(str(k), [str(v) for v in (vs if isinstance(vs, (list, tuple)) else [vs])]) for k, vs in items.items()]
    else:
        pairs = []
        for item in items:
            name, sep, joined = str(item).partition("=")
            if not sep or not name.strip() or not joined.strip():
                raise UserError(f"--set takes FIELD=V1,V2,... (e.g. lambda_apce=0.2,0.3), got {item!r}")
            pairs.append((name.strip(), [v for v in joined.split(",")]))
    if not pairs:
        raise UserError("no --set FIELD=V1,V2,...: nothing to sweep")
    settings: dict = {}
    for name, texts in pairs:
        _field_kind(name)
        if name in settings:
            raise UserError(f"--set {name} is given twice; list all its values in one --set")
        values = [_parse_value(name, t) for t in texts if t.strip()]
        if not values:
            raise UserError(f"--set {name}: no values")
        # as traced: two numbers one float32 (0.1 and 0.1000000001) track the same boxes in two folders
        as_traced = np.float32 if _field_kind(name) == "f32" else int
        if len({as_traced(v) for v in values}) != len(values):
            raise UserError(f"--set {name}: a value is repeated ({', '.join(_format(v) for v in values)}"
                            f"{'' if len(set(values)) != len(values) else ': equal as float32, as the tracker reads them'})")
        settings[name] = values
    return settings


def grid_size(settings: dict | Iterable[str]) -> int:
    """The number of settings of the grid ({field: [values]} or `--set` strings): the product of the
    value counts (computed before the grid is built)."""
    size = 1
    for values in parse_settings(settings).values():
        size *= len(values)
    return size


def _format(value: float) -> str:
    """Shortest text of a value: 0.2, 0.001, 1e-05, 4 (repr of a float: it reads back to the same float)."""
    return str(value) if isinstance(value, int) else repr(float(value))


def setting_name(tracker: str, values: dict) -> str:
    """The result folder of a setting: 'ours@lambda_apce=0.2+lambda_f=0.3'."""
    return tracker + TRACKER_SEP + FIELD_SEP.join(f"{k}={_format(v)}" for k, v in values.items())


def grid(tracker: str, settings: dict | Iterable[str], config_overrides: dict | None = None) -> list[Setting]:
    """Every point of the cartesian product of `settings` ({field: [values]} or `--set` strings) for the
    preset `tracker` (with `config_overrides`, any fields, applied first: they are not in the folder
    names, as with eval), in order (the last field varies fastest). UserError for an unknown preset, a
    field that cannot be swept, or a value the config refuses (naming the setting)."""
    from .. import configs
    settings = parse_settings(settings)
    try:
        base = configs.by_name(tracker)
    except ValueError as exc:
        raise UserError(f"{exc} (a sweep runs a jaxstaple preset)") from None
    if config_overrides:
        try:
            base = dataclasses.replace(base, **dict(config_overrides))
        except (TypeError, ValueError) as exc:
            raise UserError(f"config_overrides: {one_line(exc)}") from None
    for name in settings:
        why = unused_reason(base, name)
        if why is not None:
            raise UserError(f"--set {name}: the {tracker} preset does not use it ({why}): every value would "
                            f"give the same boxes")
    size = grid_size(settings)
    if size > MAX_SETTINGS:
        raise UserError(f"the --set values make a grid of {size:,} settings, more than the {MAX_SETTINGS:,} "
                        f"a sweep runs; use fewer values")
    points = []
    for combo in itertools.product(*settings.values()):
        values = dict(zip(settings, combo))
        name = setting_name(tracker, values)
        results.result_path(".", name, "x")        # a plain folder name (a tracker name with a '/' is not)
        try:
            config = dataclasses.replace(base, **values)
        except ValueError as exc:
            raise UserError(f"{name}: {one_line(exc)}") from None
        points.append(Setting(name, values, config))
    return points


# ----------------------------------------------------------------------------- the run

def sweep(root: StrPath, tracker: str = "ours", settings: dict | Iterable[str] | None = None, out: StrPath = "sweep",
          options: RunOptions | None = None, *,
          yes: bool = False, on_plan: Callable[[str], None] | None = None) -> RunSummary:
    """Track every setting of `settings` x every sequence of the dataset at `root` with the preset
    `tracker`, writing OUT/<setting name>/<seq>.txt (and times/) as each pair ends, then the report.

    Args:
      settings: {field: [values]} or `--set` strings ['lambda_apce=0.2,0.3', ...] (`parse_settings`).
      options: how to run (`RunOptions`, as for `jaxstaple.run.evaluation.evaluate`; default
        `RunOptions()`); its config_overrides apply to the preset (e.g. fixed_area: not in the folder
        names). procs: worker processes (an int or 'auto' = the usable cores) for the setting x
        sequence jobs, each pinned to its own cores (`run.procs`; `workers` is then the decoding threads
        per worker, default 1); 1 (the default), or a single job to run: in this process. engine "ray":
        the jobs run on the actors of the Ray cluster at `address`, procs > 1 is then the number of
        actors (default: as many as the cluster runs at once).
      yes: run more than CONFIRM_JOBS setting x sequence jobs (else UserError before any work).
      on_plan: called with one line ('sweep ours: 4 settings x 31 sequences = 124 jobs') once every
        argument is checked, the dataset loaded and OUT held, before any tracking (the CLI prints it on
        stderr): a refused sweep prints only its error.
    Returns a `RunSummary` whose `sweep` (`SweepRun`) holds the tracker, each setting's done, skipped and
    failed, the frames tracked this run, seconds (wall time without compile_s), compile_s, programs,
    traces, decoders and the scheduler's stats. With procs > 1: programs and traces are those of each
    worker (the most of any; every worker compiles the same ones), stats are summed and carry procs,
    cores, decode_threads, warm_up_s, run_s and `workers` (each worker's own stats), compile_s is the
    workers' warm-up.
    Raises UserError (one line) for unusable arguments, before any work (among them an OUT that another
    run holds, results.OutFolderBusy); with procs > 1 or engine "ray", `jaxstaple.io.errors.WorkerError` when a
    worker process dies or every Ray actor is lost (every worker stopped, finished results kept).
    """
    options = RunOptions() if options is None else options
    root, out = pathlib.Path(root), pathlib.Path(out)
    # the checks, in this order (after the options' own): root, the grid (its size first), the dataset
    # and the job count (UserError, one line, for the first that fails)
    check_root(root)
    settings = parse_settings(settings if settings is not None else {})
    if grid_size(settings) > CONFIRM_JOBS and not yes:     # before building a grid that large
        raise UserError(f"the --set values make {grid_size(settings):,} settings, so more than {CONFIRM_JOBS:,} "
                        f"jobs (settings x sequences): pass --yes to run them, or use fewer values")
    points = grid(tracker, settings, options.config_overrides)
    check_root_outside_result_folders(root, out, [p.name for p in points])
    plan_line = []
    seqs, load_failures = load_selected(root, out, options,
                                        check=lambda seqs: plan_line.append(_plan(tracker, points, seqs, yes)),
                                        result_names=[p.name for p in points])
    # the plan line once nothing can refuse the run any more (OUT held, its manifest written): a refusal
    # is the one line a failing command prints
    said = (lambda: on_plan(plan_line[0])) if on_plan is not None else None
    with results.exclusive_out(out):
        return _run((root, out), tracker, points, (seqs, load_failures), options, said)


def _plan(tracker: str, points: list[Setting], seqs: list, yes: bool) -> str:
    """The plan line of a sweep ('sweep ours: 4 settings x 31 sequences = 124 jobs'); UserError when the
    job count is above CONFIRM_JOBS without `yes`."""
    jobs = len(points) * len(seqs)
    if jobs > CONFIRM_JOBS and not yes:
        raise UserError(f"{len(points):,} settings x {len(seqs):,} sequences = {jobs:,} jobs, more than "
                        f"{CONFIRM_JOBS:,}: pass --yes to run them, or narrow the grid or --sequences")
    return (f"sweep {tracker}: {len(points):,} setting{'s' if len(points) != 1 else ''} x "
            f"{len(seqs):,} sequence{'s' if len(seqs) != 1 else ''} = {jobs:,} job{'s' if jobs != 1 else ''}")


def _write_manifest(out: pathlib.Path, tracker: str, points: list[Setting]) -> None:
    """OUT/sweep.json: every setting folder of OUT with its values, the earlier sweeps' into the same OUT
    first (each folder is in OUT and in its report, so the manifest keeps them), then this sweep's."""
    mine = [{"name": p.name, "values": p.values} for p in points]
    earlier = [s for s in _earlier_settings(out, tracker) if s["name"] not in {p.name for p in points}]
    fields = list(dict.fromkeys([f for s in earlier for f in s["values"]] + (list(points[0].values) if points else [])))
    manifest = {"tracker": tracker, "fields": fields, "settings": earlier + mine}
    results.atomic_write_text(out / MANIFEST, json.dumps(manifest, indent=1) + "\n")


def _earlier_settings(out: pathlib.Path, tracker: str) -> list[dict]:
    """The settings an earlier sweep.json of `tracker` in OUT lists whose folder is still there ([] without
    one; the manifest names one tracker, so another tracker's sweep starts its own)."""
    try:
        earlier = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
        if earlier.get("tracker") != tracker:
            return []
        earlier = earlier.get("settings", [])
    except (OSError, UnicodeDecodeError, ValueError, AttributeError):
        return []
    return [s for s in earlier if isinstance(s, dict) and isinstance(s.get("name"), str)
            and isinstance(s.get("values"), dict) and (out / s["name"]).is_dir()]


def _run(where: tuple, tracker: str, points: list[Setting], loaded: tuple, options: RunOptions,
         on_plan: Callable[[], None] | None = None) -> RunSummary:
    """The body of `sweep` once OUT is held (where: (root, out); loaded: (seqs, load_failures)):
    OUT/sweep.json, `on_plan()`, then every (setting, sequence) pair not done yet as the jobs of one engine,
    each result written as it ends, then the report. Returns the summary `sweep` documents."""
    root, out = where
    seqs, load_failures = loaded
    # one folder, one configuration, one dataset: refused before anything is written (run.provenance)
    records = {p.name: provenance.record_of(p.name, p.config) for p in points}
    notes, to_write = provenance.check_resumable(out, records, seqs)
    _write_manifest(out, tracker, points)
    provenance.write_configs(out, to_write)
    if on_plan is not None:
        on_plan()
    grid_run = SweepRun(tracker, [SettingRun(p.name, p.values) for p in points])
    summary = RunSummary(str(root), str(out), options.format, list(load_failures),
                         [f"{f.name}: {f.message}" for f in load_failures], sweep=grid_run)
    todo = _todo(out, points, seqs, grid_run)
    bar = SequenceProgress(f"sweep {tracker} ({len(points)} settings)", len(todo), enabled=options.progress)
    tally = _Tally(summary, grid_run, points, bar)
    for note in notes:      # shown with --no-progress too: results of an unknown configuration were taken
        sys.stderr.write(note + "\n")
    for f in load_failures:
        bar.note(f"error: {f.name}: {f.message}")
    t0 = time.perf_counter()
    with concurrent.futures.ThreadPoolExecutor(max_workers=options.decode_threads(),
                                               thread_name_prefix="decode") as pool:
        sizes, size_errors = first_frame_sizes(pool, seqs) if todo else ({}, {})
        runnable = []
        for p, seq in todo:
            if seq.name in size_errors:
                tally.record(p, seq, size_errors[seq.name])
            else:
                runnable.append((p, seq))
        if runnable:
            _track_grid(points, runnable, sizes, pool, tally, options)
    grid_run.seconds = time.perf_counter() - t0 - grid_run.compile_s
    bar.close()
    if options.report:
        summary.report, summary.report_error = report_or_error(out, root, ReportOptions(format=options.format, run_end=True))
        summary.withheld = summary.report is None and summary.report_error is None
    return summary


def _todo(out: pathlib.Path, points: list[Setting], seqs: list[Sequence], grid_run: SweepRun) -> list:
    """The (setting, sequence) pairs to track, sequence by sequence (longest first, then by name), each
    sequence's settings in grid order, so one sequence's settings can share its decoder. A pair whose
    result file is complete is left out and listed as skipped in its setting's entry of `grid_run`."""
    entries = {p.name: e for p, e in zip(points, grid_run.settings)}
    todo = []
    for seq in sorted(seqs, key=lambda s: (-s.num_frames, s.name)):
        for p in points:
            if results.is_done(out, p.name, seq):
                entries[p.name].skipped.append(seq.name)
            else:
                todo.append((p, seq))
    return todo


class _Tally:
    """A sweep's summary (grid_run: its `sweep`) as its pairs end: `record(p, seq, error)` counts one,
    `on_end` is the engines' (a job's folder is its setting's name)."""

    def __init__(self, summary: RunSummary, grid_run: SweepRun, points: list[Setting], bar: SequenceProgress) -> None:
        self.summary, self.grid_run, self.bar = summary, grid_run, bar
        self.entries = {p.name: e for p, e in zip(points, grid_run.settings)}
        self.setting = {p.name: p for p in points}
        self.ended = 0                  # jobs the engine ended (each decoded its own frames off this process)

    def record(self, p: Setting, seq: Sequence, error: str | None = None) -> None:
        """Count one pair as done, or as failed with `error` (listed in the summary and noted on the bar)."""
        if error is not None:
            self.entries[p.name].failed[seq.name] = error
            self.summary.failed.append(f"{p.name}/{seq.name}: {error}")
            self.bar.note(f"error: {p.name}/{seq.name}: {error}")
            self.bar.update(failed=1)
        else:
            self.entries[p.name].done.append(seq.name)
            self.bar.update(done=1)
        check_interrupt()                 # after the result is written: it is kept

    def on_end(self, job: RunJob, error: str | None, damaged: int) -> None:
        p, seq = self.setting[job.folder], job.seq
        self.ended += 1
        if error is not None:
            self.record(p, seq, error)
            return
        self.grid_run.frames += seq.num_frames
        if damaged:
            self.bar.note(f"warning: {p.name}/{seq.name}: tracked {damaged} damaged frames")
        self.record(p, seq)


def _track_grid(points: list[Setting], runnable: list, sizes: dict, pool: concurrent.futures.Executor, tally: _Tally,
                options: RunOptions) -> None:
    """Track the `runnable` (setting, sequence) pairs, in order, as the jobs of the engine `options`
    select (`engines.engine_for`), each carrying its setting's params and result folder, on a canvas of
    the largest first frame in `sizes` ({name: (h, w)}). Every setting has the preset's static part
    (only traced numbers are swept), so the preset itself compiles. Here in lanes, a sequence's
    settings share its decoders (`_frame_shares`). Fills the sweep's compile_s, stats, programs,
    traces (with worker processes or actors: each one's, the most of any) and decoders (elsewhere:
    one per job)."""
    grid_run = tally.grid_run
    tracker = grid_run.tracker
    jobs = Jobs(f"sweep {tracker} ({len(points)} settings)", points[0].config,
                tuple(RunJob(seq, p.name, p.config.params(), f"{p.name}/{seq.name}") for p, seq in runnable),
                sizes, canvas_for(sizes), tally.summary.out, process_name="jaxstaple-sweep",
                local_note=f"sweep {tracker}: compiled {{programs}} program(s) for {len(points)} settings "
                           f"(B={{batch_size}}, canvas {{width}}x{{height}}) in {{seconds:.1f}} s")
    batch_size = cast(int, options.batch_size)       # resolved when the options were made
    share_of, shares = _frame_shares(pool, sizes, read_ahead_depth(batch_size), options.accept_damaged)
    engine = engine_for(options, len(jobs.items), pool, lambda job: share_of(job.seq).consumer())
    stats = engine.run(jobs, options, tally.on_end, tally.bar)
    grid_run.compile_s = float(stats.warm_up_s)
    grid_run.stats = stats
    if isinstance(engine, LocalEngine):
        grid_run.programs, grid_run.traces = stats.programs, stats.traces
        grid_run.decoders = sum(s.readers_opened for s in shares.values())
    else:
        each = [w for w in stats.workers if w is not None]
        grid_run.programs = max((w.programs for w in each), default=0)
        grid_run.traces = max((w.traces for w in each), default=0)
        grid_run.decoders = tally.ended


def _frame_shares(pool: concurrent.futures.Executor, sizes: dict, depth: int,
                  accept_damaged: bool) -> tuple[Callable[[Sequence], SharedFrames], dict[str, SharedFrames]]:
    """(share_of, shares): share_of(seq) is the one `SharedFrames` of a sequence, made on first use
    (RGB FrameReaders `depth` frames ahead on `pool`); shares {name: SharedFrames} holds those made."""
    shares: dict[str, SharedFrames] = {}

    def share_of(seq: Sequence) -> SharedFrames:
        if seq.name not in shares:
            def open_reader(start: int, seq: Sequence = seq) -> FrameReader:
                return FrameReader(pool, seq.frame_paths[start:], sizes[seq.name], rgb=True, depth=depth,
                                   accept_damaged=accept_damaged)
            shares[seq.name] = SharedFrames(open_reader, max_lag=max(depth, 2))
        return shares[seq.name]
    return share_of, shares
