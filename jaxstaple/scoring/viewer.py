"""`jaxstaple show`: the ground truth and several trackers' boxes on one sequence, as a video or a montage.

    jaxstaple show OUT --root ROOT --seq NAME [--trackers a,b] [--render out.mp4] [--diagnostics CSV]

- boxes come from the result files OUT/<tracker>/<seq>.txt (scoring.results.read_boxes: the dataset's
  own convention, converted to 0-based); by default every tracker under OUT with a result for NAME;
- colours are `scoring.plots.assign_colours` (each tracker its fixed colour, as in the plots); the ground
  truth is drawn first as a green band with a white rim, so it stays visible under boxes that agree;
- every frame shows its number (0-based index, as in `track --diagnostics`) and file name, a legend,
  and, with --diagnostics (the CSV `jaxstaple track --diagnostics` writes: 'frame,<field>,...', one
  row per tracked frame), the per-frame state of the tracker it belongs to (`--diagnostics-of`,
  default ours): R (CF result reliable or not), re-detection (ran / accepted), APCE, colour weight;
- --render out.mp4 (or .avi/.mov/.mkv) writes a video of every frame; otherwise a montage PNG
  (default OUT/show_<seq>.png, or the .png/.jpg --render names) of evenly spaced labelled frames.

Outputs go through the write guard (jaxstaple.io.outputs): staged, replaced only when the new one is
complete and reads back (a video re-opened and its frames counted, a montage decoded), never over a file
jaxstaple did not write, never inside the dataset, the result files or the --diagnostics CSV it reads.
Bad input raises jaxstaple.io.errors.UserError with one line naming it.
"""
from __future__ import annotations

import dataclasses
import math
import os
import pathlib
from collections.abc import Iterable, Mapping
from typing import NamedTuple

import cv2
import numpy as np

from ..datasets.sequence import Sequence
from ..io.errors import UserError
from ..io.outputs import StrPath
from ..io.render import (
    GT_RGB,
    IMAGE_SUFFIXES,
    VIDEO_SUFFIXES,
    draw_box,
    draw_gt_box,
    draw_label,
    draw_legend,
    line_width,
    montage,
    text_scale,
)
from .plots import assign_colours
from .results import result_path

__all__ = ["show", "ShowOptions", "read_diagnostics", "DEFAULT_TILES"]

DEFAULT_TILES = 8
MONTAGE_COLUMNS = 4
MONTAGE_TILE_WIDTH = 480       # tiles are shrunk to this width, small frames enlarged to 320
_FONT = cv2.FONT_HERSHEY_SIMPLEX


@dataclasses.dataclass(frozen=True)
class ShowOptions:
    """What `show` draws and where: `trackers` (default every tracker under OUT with a result for the
    sequence); `render`: a .mp4/.avi/.mov/.mkv video or a .png/.jpg montage (default OUT/show_<seq>.png);
    `format`: the dataset's; `diagnostics`: a `track --diagnostics` CSV of `diagnostics_of`'s run (drawn
    on top); `tiles`: frames in a montage; `fps`: the video's frame rate."""

    trackers: list[str] | None = None
    render: str | os.PathLike | None = None
    format: str = "auto"
    diagnostics: str | os.PathLike | None = None
    diagnostics_of: str = "ours"
    tiles: int = DEFAULT_TILES
    fps: float = 25.0


class _Scene(NamedTuple):
    """Everything drawn on a frame of one sequence: its boxes per tracker ((T, 4) 0-based xywh), their
    (r, g, b) colours and paint order (last on top), the diagnostics rows of `owner` ({} without), and
    the legend entries."""

    seq: Sequence
    boxes: dict[str, np.ndarray]
    colours: dict[str, tuple[int, int, int]]
    order: list[str]
    diag: dict[int, dict[str, float]]
    owner: str
    entries: list[tuple[str, tuple[int, int, int], str]]


# ----------------------------------------------------------------------------- inputs

