"""The `jaxstaple` command line: the parser of every subcommand (`build_parser`). `add_sweep_parser`,
`add_show_parser` and `add_export_parser` build those three subcommands for a caller's own argparse too."""
from __future__ import annotations

import argparse
import pathlib
import re
from typing import NoReturn

from ..io.errors import UserError
from ..io.live import DEFAULT_STALL_TIMEOUT
from .commands import cmd_demo, cmd_eval, cmd_export, cmd_report, cmd_show, cmd_sweep, cmd_track
from .flags import demo_frames, fps_flag, positive_int, procs_flag, seconds_flag

__all__ = ["build_parser", "add_sweep_parser", "add_show_parser", "add_export_parser", "join_negative_values",
           "version"]


def version() -> str:
    """The installed jaxstaple's version (from the package metadata; the source tree's when not installed)."""
    from importlib import metadata
    try:
        return metadata.version("jaxstaple")
    except metadata.PackageNotFoundError:
        text = (pathlib.Path(__file__).resolve().parents[2] / "pyproject.toml").read_text()
        found = re.search(r'^version\s*=\s*"([^"]+)"', text, re.M)
        return found.group(1) if found else "unknown"



class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (its default prints the whole usage first)."""

    def error(self, message: str) -> NoReturn:
        raise UserError(f"{message} (see `{self.prog} -h`)")



def _add_protocol_argument(parser: argparse.ArgumentParser) -> None:
    from ..scoring.protocols import PROTOCOLS
    parser.add_argument("--protocol", default="jaxstaple", choices=list(PROTOCOLS),
                        help="scoring rules of the report (docs/evaluation.md, 'Scoring protocols'): jaxstaple "
                             "(default), pysot (pysot-toolkit), got10k (got10k's GOT-10k experiment), otb (the "
                             "OTB / UAV123 MATLAB toolkit)")


def _add_eval_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("root", metavar="ROOT", help="dataset folder")
    p.add_argument("--trackers", default="staple",
                   help="comma-separated: jaxstaple presets (staple, ...) and/or opencv_csrt, opencv_kcf, ...")
    p.add_argument("--out", required=True, metavar="OUT", help="results folder (OUT/<tracker>/<seq>.txt)")
    _add_run_arguments(p, jobs="the sequences", procs_note="for jaxstaple trackers, ", damaged_note="; they are "
                       "counted in the summary")


def _add_run_arguments(p: argparse.ArgumentParser, *, jobs: str, batch_note: str = "", procs_note: str = "",
                       damaged_note: str = "") -> None:
    """The options `eval` and `sweep` share: dataset format and selection, lanes, decoding threads,
    worker processes or a Ray cluster, damaged frames, progress. `jobs` names what the workers run. Each
    flag's dest is its `RunOptions` field (`RunOptions.from_args` reads them by name)."""
    from ..datasets import format_names
    p.add_argument("--format", default="auto", choices=["auto", *format_names()],
                   help="dataset format (default auto: detected from the tree)")
    p.add_argument("--batch-size", type=positive_int, default=None, metavar="N",
                   help=f"lanes tracked together (default 1 on a CPU, 8 on an accelerator){batch_note}")
    p.add_argument("--sequences", default=None, metavar="a,b,...", help="only these sequences")
    p.add_argument("--shard", action="store_true", help="split the lanes over all local devices")
    p.add_argument("--crop", default="auto", choices=["full", "auto"],
                   help="what each lane carries: auto (crops around what the step reads, the default: the same "
                        "boxes, fewer bytes per lane, faster at every batch size measured) or full (whole frames)")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="frame-decoding threads (with --procs > 1: per worker process, default 1)")
    p.add_argument("--procs", type=procs_flag, default="1", metavar="N|auto",
                   help=f"worker processes {procs_note}each pinned to its own CPU cores and compiling one program "
                        "per geometry (auto: one per usable core; default 1: this process)")
    p.add_argument("--engine", default="local", choices=["local", "ray"],
                   help=f"local (this machine; --procs for several processes) or ray: {jobs} run on the actors "
                        "of a Ray cluster (--procs N: N actors; pip install 'jaxstaple[ray]'; docs/batch.md)")
    p.add_argument("--address", metavar="ADDR",
                   help="with --engine ray: the cluster to join (HOST:6379, or auto); default: a local cluster")
    p.add_argument("--accept-damaged-frames", dest="accept_damaged", action="store_true",
                   help=f"track frames whose file ends early (a truncated JPEG) instead of failing the "
                        f"sequence{damaged_note}")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar on stderr")



