"""A report's files under OUT, replaced all or nothing:

    OUT/report.json, report.md, report.csv, report.tex     `scoring.render`'s texts of the report
    OUT/plots/precision.png, success.png (norm_precision.png when the curves exist)
    OUT/plots/attr_<name>_precision.png / attr_<name>_success.png   the same per attribute
                                                           (+ .pdf and .svg with matplotlib)
    (none with JAXSTAPLE_PLOTS=none: `scoring.plots`)

Everything is written into a hidden stage OUT/.report.<pid>.*/ first and renamed into place only when all
of it is there (the old files put back if the swap stops half way: an error, Ctrl-C, SIGTERM; after a kill,
by the next report into OUT), through the write guard (`io.outputs`): never over a file jaxstaple did not
write (`check_report_writable`).
"""
from __future__ import annotations

import hashlib
import json
import os
import pathlib
import re
import shutil
import tempfile
from collections.abc import Mapping

import numpy as np

from ..datasets._io import attribute_file_stem as _stem
from ..datasets.sequence import benchmark_of
from ..io import outputs
from ..io.errors import UserError
from ..io.interrupts import check as check_interrupt
from .plots import PlotStyle, norm_precision_plot, plots_wanted, precision_plot, success_plot
from .render import format_csv, format_json, format_latex, format_markdown, ranked
from .report_data import Report, ScoreSummary
from .results import atomic_write_text

__all__ = ["write_report", "check_report_writable", "attribute_file_stem", "REPORT_JSON", "REPORT_MD", "REPORT_CSV",
           "REPORT_TEX", "PLOTS_DIR"]

REPORT_JSON = "report.json"
REPORT_MD = "report.md"
REPORT_CSV = "report.csv"
REPORT_TEX = "report.tex"
PLOTS_DIR = "plots"

# the plots a report writes (PNG, and PDF / SVG with matplotlib): an older report's that the new one does
# not rewrite (an attribute gone) are replaced by nothing, so plots/ always shows one report
_REPORT_PLOT = re.compile(r"^(precision|success|norm_precision|attr_.+_(precision|success))\.(png|pdf|svg)$")

# a report's stage, OUT/.report.<pid>.<random>/: the id of the process writing it tells a running report's
# stage from one a killed report left (`_put_back_killed`); OUT's old files wait in its .old/ during the swap
_STAGE = ".report."
_STAGE_NAME = re.compile(r"\.report\.(\d+)\.\w+")
_OLD = ".old"


def attribute_file_stem(attribute: str) -> str:
    """File-name-safe form of an attribute code ('FOC/OV' -> 'FOC_OV'; `datasets._io.attribute_file_stem`, whose
    codes the dataset's load made sure are told apart by it); 'attr' for none."""
    return _stem(attribute) or "attr"


def _stale_plots(out_dir: pathlib.Path) -> list[pathlib.Path]:
    """The report plots under OUT/plots/, relative to OUT."""
    plots = out_dir / PLOTS_DIR
    if not plots.is_dir():
        return []
    return sorted(p.relative_to(out_dir) for p in plots.iterdir() if p.is_file() and _REPORT_PLOT.match(p.name))