def read_diagnostics(path: StrPath, num_frames: int | None = None) -> dict[int, dict[str, float]]:
    """Per-frame diagnostics {frame index: {field: value}} from a `track --diagnostics` CSV
    ('frame,<field>,...' header, one row per tracked frame; booleans are 1/0, NaN is 'nan').
    UserError naming the file (and line) when it is missing, empty, malformed, or names a frame
    outside 0..num_frames-1."""
    path = pathlib.Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"--diagnostics {path}: no such file") from None
    except UnicodeDecodeError:
        raise UserError(f"--diagnostics {path}: not a text file (UTF-8 CSV expected)") from None
    except OSError as exc:
        raise UserError(f"--diagnostics {path}: {exc.strerror or exc}") from None
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise UserError(f"--diagnostics {path}: the file is empty")
    header = [h.strip() for h in lines[0].split(",")]
    if header[0] != "frame" or len(header) < 2 or any(not h for h in header):
        raise UserError(f"--diagnostics {path}: line 1 must be the header 'frame,<field>,...' "
                        f"(as written by `jaxstaple track --diagnostics`), got {lines[0][:60]!r}")
    rows: dict[int, dict[str, float]] = {}
    for number, line in enumerate(lines[1:], start=2):
        cells = [c.strip() for c in line.split(",")]
        if len(cells) != len(header):
            raise UserError(f"{path}: line {number} has {len(cells)} values, the header {len(header)}")
        try:
            values = [float(c) for c in cells]
        except ValueError:
            raise UserError(f"{path}: line {number}: cannot parse {line.strip()[:60]!r}") from None
        frame = values[0]
        if not math.isfinite(frame) or frame != int(frame) or frame < 0:
            raise UserError(f"{path}: line {number}: frame {cells[0]!r} is not a frame index")
        frame = int(frame)
        if num_frames is not None and frame >= num_frames:
            raise UserError(f"{path}: line {number}: frame {frame}, but the sequence has {num_frames} "
                            f"frames (0..{num_frames - 1}); were these diagnostics written for another sequence?")
        rows[frame] = dict(zip(header[1:], values[1:]))
    return rows


def _flag(row: dict, name: str) -> bool | None:
    v = row.get(name)
    if v is None or not math.isfinite(v):
        return None
    return bool(v)


def diagnostics_lines(row: dict | None, owner: str) -> list[tuple[str, tuple[int, int, int]]]:
    """The diagnostics text of one frame: (text, (r, g, b)) lines; [] when the frame has no row."""
    if row is None:
        return []
    lines: list[tuple[str, tuple[int, int, int]]] = [(f"{owner}:", (255, 255, 255))]
    usable = _flag(row, "usable")
    if usable is False:
        lines.append(("no texture: frame skipped", (255, 170, 60)))
    reliable = _flag(row, "reliable")
    if reliable is not None:
        lines.append(("R=1 reliable", (170, 255, 170)) if reliable else ("R=0 UNRELIABLE", (255, 110, 90)))
    ran, accepted = _flag(row, "redetected"), _flag(row, "redetect_accepted")
    if accepted:
        lines.append(("re-detection: ACCEPTED", (255, 230, 60)))
    elif ran:
        lines.append(("re-detection: ran, rejected", (230, 230, 230)))
    elif ran is False:
        lines.append(("re-detection: -", (200, 200, 200)))
    extras = [f"{label} {row[key]:.3g}" for key, label in (("apce", "APCE"), ("w_pwp", "w_pwp"))
              if key in row and math.isfinite(row[key])]
    if extras:
        lines.append(("  ".join(extras), (220, 220, 220)))
    return lines


def _frame_diagnostics(diag: dict, t: int, owner: str) -> list[tuple[str, tuple[int, int, int]]]:
    """Diagnostics lines of frame t; the first frame (initialisation) and frames without a row say so."""
    if not diag:
        return []
    if t in diag:
        return diagnostics_lines(diag[t], owner)
    return [(f"{owner}:", (255, 255, 255)),
            ("initialised on the truth" if t == 0 else "no diagnostics for this frame", (200, 200, 200))]


def _load_sequence(root: StrPath, seq_name: str, format: str) -> Sequence:
    from ..datasets import load_dataset
    seqs, failures = load_dataset(root, format, names=[seq_name])
    if not seqs:
        reason = "; ".join(f.message for f in failures) or "not found"
        raise UserError(f"--seq {seq_name}: {reason}")
    return seqs[0]