def add_sweep_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `sweep` to an argparse subparsers object (`parser.add_subparsers(...)`); sets func=cmd_sweep."""
    from ..configs import PRESETS
    from ..run.sweep import CONFIRM_JOBS
    p = subparsers.add_parser(
        "sweep", help="track a grid of a tracker's numbers (lambda_apce, learning rates, ...) in one compiled program",
        description="Track every combination of the --set values over a dataset with one preset, as lanes of one "
                    "compiled program per geometry, writing OUT/<tracker>@<field>=<value>+.../<seq>.txt for each "
                    "setting (as `jaxstaple eval` writes OUT/<tracker>/), then the report that compares them. "
                    "Only traced numbers can be set; resumable.")
    p.add_argument("root", metavar="ROOT", help="dataset folder")
    p.add_argument("--set", dest="settings", action="append", required=True, metavar="FIELD=V1,V2,...",
                   help="a config number and its values (repeat for a grid: the cartesian product), "
                        "e.g. --set lambda_apce=0.2,0.3 --set lambda_f=0.3,0.5")
    p.add_argument("--out", required=True, metavar="OUT", help="results folder (OUT/<setting>/<seq>.txt)")
    p.add_argument("--tracker", default="ours", choices=sorted(PRESETS), help="preset (default ours)")
    p.add_argument("--yes", action="store_true",
                   help=f"run a sweep of more than {CONFIRM_JOBS:,} setting x sequence jobs (the job count is "
                        f"printed first; above it the sweep stops and asks for this flag)")
    _add_run_arguments(p, jobs="the setting x sequence jobs", procs_note="for the setting x sequence jobs, ",
                       batch_note="; with N >= the number of settings a sequence's settings share its decoded frames")
    p.set_defaults(func=cmd_sweep)
    return p



def add_show_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `show` to an argparse subparsers object (`parser.add_subparsers(...)`); sets func=cmd_show."""
    from ..datasets import format_names
    from ..scoring.viewer import DEFAULT_TILES
    p = subparsers.add_parser(
        "show", help="draw the ground truth and trackers' boxes on one sequence (video or montage)",
        description="Draw the ground truth and each tracker's boxes (OUT/<tracker>/<seq>.txt) on the "
                    "frames of one sequence, with a legend, the frame number and, with --diagnostics, "
                    "the per-frame state of our tracker. Writes a montage PNG (default "
                    "OUT/show_<seq>.png) or, with --render x.mp4, a video.")
    p.add_argument("out", metavar="OUT", help="results folder (OUT/<tracker>/<seq>.txt, as `jaxstaple eval` writes)")
    p.add_argument("--root", required=True, help="dataset root (frames and ground truth)")
    p.add_argument("--seq", required=True, metavar="NAME", help="the sequence to show")
    p.add_argument("--trackers", metavar="a,b,...",
                   help="trackers to draw (default: every tracker under OUT with results for NAME)")
    p.add_argument("--render", metavar="PATH",
                   help="output: a .mp4/.avi/.mov/.mkv video of every frame, or a .png/.jpg montage "
                        "(default OUT/show_<seq>.png)")
    p.add_argument("--format", default="auto", choices=["auto", *format_names()],
                   help="dataset format (default auto: detected from the tree)")
    p.add_argument("--diagnostics", metavar="CSV",
                   help="per-frame diagnostics written by `jaxstaple track --diagnostics` for this sequence")
    p.add_argument("--diagnostics-of", default="ours", metavar="NAME",
                   help="the tracker the diagnostics belong to (default ours; drawn on top)")
    p.add_argument("--tiles", type=int, default=DEFAULT_TILES, metavar="N",
                   help=f"frames in the montage (default {DEFAULT_TILES})")
    p.add_argument("--fps", type=float, default=25.0, help="frame rate of the video (default 25)")
    p.set_defaults(func=cmd_show)
    return p