def check_report_writable(out_dir: str | os.PathLike, root: str | os.PathLike | None = None,
                          elsewhere: str = "use another --out") -> None:
    """UserError (one line, naming the file) when a report would replace a file of OUT that jaxstaple did
    not write (a report.md of the user's, say; the rule is `io.outputs.check_replaceable`'s), or when the
    dataset root `root` is (or lies inside) OUT/plots, where the plots go. Eval and sweep call it before
    they track anything (and so JAXSTAPLE_PLOTS is checked before any work); `elsewhere` ends the messages
    (`jaxstaple report`, which has no --out: 'use another results folder')."""
    plots_wanted()
    out_dir = pathlib.Path(out_dir)
    plots = out_dir / PLOTS_DIR
    if root is not None:
        outputs.check_root_outside(("the dataset root", root), [(plots, "the folder of the report's plots")],
                                   elsewhere)
    if (plots.exists() or plots.is_symlink()) and not plots.is_dir():    # before: "plots/x.pdf: File exists", exit 1
        raise UserError(f"report file {plots} is a file, not the folder of the report's plots: move or delete it, "
                        f"or {elsewhere}")
    # links that the report would be refused for half way (after the old report went): said before it starts
    outputs.check_record(out_dir, "report file")
    outputs.refuse_leaving_root(plots / "precision.png", out_dir, "report file")
    targets = [out_dir / n for n in (REPORT_JSON, REPORT_MD, REPORT_CSV, REPORT_TEX)]
    for path in targets + [out_dir / p for p in _stale_plots(out_dir)]:
        outputs.check_replaceable(path, "report file", elsewhere=elsewhere)


def write_report(out_dir: pathlib.Path, report: Report) -> None:
    """report.json, .md, .csv, .tex and the plots, under OUT, replaced all or nothing (the module
    docstring). A full disk leaves the previous report whole; the error names the file meant. Nothing
    is written when a file the report replaces is not jaxstaple's (`check_report_writable`)."""
    _put_back_killed(out_dir)       # first: the files it puts back are the old report, checked next
    check_report_writable(out_dir)
    draw = plots_wanted()
    try:
        stage = pathlib.Path(tempfile.mkdtemp(prefix=f"{_STAGE}{os.getpid()}.", dir=out_dir))
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(out_dir / REPORT_JSON)) from None
    swapped = False
    try:
        try:
            with outputs.writing_into(stage):     # the stage's own record, left behind with the stage
                atomic_write_text(stage / REPORT_JSON, format_json(report))
                atomic_write_text(stage / REPORT_MD, format_markdown(report))
                atomic_write_text(stage / REPORT_CSV, format_csv(report))
                atomic_write_text(stage / REPORT_TEX, format_latex(report))
                if draw:        # without plots, those of an older report go (plots/ shows one report)
                    _plots(stage / PLOTS_DIR, report)
        except OSError as exc:          # name OUT's file, not the staged one
            check_interrupt()
            name = str(exc.filename or "")
            meant = out_dir / os.path.relpath(name, stage) if name.startswith(str(stage)) else name or None
            raise OSError(exc.errno, exc.strerror or str(exc), None if meant is None else str(meant)) from None
        except Exception:
            # a Ctrl-C that landed inside matplotlib came out as its error ('Invalid affine transformation
            # matrix'): an interrupt recorded meanwhile is what stopped the report
            check_interrupt()
            raise
        # a Ctrl-C or SIGTERM swallowed while the report was drawn (a GC callback took its exception) stops it
        # here, before anything of OUT's is replaced (measured: 3 of 24 Ctrl-C's lost, the old report replaced)
        check_interrupt()
        _swap_in(stage, out_dir)
        swapped = True
    finally:
        # an undo that failed part way (a rename refused) leaves old files in .old/: the stage stays, and the
        # next report puts them back (`_put_back_killed`, once this process has ended)
        if swapped or not any(p.is_file() for p in (stage / _OLD).rglob("*")):
            shutil.rmtree(stage, ignore_errors=True)