def _resolve_trackers(out: pathlib.Path, seq: Sequence, trackers: Iterable[str] | None) -> list[str]:
    from .results import list_trackers, result_path
    present = list_trackers(out)
    if trackers is None:
        names = [t for t in present if result_path(out, t, seq.name).is_file()]
        if not names:
            where = f" (trackers there: {', '.join(present)})" if present else ""
            raise UserError(f"no tracker under {out} has results for {seq.name}{where}")
        return names
    names = list(dict.fromkeys(str(t).strip() for t in trackers if str(t).strip()))
    if not names:
        raise UserError("--trackers: no tracker named")
    for t in names:
        try:
            path = result_path(out, t, seq.name)
        except ValueError as exc:
            raise UserError(f"--trackers: {exc}") from None
        if not path.parent.is_dir():
            known = f" (trackers there: {', '.join(present)})" if present else ""
            raise UserError(f"tracker {t}: no results folder {path.parent}{known}")
        if not path.is_file():
            raise UserError(f"tracker {t} has no results for {seq.name} ({path} is missing)")
    return names


def _read_all_boxes(out: pathlib.Path, names: Iterable[str], seq: Sequence) -> dict[str, np.ndarray]:
    from .results import read_boxes
    boxes = {}
    for t in names:
        try:
            boxes[t] = read_boxes(out, t, seq)
        except (OSError, ValueError) as exc:
            raise UserError(f"tracker {t}: {' '.join(str(exc).split())}") from None
    return boxes


# ----------------------------------------------------------------------------- drawing

def _frame(seq: Sequence, t: int, size_wh: tuple[int, int] | None = None) -> tuple[np.ndarray, float]:
    """Frame t as BGR, resized to size_wh when given (scale factor returned for the boxes)."""
    from ..io.frames import decode_frame
    bgr, _damaged = decode_frame(seq.frame_paths[t], rgb=False, accept_damaged=True)
    if size_wh is None or (bgr.shape[1], bgr.shape[0]) == tuple(size_wh):
        return np.ascontiguousarray(bgr), 1.0
    f = size_wh[0] / bgr.shape[1]
    interpolation = cv2.INTER_AREA if f < 1 else cv2.INTER_LINEAR
    return cv2.resize(bgr, tuple(size_wh), interpolation=interpolation), f


def _annotate(bgr: np.ndarray, t: int, scene: _Scene, scale_boxes: float, *, legend: bool = False) -> np.ndarray:
    """Frame t of the scene, drawn on in place: the ground truth, the boxes (scaled by `scale_boxes`, the
    frame's resize factor), the frame label, the diagnostics lines and, with `legend`, the legend."""
    seq, boxes, colours, order = scene.seq, scene.boxes, scene.colours, scene.order
    diag_lines = _frame_diagnostics(scene.diag, t, scene.owner)
    th = line_width(bgr.shape)
    scale = text_scale(bgr.shape)
    gt = seq.gt_xywh[t] * scale_boxes
    draw_gt_box(bgr, gt, th, colour=GT_RGB[::-1])
    for name in order:                       # the last one ends on top
        draw_box(bgr, boxes[name][t] * scale_boxes, colours[name][::-1], th)
    label = f"frame {t} ({pathlib.Path(seq.frame_paths[t]).name})"
    (_, h), _ = cv2.getTextSize(label, _FONT, scale, 1)
    draw_label(bgr, label, (8, 8 + h), scale)
    if not np.all(np.isfinite(seq.gt_xywh[t])):
        draw_label(bgr, "no ground truth (target out of view)", (8, 16 + 2 * h), scale * 0.85, (255, 255, 255))
    if diag_lines:
        small = scale * 0.85
        (_, h2), base = cv2.getTextSize("Ag", _FONT, small, 1)
        step = h2 + base + 4
        y = bgr.shape[0] - 8 - step * (len(diag_lines) - 1)
        for text, rgb in diag_lines:
            draw_label(bgr, text, (8, y), small, tuple(int(c) for c in rgb[::-1]))
            y += step
    if legend and scene.entries:
        draw_legend(bgr, scene.entries, corner="top-right", scale=scale * 0.85, thickness=th)
    return bgr