def add_export_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `export` to an argparse subparsers object (`parser.add_subparsers()`); sets func=cmd_export."""
    from ..scoring.export import TARGETS
    p = subparsers.add_parser(
        "export", help="write results in the layout of pysot, pytracking, got10k, the UAV123 MATLAB toolkit, "
                       "VOT, LaSOT or TrackingNet",
        description="Write the complete results of OUT (OUT/<tracker>/<seq>.txt) in the layout and naming "
                    "another toolkit reads; boxes keep the dataset's own convention.")
    p.add_argument("out", help="results folder OUT of jaxstaple eval")
    p.add_argument("--to", required=True, choices=TARGETS, help="the target toolkit")
    p.add_argument("--root", required=True, help="the dataset the results belong to")
    p.add_argument("--format", default="auto", help="dataset format (default: auto)")
    p.add_argument("--dest", default=None, help="output folder (default OUT/export/<target>)")
    p.add_argument("--trackers", default=None, help="comma-separated tracker folders (default: all)")
    p.add_argument("--dataset-name", default=None,
                   help="the toolkit's dataset folder name (default from the dataset, e.g. OTB2015 for got10k)")
    p.add_argument("--zip", action="store_true",
                   help="also pack the server zip (GOT-10k with --to got10k, TrackingNet with --to trackingnet)")
    p.add_argument("--param", default="default", help="pytracking's parameter folder name (default: default)")
    p.set_defaults(func=cmd_export)
    return p



def _add_report_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `report` to the subparsers `sub`; sets func=cmd_report."""
    from ..datasets import format_names
    r = sub.add_parser("report", help="recompute metrics and plots from result files")
    r.add_argument("out", help="results folder written by `jaxstaple eval`")
    r.add_argument("--root", required=True, help="dataset root (for the ground truth)")
    r.add_argument("--format", default="auto", choices=["auto", *format_names()],
                   help="dataset format (default auto: detected from the tree)")
    r.add_argument("--trackers", metavar="a,b,...", help="only these trackers (default: every tracker under OUT)")
    r.add_argument("--ranges", metavar="TABLE", help="start/end frame table (JSON, configSeqs*.m or CSV) "
                                                     "overriding what the format finds")
    based = r.add_mutually_exclusive_group()        # both at once could mean either: refused by argparse
    based.add_argument("--one-based", dest="one_based", action="store_true", default=None,
                       help="the dataset's boxes are 1-based MATLAB pixels (override the format's convention)")
    based.add_argument("--zero-based", dest="one_based", action="store_false",
                       help="the dataset's boxes are 0-based (override the format's convention)")
    r.add_argument("--include-incomplete", action="store_true",
                   help="rank and plot trackers that scored fewer sequences than the others (marked *)")
    r.add_argument("--highlight", metavar="NAME", help="draw this tracker on top, thicker, in every plot")
    r.add_argument("--include", action="append", metavar="NAME=PATH",
                   help="another tracker's published raw results: a folder of <seq>.txt (x,y,w,h per line, commas, "
                        "tabs or spaces, in the dataset's convention); repeat for several")
    r.add_argument("--compare", action="append", metavar="A,B",
                   help="paired comparison of tracker A minus tracker B over their common sequences: mean "
                        "difference of precision and AUC with a bootstrap 95%% interval, sequences won / "
                        "lost / tied, sequences that flipped; added to report.md, report.json and stdout. "
                        "Repeat the flag or separate pairs with ';' (--compare 'A,B;C,D')")
    _add_protocol_argument(r)
    r.set_defaults(func=cmd_report)
    return r