def _swap_in(stage: pathlib.Path, out_dir: pathlib.Path) -> None:
    """Rename every file under `stage` to the same place under OUT; OUT's old files (and the old
    report plots not rewritten) go to stage/.old/ first. Whatever stops it half way (a full disk, a
    refused record, Ctrl-C, SIGTERM: any exception) finds the renames undone (`_undo`), and goes on."""
    new = sorted(p.relative_to(stage) for p in stage.rglob("*") if p.is_file() and p.name != outputs.MANIFEST)
    stale = _stale_plots(out_dir)
    old = stage / _OLD
    old.mkdir()         # before any rename: a stage with .old/ is one whose swap began (`_put_back`)
    moved_out: list[pathlib.Path] = []
    moved_in: list[pathlib.Path] = []
    current = pathlib.Path(REPORT_JSON)
    try:
        # each rename is listed before it is done: an interrupt as it returns must not leave it out of the undo
        for current in sorted(set(new) | set(stale)):
            if (out_dir / current).is_file():
                (old / current).parent.mkdir(parents=True, exist_ok=True)
                moved_out.append(current)
                os.replace(out_dir / current, old / current)
        for current in new:
            (out_dir / current).parent.mkdir(parents=True, exist_ok=True)
            outputs.record(out_dir / current, stage / current, root=out_dir, what="report file")
            moved_in.append(current)
            os.replace(stage / current, out_dir / current)
    except BaseException as exc:
        _undo([(out_dir / r, stage / r) for r in reversed(moved_in)] + [(old / r, out_dir / r) for r in reversed(moved_out)])
        if isinstance(exc, OSError):        # name OUT's file
            raise OSError(exc.errno, exc.strerror or str(exc), str(out_dir / current)) from None
        raise


def _undo(renames: list[tuple[pathlib.Path, pathlib.Path]]) -> None:
    """Rename each (src, dst) in turn where src is there and dst is not (one listed but not done, or done
    before an interrupt came back in here, is skipped). A further Ctrl-C or SIGTERM while this runs would leave
    OUT with part of each report (the stage removed after), so it does not stop the undo: it starts again
    from the rename it was on, until all are done (a handful of renames; the first interrupt is the one raised)."""
    done = 0
    while done < len(renames):
        try:
            for src, dst in renames[done:]:
                if os.path.lexists(src) and not os.path.lexists(dst):
                    os.replace(src, dst)
                done += 1
        except KeyboardInterrupt:
            continue


def _alive(pid: int) -> bool:
    """Whether process `pid` may still run, as far as this machine tells (a report into OUT from another machine
    is not seen; two reports into one OUT at once are not kept apart anyway); True where it cannot be told."""
    if os.name != "posix" or pid == os.getpid():
        return True         # os.kill(pid, 0) on Windows sends Ctrl-C; an earlier stage of this process: not killed
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:         # EPERM: another user's process
        return True
    return True


def _put_back_killed(out_dir: pathlib.Path) -> None:
    """The stages in OUT of reports that ended without removing theirs (SIGKILL, a crash), each taken in turn
    (renamed to this process's id: another report takes it for a running one), undone (`_put_back`) and removed.
    A stage whose process runs is left alone; so is one without a process id (an older jaxstaple's: whether
    it runs cannot be told), and one a refused rename could not put back (the next report tries again)."""
    for stage in sorted(out_dir.glob(_STAGE + "*")):
        match = _STAGE_NAME.fullmatch(stage.name)
        if match is None or not stage.is_dir() or _alive(int(match[1])):
            continue
        taken = stage.with_name(f"{_STAGE}{os.getpid()}.{stage.name.rsplit('.', 1)[1]}")
        try:
            os.rename(stage, taken)         # one report alone takes it (another one's rename then fails)
            _put_back(taken, out_dir)
        except OSError:
            continue
        shutil.rmtree(taken, ignore_errors=True)