def _legend_entries(names: Iterable[str],
                    colours: Mapping[str, tuple[int, int, int]]) -> list[tuple[str, tuple[int, int, int], str]]:
    return [("ground truth", GT_RGB, "gt")] + [(n, colours[n], "box") for n in names]


def _header(width: int, title: str, entries: Iterable[tuple[str, tuple[int, int, int], str]], scale: float = 0.6) -> np.ndarray:
    """A dark strip: the title, then the legend entries side by side (wrapped to `width`)."""
    (_, th), base = cv2.getTextSize(title, _FONT, scale, 1)
    row_h = th + base + 14
    # lay the entries out in rows
    swatch, pad = 30, 22
    rows: list[list[tuple[int, str, tuple[int, int, int], str]]] = []
    current: list[tuple[int, str, tuple[int, int, int], str]] = []
    x = 10
    for label, rgb, kind in entries:
        w = swatch + 8 + cv2.getTextSize(label, _FONT, scale, 1)[0][0] + pad
        if current and x + w > width - 10:
            rows.append(current)
            current, x = [], 10
        current.append((x, label, rgb, kind))
        x += w
    if current:
        rows.append(current)
    strip = np.full((row_h * (1 + len(rows)) + 6, width, 3), 32, dtype=np.uint8)
    cv2.putText(strip, title, (10, 6 + th + 4), _FONT, scale, (255, 255, 255), 1, cv2.LINE_AA)
    for r, row in enumerate(rows):
        cy = row_h * (1 + r) + row_h // 2
        for x, label, rgb, kind in row:
            colour = tuple(int(c) for c in rgb[::-1])
            if kind == "gt":
                cv2.line(strip, (x, cy), (x + swatch, cy), (255, 255, 255), 7)
                cv2.line(strip, (x, cy), (x + swatch, cy), colour, 5)
            else:
                cv2.line(strip, (x, cy), (x + swatch, cy), colour, 3)
            cv2.putText(strip, label, (x + swatch + 8, cy + th // 2), _FONT, scale, (255, 255, 255), 1,
                        cv2.LINE_AA)
    return strip


# ----------------------------------------------------------------------------- show

def show(out: StrPath, root: StrPath, seq_name: str, options: ShowOptions | None = None) -> pathlib.Path:
    """Draw the ground truth and the trackers' boxes of sequence `seq_name` (dataset at `root`, results
    under `out`); returns the path written: the video `options.render` (.mp4/.avi/.mov/.mkv), else a
    montage of `options.tiles` evenly spaced frames at `options.render` (.png/.jpg) or OUT/show_<seq>.png."""
    from ..io import outputs

    options = options if options is not None else ShowOptions()
    out = pathlib.Path(out)
    if not out.is_dir():
        raise UserError(f"results folder {out} does not exist (the OUT of `jaxstaple eval`)")
    tiles, fps, diagnostics = options.tiles, options.fps, options.diagnostics
    if not isinstance(tiles, int) or tiles < 1:
        raise UserError(f"--tiles must be a positive whole number, got {tiles!r}")
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise UserError(f"--fps must be a positive number, got {fps!r}")
    scene = _scene(out, root, seq_name, options)
    seq = scene.seq
    target = pathlib.Path(options.render) if options.render else out / f"show_{seq.name}.png"
    suffix = target.suffix.lower()
    if suffix not in VIDEO_SUFFIXES + IMAGE_SUFFIXES:
        raise UserError(f"--render {target}: use a .mp4/.avi/.mov/.mkv video or a .png/.jpg montage")
    # what show reads may not be written over: the dataset (its root, each frame's folder), the result
    # files drawn, the diagnostics CSV
    flag = "--render" if options.render else "the montage (default --render)"    # name what the user asked for
    outputs.check_outputs(
        [(flag, str(target))],
        inputs=[("a result file drawn", str(result_path(out, n, seq.name))) for n in scene.boxes]
        + ([("the --diagnostics file", str(diagnostics))] if diagnostics else []),
        roots=[("the dataset root", str(root))]
        + [("the frame folder of " + seq.name, d) for d in sorted({str(pathlib.Path(p).parent) for p in seq.frame_paths})])
    shown = str(target)
    with outputs.writing_into(out):            # recorded in OUT's record when it is written under OUT
        staged = outputs.StagedFile(target, flag, kind=None, elsewhere="name another --render")
        try:
            if suffix in VIDEO_SUFFIXES:
                count = _write_video(staged.temp, scene, fps, shown)
                return staged.commit(lambda temp: outputs.check_video(temp, count, shown))
            image = _montage(scene, tiles)
            ok, buf = cv2.imencode(".jpg" if suffix in (".jpg", ".jpeg") else ".png", image)
            if not ok:
                raise UserError(f"cannot encode the montage {target}")
            try:
                staged.temp.write_bytes(buf.tobytes())
            except OSError as exc:             # a full disk: name the target, not the staging file
                raise OSError(exc.errno, exc.strerror or str(exc), str(target)) from None
            return staged.commit(lambda temp: outputs.check_image(temp, image.shape, shown))
        finally:
            staged.discard()          # no-op after commit


def _scene(out: pathlib.Path, root: StrPath, seq_name: str, options: ShowOptions) -> _Scene:
    """The sequence, the trackers' boxes, their colours and paint order, the diagnostics and the legend."""
    seq = _load_sequence(root, seq_name, options.format)
    names = _resolve_trackers(out, seq, options.trackers)
    boxes = _read_all_boxes(out, names, seq)
    diag = read_diagnostics(options.diagnostics, seq.num_frames) if options.diagnostics else {}
    owner = options.diagnostics_of
    colours = assign_colours(names, first=owner if owner in names else None)
    # paint order: the diagnostics' tracker (ours) on top, otherwise the first one named
    order = list(reversed(names))
    if owner in order:
        order.remove(owner)
        order.append(owner)
    return _Scene(seq, boxes, colours, order, diag, owner if options.diagnostics else "", _legend_entries(names, colours))


def _write_video(path: pathlib.Path, scene: _Scene, fps: float, shown: str | None = None) -> int:
    """Write every frame of the scene's sequence, annotated, to the video `path`; the number of frames
    written. `shown`: the name the errors give the video (the target, not the staging file)."""
    seq = scene.seq
    writer = None
    size = None
    count = 0
    try:
        for t in range(seq.num_frames):
            bgr, f = _frame(seq, t, size)
            if writer is None:      # the first frame: it sets the video's size
                size = (bgr.shape[1], bgr.shape[0])
                # cv2's stubs lack the module-level VideoWriter_fourcc (cv2.VideoWriter.fourcc is the same
                # function, but it would be looked up on whatever cv2.VideoWriter is, e.g. a test's stand-in)
                fourcc = cv2.VideoWriter_fourcc(*"mp4v")  # type: ignore[attr-defined]
                writer = cv2.VideoWriter(str(path), fourcc, float(fps), size)
                if not writer.isOpened():
                    raise UserError(f"cannot open a video writer for {shown or path} (no mp4v codec here, or the "
                                    f"folder takes no file: a full disk?)")
            writer.write(_annotate(bgr, t, scene, f, legend=True))
            count += 1
    finally:
        if writer is not None:
            writer.release()
    return count


def _montage(scene: _Scene, tiles: int) -> np.ndarray:
    """`tiles` evenly spaced frames of the scene, annotated, in a grid under a header (title and legend)."""
    seq = scene.seq
    count = min(tiles, seq.num_frames)
    picks = sorted(set(np.linspace(0, seq.num_frames - 1, count).round().astype(int).tolist()))
    first, _ = _frame(seq, picks[0])
    h, w = first.shape[:2]
    tile_w = min(max(w, 320), MONTAGE_TILE_WIDTH)
    size = (tile_w, max(1, int(round(h * tile_w / w))))
    frames = []
    for t in picks:
        bgr, f = _frame(seq, t, size)
        frames.append(_annotate(bgr, t, scene, f))
    grid = montage(frames, cols=MONTAGE_COLUMNS, gap=4, background=(32, 32, 32), max_tile_width=tile_w)
    dataset = f", {seq.dataset}" if seq.dataset else ""
    title = f"{seq.name}{dataset}: {seq.num_frames} frames, {len(picks)} shown"
    return np.concatenate([_header(grid.shape[1], title, scene.entries), grid], axis=0)