def build_parser() -> argparse.ArgumentParser:
    """The `jaxstaple` parser: every subcommand, each with its `func`."""
    from ..configs import PRESETS
    p = _Parser(prog="jaxstaple", description="Staple + APCE confidence + MFO re-detection, in JAX")
    p.add_argument("--version", action="version", version=f"jaxstaple {version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    t = sub.add_parser("track", help="track one target through a video, a folder of frames, a glob, a camera or "
                                     "a stream")
    t.add_argument("source", help="video file, folder of images, a glob such as 'seq/*.jpg', a camera index (0), "
                                  "a stream URL (rtsp://, http://, file://) or a GStreamer pipeline ('... ! appsink')")
    t.add_argument("--box", required=True, help="initial box x,y,w,h (0-based pixels; commas or spaces)")
    t.add_argument("--out", default="boxes.txt", help="output boxes, one x,y,w,h line per frame (default boxes.txt)")
    t.add_argument("--render", help="write an annotated .mp4 video (or a .png montage)")
    t.add_argument("--tracker", default="staple", choices=sorted(PRESETS), help="preset (default staple)")
    t.add_argument("--diagnostics", help="per-frame diagnostics CSV (confidence, fusion weight, re-detection)")
    t.add_argument("--color-names", help="Color Names table (w2c .npy or .mat) for the 42-dim template")
    t.add_argument("--accept-damaged-frames", action="store_true",
                   help="track frames whose file ends early (a truncated JPEG) instead of stopping")
    t.add_argument("--realtime", action="store_true",
                   help="never fall behind the source: a reader thread keeps only the newest frame, a frame that "
                        "arrives while the tracker is busy replaces the waiting one and is counted as dropped "
                        "(a file, folder or glob is played at --source-fps)")
    t.add_argument("--jsonl", metavar="PATH",
                   help="one JSON line per frame, flushed as it is written (frame, t_capture, source_ms, box, "
                        "reliable, lost, redetected, found, latency_ms, dropped); '-' for stdout")
    t.add_argument("--stall-timeout", type=seconds_flag, metavar="SECONDS",
                   help=f"a live source that sends no frame for this long ends the run, keeping the boxes so far "
                        f"(default {DEFAULT_STALL_TIMEOUT:g}; 0: wait for ever)")
    t.add_argument("--source-fps", type=fps_flag, metavar="FPS",
                   help="with --realtime, play a file, folder or glob at FPS frames a second (default: the video's "
                        "own rate, 30 for images)")
    t.set_defaults(func=cmd_track)
    d = sub.add_parser("demo", help="track a built-in synthetic sequence and print precision and success")
    d.add_argument("--out", default="jaxstaple-demo", help="folder for demo.mp4, demo.png, boxes.txt")
    d.add_argument("--tracker", default="staple", choices=sorted(PRESETS))
    d.add_argument("--frames", type=demo_frames, default=120)
    d.add_argument("--color-names", help=argparse.SUPPRESS)
    d.set_defaults(func=cmd_demo)
    e = sub.add_parser("eval", help="batched evaluation over a benchmark (OPE): result files and a report",
                       description="Run trackers over a dataset (OPE), write results and a report.")
    _add_eval_arguments(e)
    _add_protocol_argument(e)
    e.set_defaults(func=cmd_eval)
    _add_report_parser(sub)
    add_sweep_parser(sub)
    add_show_parser(sub)
    add_export_parser(sub)
    return p


def join_negative_values(argv: list[str]) -> list[str]:
    """['--box', '-100,-100,25,62'] -> ['--box=-100,-100,25,62']: argparse would read a value that
    starts with '-' as an option."""
    joined, i = [], 0
    while i < len(argv):
        if argv[i] == "--box" and i + 1 < len(argv) and argv[i + 1].startswith("-") and argv[i + 1][1:2] not in ("-", ""):
            joined.append(f"--box={argv[i + 1]}")
            i += 2
        else:
            joined.append(argv[i])
            i += 1
    return joined