def _put_back(stage: pathlib.Path, out_dir: pathlib.Path) -> None:
    """Undo the swap of a killed report's `stage`: its new files that went into OUT back to the stage, then
    OUT's old ones from .old/ to OUT (where OUT has no file of that name). Nothing is moved when its swap had
    not begun (no .old/) or had ended (every new file in OUT: that report is whole), or when OUT has since
    been written over (a new file's place holds other bytes): OUT's report is left as it is."""
    old = stage / _OLD
    left = [p for p in stage.rglob("*") if p.is_file() and old not in p.parents and p.name != outputs.MANIFEST]
    if not old.is_dir() or not left:
        return
    staged: dict[str, set[str]] = {}        # the stage's record: {path: sha256} of every new file
    try:
        lines = (stage / outputs.MANIFEST).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError):
        lines = []
    for line in lines:
        try:
            entry = json.loads(line)
            staged.setdefault(str(entry["path"]), set()).add(str(entry["sha256"]))
        except (ValueError, KeyError, TypeError):
            continue
    went_in = [r for r in staged if not (stage / r).is_file() and (out_dir / r).is_file()]
    if any(hashlib.sha256((out_dir / r).read_bytes()).hexdigest() not in staged[r] for r in went_in):
        return
    for r in went_in:
        os.replace(out_dir / r, stage / r)
    for p in sorted(old.rglob("*")):
        rel = p.relative_to(old)
        if p.is_file() and not os.path.lexists(out_dir / rel):
            (out_dir / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(p, out_dir / rel)


def _arr(curve: list) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in curve], dtype=np.float64)


def _plots(folder: pathlib.Path, report: Report) -> None:
    """The report's plots: the ranked trackers (incomplete ones only when asked for, then marked); per
    attribute, the trackers that have it. GOT-10k ranks by AO: under --protocol got10k the success legends
    show GOT-10k's AO, pooled over every valid frame as the got10k toolkit computes it, beside its pooled
    curves; on a GOT-10k tree under the default protocol, whose curves and numbers are means over sequences,
    the AO's mean over sequences, and the title says so ("AO (seq. mean)": the pooled AO can rank trackers the
    other way); under pysot and otb (no AO) the legends show those protocols' AUC."""
    trackers = dict(ranked(report))
    highlight = report.highlight if report.highlight in trackers else None
    style = PlotStyle(dataset=report.dataset.name or None, highlight=highlight,
                      marked=tuple(n for n, t in trackers.items() if not t.complete))
    precision_plot(folder / "precision.png", [(n, _arr(t.precision_curve)) for n, t in trackers.items()], style=style)
    # every sequence GOT-10k's, by the label table (its spellings count alike); pysot and otb define no AO
    labels = report.dataset.labels          # the loaded sequences' labels ('unknown' not counted)
    got10k_tree = (sum(labels.values()) == len(report.dataset.sequences) > 0
                   and all(benchmark_of(k) == "GOT-10k" for k in labels))
    pooled = report.protocol is not None and report.protocol.name == "got10k"      # `ao` is then the pooled AO
    use_ao = pooled or (report.protocol is None and got10k_tree)
    legend = f"legend: AO ({'pooled' if pooled else 'seq. mean'})"
    suffix = f", {legend}" if use_ao else ""

    def ao(entries: Mapping[str, ScoreSummary]) -> dict[str, float] | None:
        return {n: np.nan if s.ao is None else s.ao for n, s in entries.items()} if use_ao else None

    success_plot(folder / "success.png", [(n, _arr(t.success_curve)) for n, t in trackers.items()],
                 **({"title": f"Success plots of OPE - {legend}"} if use_ao else {}), scores=ao(trackers), style=style)
    norm = [(n, _arr(t.norm_precision_curve)) for n, t in trackers.items() if t.norm_precision_curve]
    if norm:
        norm_precision_plot(folder / "norm_precision.png", norm, style=style)
    for a in sorted({a for t in trackers.values() for a in t.attributes}):
        have = {n: t.attributes[a] for n, t in trackers.items() if a in t.attributes}
        n_seq = max(s.num_sequences for s in have.values())
        stem = attribute_file_stem(a)
        precision_plot(folder / f"attr_{stem}_precision.png", [(n, _arr(s.precision_curve)) for n, s in have.items()],
                       title=f"Precision plots of OPE - {a} ({n_seq})", style=style)
        success_plot(folder / f"attr_{stem}_success.png", [(n, _arr(s.success_curve)) for n, s in have.items()],
                     title=f"Success plots of OPE - {a} ({n_seq}){suffix}", scores=ao(have), style=style)
