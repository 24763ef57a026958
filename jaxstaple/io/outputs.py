"""The one write guard: every file a jaxstaple command writes goes through here.

Four rules, for `track`, `show`, `demo`, `eval` / `report`, `export` and `sweep` alike:

1. **Never replace a file jaxstaple did not write.** Each output root (eval's / sweep's OUT, export's
   DEST, the folder of a `track` / `show` / `demo` output) holds a record, `MANIFEST`
   (`.jaxstaple-written.jsonl`): one JSON line `{"path": <relative path>, "sha256": <hex>}` per file
   written, appended with one `write` on an O_APPEND descriptor and fsync-ed *before* the file is renamed
   into place. Appends from several processes (eval's worker processes write their own results) never
   interleave; a line cut short by kill -9 is skipped when read (and the next append starts on a new
   line), so the record survives any crash: at worst it names bytes that never reached the target,
   which matches nothing. An output path that is a symbolic link (dangling or not) is always refused
   (`refuse_symlink`): renamed over, the user's link would go; opened through, a file elsewhere would be
   replaced. An existing file may be replaced (or removed) only when
     - the record of an output root above it holds the sha256 of its current bytes (jaxstaple wrote
       exactly this file), or
     - no record names it and it reads as the kind of file jaxstaple writes there (`adoptable`), the rule
       for trees written before the record existed (and for a record lost with a copied folder); a file a
       record names with other bytes was changed since (a user's edit) and is never adopted: a result or times
       table in the formats jaxstaple writes (1-4 numbers of 3-8 decimals a line, ',' or tab; not under a
       ground-truth / label / list file's name), a diagnostics CSV ('frame,...'
       header), report.md starting with '# Tracking report (OPE)', report.json / sweep.json / a
       result folder's config.json / a damaged-frame record with their keys, report.csv with its header, report.tex starting with
       '\\begin{tabular}', a report plot (by its name under OUT/plots/). A picture or video that
       is not in the record (a --render of an older version included) is never adopted.
   Anything else is a UserError naming the file and how to proceed (move or delete it, or another
   --out / --dest / --render); nothing has been written at that point.
2. **No output inside what is read** (`check_outputs`): an output may not be one of the input files,
   two outputs may not name one file, and no output may lie inside a dataset root (eval, sweep, report,
   show, export) or, for a picture, inside the folder of frames `track` reads (it would become a frame).
3. **What was written is checked** before it replaces anything: bytes are read back and compared, a
   video is re-opened with cv2.VideoCapture and its frames counted against those written
   (`check_video`), a picture decoded again (`check_image`). A failure (a full disk that OpenCV did not
   report) is an error naming the target, which is left as it was.
4. **Short staging names**: a file is written as `.js-<8 random characters><suffix>` in the target's
   folder (`staging_suffix`), well inside the 255-byte limit of a file name whatever the target's
   length, and never shown: every message names the target asked for.

`StagedFile` (a file written under a staging name and renamed by `commit`) and `write_bytes` /
`write_text` (whole files) are the two writers; `LiveFile` is the one exception to staging (`track
--jsonl`: a file another process reads while it is written, so it is written in place, checked by rules 1
and 2 before the run starts, named in the record when it is opened (by its first line) and recorded when it
is closed; a jsonl is never adopted by what it holds, only when the record names it); `refuse_symlink` (part of
`check_replaceable`: a symbolic link is never written through or over); `remove` deletes a file under rule 1.
"""
from __future__ import annotations

import contextlib
import contextvars
import errno
import hashlib
import json
import os
import pathlib
import re
import shlex
import stat
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import IO, Any

from .errors import UserError

StrPath = str | os.PathLike[str]      # a path as the callers hold it (a str, a pathlib.Path)

__all__ = ["MANIFEST", "StagedFile", "write_bytes", "write_text", "remove", "record", "check_replaceable", "is_ours",
           "adoptable", "kind_for", "writing_into", "check_outputs", "check_video", "check_image", "staging_suffix",
           "writable_folder", "check_output_file", "file_mode", "dangling_link", "LiveFile", "LIVE_JSONL_KEYS", "LIVE_MARK",
           "refuse_symlink", "refuse_leaving_root", "check_record", "check_root_outside", "shared_file",
           "dataset_folders", "check_write", "check_sequences_clear",
           "lexically_inside"]

MANIFEST = ".jaxstaple-written.jsonl"
STAGING_PREFIX = ".js-"
# a staging file keeps a short plain suffix (cv2.VideoWriter / imwrite pick the container by it)
_SHORT_SUFFIX = re.compile(r"\.[A-Za-z0-9]{1,8}")
ADOPT_MAX_BYTES = 64 << 20            # a file larger than this is not read to decide whether it is ours


# ----------------------------------------------------------------------------- folders and modes

def file_mode() -> int:
    """0o666 less the process umask (read without changing it for longer than two calls)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def dangling_link(path: StrPath) -> str | None:
    """'P is a symbolic link to T, which does not exist' for the first of `path` and its parents that is
    such a link (mkdir would only say "File exists"), else None."""
    path = pathlib.Path(path)
    for p in [path, *path.parents]:
        if p.is_symlink() and not p.exists():
            return f"{p} is a symbolic link to {os.readlink(p)}, which does not exist"
        if p.exists():
            return None
    return None


def writable_folder(folder: StrPath, what: str = "output folder") -> pathlib.Path:
    """Create `folder` (and its parents) if needed and prove it takes new files; UserError naming
    the path and the reason otherwise (a file in the way, a dangling symbolic link, a read-only or
    full file system)."""
    folder = pathlib.Path(folder)
    dangling = dangling_link(folder)
    if dangling:
        raise UserError(f"{what} {folder}: {dangling}")
    for parent in [folder, *folder.parents]:
        if parent.exists():
            if not parent.is_dir():
                raise UserError(f"{what} {folder}: {parent} is a file, not a folder")
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=STAGING_PREFIX, suffix=".tmp", dir=folder)
    except OSError as exc:
        raise UserError(f"{what} {folder}: cannot write there ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)
    return folder


def check_output_file(path: StrPath, what: str = "output") -> pathlib.Path:
    """`path` when a file can be written there: not a folder (nor named like one, 'out/'), its folder writable
    (UserError otherwise)."""
    text = os.fspath(path)
    if text.endswith(os.sep) or (os.altsep and text.endswith(os.altsep)):
        # pathlib drops the slash: 'out/' would become a file named 'out' where a folder was meant
        raise UserError(f"{what} {text} ends with '{text[-1]}', so it names a folder; name a file "
                        f"(e.g. {os.path.join(text, 'boxes.txt')})")
    path = pathlib.Path(path)
    refuse_leaving_root(path, None, what)       # before its folder is made where a link leads
    if path.is_dir():
        raise UserError(f"{what} {path} is a folder; name a file")
    if path.exists() and not os.access(path, os.W_OK):
        raise UserError(f"{what} {path}: the file is read-only")
    writable_folder(_folder(path), f"{what} folder")
    return path


def _folder(path: pathlib.Path) -> pathlib.Path:
    return path.parent if str(path.parent) else pathlib.Path(".")


def staging_suffix(target: StrPath) -> str:
    """The suffix of `target`'s staging file, whose name is '.js-' + 8 random characters (tempfile's) +
    this: the target's suffix when short and plain, else '.tmp'; at most 21 characters in all, whatever
    the target's name."""
    suffix = pathlib.Path(target).suffix
    return suffix if _SHORT_SUFFIX.fullmatch(suffix) else ".tmp"


def _mkstemp(target: pathlib.Path, what: str) -> tuple[int, pathlib.Path]:
    try:
        fd, temp = tempfile.mkstemp(prefix=STAGING_PREFIX, suffix=staging_suffix(target), dir=_folder(target))
    except OSError as exc:      # name the file asked for, not the temporary one
        raise UserError(f"{what} {target}: cannot write there ({exc.strerror or exc})") from None
    os.fchmod(fd, file_mode())  # mkstemp's 0o600 is not what an output should get
    return fd, pathlib.Path(temp)


def _named(exc: OSError, target: StrPath) -> OSError:
    """`exc` naming `target` (a full disk says ENOSPC without a name, or names the staging file)."""
    return OSError(exc.errno, exc.strerror or str(exc), str(target))


# ----------------------------------------------------------------------------- the record

_roots: contextvars.ContextVar[tuple[str, ...]] = contextvars.ContextVar("jaxstaple_output_roots", default=())
# within `record_only()`: a file is replaced only when the record names it (no adoption by content)
_record_only: contextvars.ContextVar[bool] = contextvars.ContextVar("jaxstaple_record_only", default=False)


@contextlib.contextmanager
def record_only() -> Iterator[None]:
    """Within this block, `check_replaceable` replaces only files the record names: an existing file is never
    adopted by what it holds. For outputs whose older copies are cheap to make again (an export), where a
    user's file that happens to read like one of jaxstaple's tables must not be taken for one."""
    token = _record_only.set(True)
    try:
        yield
    finally:
        _record_only.reset(token)


@contextlib.contextmanager
def writing_into(root: StrPath) -> Iterator[None]:
    """Within this block, a file written under `root` is recorded in root's MANIFEST (not its own
    folder's): one record for a whole results folder or export destination."""
    token = _roots.set(_roots.get() + (os.path.abspath(root),))
    try:
        yield
    finally:
        _roots.reset(token)


def _root_for(path: pathlib.Path, root: StrPath | None) -> pathlib.Path:
    """The output root whose MANIFEST records `path`: `root` when given (and above it), else the innermost
    `writing_into` root above it, else its own folder."""
    real = os.path.realpath(path)
    candidates = [os.path.realpath(r) for r in ([root] if root is not None else []) + list(reversed(_roots.get()))]
    for r in candidates:
        if real.startswith(r.rstrip(os.sep) + os.sep):
            return pathlib.Path(r)
    return pathlib.Path(os.path.dirname(real))


def refuse_leaving_root(path: StrPath, root: StrPath | None = None, what: str = "output") -> None:
    """UserError when `path` lies under an output root (`root`, or a `writing_into` one) by its name but not
    in fact: a folder between the root and the file is a symbolic link that leads out of it (OUT/plots linked
    into a dataset's frame folder, OUT/<tracker> to a user's folder). The root itself may be a link."""
    lexical = os.path.abspath(path)
    here = pathlib.Path(os.path.dirname(lexical))
    for r in ([root] if root is not None else []) + list(reversed(_roots.get())):
        r_abs = os.path.abspath(r)
        if lexical == r_abs or not _inside(lexical, r_abs):
            continue
        if _inside(os.path.realpath(here), os.path.realpath(r_abs)):
            return
        parts = here.relative_to(r_abs).parts
        steps = [pathlib.Path(r_abs, *parts[:i + 1]) for i in range(len(parts))]
        shown = next((q for q in steps if q.is_symlink()), here)      # the outermost link below the root
        raise UserError(f"{what} {path}: {shown} is a symbolic link out of {r_abs} (to {os.path.realpath(shown)}): "
                        f"jaxstaple writes the files of {r_abs} inside it; remove the link")


def check_record(root: StrPath, what: str = "output", target: StrPath | None = None) -> None:
    """UserError when the record of output root `root` (root/MANIFEST) is a symbolic link or a file with more
    than one name (a hard link: `ln`, or a `cp -al` copy of a results folder): appending to it would change a
    file of the user's elsewhere, or the other copy's record. `target`: the file being recorded (named in the
    message)."""
    manifest = pathlib.Path(root) / MANIFEST
    named = f"{what} {target}: its record" if target is not None else f"the record of {root},"
    if manifest.is_symlink():
        raise UserError(f"{named} {manifest} is a symbolic link (to {os.readlink(manifest)}): jaxstaple does not "
                        f"write through links; remove the link")
    shared = shared_file(manifest)
    if shared:
        raise UserError(f"{named} {manifest} {shared}")


def shared_file(path: StrPath) -> str | None:
    """Why jaxstaple must not write in place into the regular file `path` (its record, a lock) when it has more
    than one name (a hard link: the other names would change with it), with the way out; None when it has one
    (or does not exist). Files renamed into place (results, reports) are new files and need no such check."""
    try:
        st = os.lstat(path)
    except OSError:
        return None
    if not stat.S_ISREG(st.st_mode) or st.st_nlink <= 1:
        return None
    own, name = shlex.quote(f"{path}.own"), shlex.quote(str(path))
    return (f"is a hard link ({st.st_nlink} names for one file, e.g. a `cp -al` copy): writing it would change the "
            f"others too; give it a file of its own (cp -- {name} {own} && mv -- {own} {name})")


# manifest path -> (inode, bytes parsed, {relative path: set of sha256})
_cache: dict[str, tuple[int, int, dict[str, set[str]]]] = {}


def _entries(manifest: pathlib.Path) -> dict[str, set[str]]:
    """{relative path: set of sha256} of a MANIFEST (read incrementally; lines cut short are skipped)."""
    key = str(manifest)
    try:
        st = os.stat(manifest)
    except OSError:
        _cache.pop(key, None)
        return {}
    inode, done, table = _cache.get(key, (None, 0, {}))
    if inode != st.st_ino or st.st_size < done:
        done, table = 0, {}
    if st.st_size > done:
        try:
            with open(manifest, "rb") as f:
                f.seek(done)
                data = f.read(st.st_size - done)
        except OSError:
            return table
        end = data.rfind(b"\n") + 1          # a last line without its newline may still be being written
        for line in data[:end].splitlines():
            try:
                entry = json.loads(line)
                table.setdefault(str(entry["path"]), set()).add(str(entry["sha256"]))
            except (ValueError, KeyError, TypeError):
                continue                     # a line cut short by a kill, or glued to one: not a record
        done += end
    _cache[key] = (st.st_ino, done, table)
    return table


def _sha256_file(path: pathlib.Path) -> str | None:
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError:
        return None
    return h.hexdigest()


def _recorded_digests(path: StrPath) -> set[str]:
    """Every sha256 that a MANIFEST in `path`'s folder or one above it records for `path` (empty: never recorded)."""
    real = pathlib.Path(os.path.realpath(path))
    digests: set[str] = set()
    for folder in real.parents:
        manifest = folder / MANIFEST
        if manifest.is_file():
            digests.update(_entries(manifest).get(real.relative_to(folder).as_posix(), ()))
    return digests


def is_ours(path: StrPath) -> bool:
    """Whether a MANIFEST in `path`'s folder or one above it records the sha256 of its current bytes."""
    digests = _recorded_digests(path)
    return bool(digests) and _sha256_file(pathlib.Path(os.path.realpath(path))) in digests


def _record(target: pathlib.Path, digest: str, root: StrPath | None, what: str) -> None:
    """Append {path, sha256} of `target` to its root's MANIFEST, one write, fsync-ed."""
    refuse_leaving_root(target, root, what)
    base = _root_for(target, root)
    rel = pathlib.Path(os.path.realpath(target)).relative_to(base).as_posix()
    manifest = base / MANIFEST
    if digest in _entries(manifest).get(rel, ()):
        return                               # the same bytes again (a rerun): the record holds them already
    line = json.dumps({"path": rel, "sha256": digest}, ensure_ascii=False).encode("utf-8") + b"\n"
    manifest = base / MANIFEST
    check_record(base, what, target)
    try:
        fd = os.open(manifest, os.O_RDWR | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), file_mode())
        try:
            size = os.fstat(fd).st_size
            if size and os.pread(fd, 1, size - 1) != b"\n":
                line = b"\n" + line          # after a line cut short by a kill
            os.write(fd, line)
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        raise UserError(f"{what} {target}: cannot record it in {manifest} ({exc.strerror or exc})") from None


def record(target: StrPath, source: StrPath, *, root: StrPath | None = None, what: str = "output") -> None:
    """Record that `target` is about to hold the bytes of the file `source` (a staged copy renamed over it
    next): for writers that stage a whole folder (the report's swap-in)."""
    _record(pathlib.Path(target), _sha256_file(pathlib.Path(source)) or "", root, what)


# ----------------------------------------------------------------------------- what jaxstaple writes (adoption)

# what jaxstaple's tables hold, line by line: 1 to 4 numbers with 3 to 8 decimals ('%.3f' boxes, '%.4f' VOT
# rows, '%.6f' / '%.8f' times) or nan / inf, one separator kind per line (',' or a tab); an empty box
# ('0,0,0,0', '0<tab>0<tab>0<tab>0', '0 0 0 0') or a VOT code ('0', '1', '2') alone. A ground truth of
# whole pixels ('1,2,3,4'), '%.2f' values or an 8-value polygon is none of these.
_FIELD = r"-?(?:\d+\.\d{3,8}|nan|inf)"
_TABLE_LINE = re.compile(rf"{_FIELD}(?:,{_FIELD}){{0,3}}|{_FIELD}(?:\t{_FIELD}){{0,3}}|0,0,0,0|0\t0\t0\t0|0 0 0 0|[012]")
# a diagnostics row: the frame number, then '%.6g' values
_NUMBER = r"-?(?:\d+(?:\.\d*)?|\.\d+)(?:e[-+]?\d+)?|-?(?:nan|inf)"
_DIAG_LINE = re.compile(rf"\d+(?:,(?:{_NUMBER}))+")
# names of dataset annotations: never taken for a table jaxstaple wrote, whatever they hold
_ANNOTATION = re.compile(r"(groundtruth.*|.*\.(label|tag)|list\.txt)", re.IGNORECASE)
_DIAG_HEADER = re.compile(r"frame(?:,\w+)+")
_REPORT_PLOT = re.compile(r"(precision|success|norm_precision|attr_.+_(precision|success))\.(png|pdf|svg)")


def kind_for(path: StrPath) -> str | None:
    """The kind of file jaxstaple writes at `path`, by its name (see `adoptable`), or None."""
    path = pathlib.Path(path)
    name = path.name
    if name in ("report.md", "report.json", "report.csv", "report.tex"):
        return name.replace(".", "-")
    if name == "sweep.json":
        return "sweep-json"
    if name == "config.json":
        return "config-json"
    if path.parent.name == "plots" and _REPORT_PLOT.fullmatch(name):
        return "plot"
    if path.parent.name == "damaged" and path.suffix == ".json":
        return "damaged-json"
    if path.suffix in (".txt", ".value"):
        return "table"
    return None


def _text(path: pathlib.Path) -> str | None:
    try:
        if path.stat().st_size > ADOPT_MAX_BYTES:
            return None
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None


def _json_with(path: pathlib.Path, *keys: str) -> bool:
    text = _text(path)
    try:
        value = json.loads(text) if text is not None else None
    except ValueError:
        return False
    return isinstance(value, dict) and all(k in value for k in keys)


def _table(lines: Iterable[str], pattern: re.Pattern[str]) -> bool:
    return all(pattern.fullmatch(line) for line in lines if line.strip())


# the report plots' PNG canvas (scoring/plots.py's _WIDTH x _HEIGHT, both backends; a test keeps them equal)
PLOT_PNG_SIZE = (960, 720)


def _looks_like_a_plot(path: pathlib.Path) -> bool:
    """A PNG of the plots' canvas size, or a PDF / SVG that matplotlib wrote (its name is in the file): a
    picture of the user's that happens to be called plots/precision.png is not taken for an older plot."""
    try:
        with open(path, "rb") as f:
            head = f.read(1 << 16)
    except OSError:
        return False
    if path.suffix == ".png":
        return (head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
                and (int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")) == PLOT_PNG_SIZE)
    return b"Matplotlib" in head or b"matplotlib" in head


# the keys of every line `track --jsonl` writes (io.live.FrameResult.record)
LIVE_JSONL_KEYS = ("frame", "t_capture", "source_ms", "box", "reliable", "lost", "redetected", "found", "latency_ms",
                   "dropped")


def _live_lines(path: pathlib.Path) -> bool:
    """Whether every line is one of `track --jsonl`'s (a JSON object with LIVE_JSONL_KEYS); the last may be cut
    short (the run was killed while writing it)."""
    text = _text(path)
    if not text or not text.strip():
        return False
    lines = text.splitlines()
    if not text.endswith("\n"):
        lines = lines[:-1]          # a line cut short by a kill
    for line in lines:
        try:
            value = json.loads(line)
        except ValueError:
            return False
        if not (isinstance(value, dict) and all(k in value for k in LIVE_JSONL_KEYS)):
            return False
    return bool(lines)


def adoptable(path: StrPath, kind: str | None) -> bool:
    """Whether the file at `path` reads as a `kind` file jaxstaple writes (the rule for outputs written
    before the record existed): 'table' (a result, times, track's boxes, an export's rows, in the formats
    it writes: `_TABLE_LINE`; never under a dataset annotation's name), 'diagnostics' ('frame,<field>,...'
    then numbers), 'report-md' / 'report-json' / 'report-csv' /
    'report-tex', 'sweep-json', 'config-json' (a result folder's config record), 'damaged-json', 'live-jsonl'
    (every line one of `track --jsonl`'s: only with the record's LIVE_MARK for its path, `LiveFile`), 'plot'
    (`kind_for` gives it to a report plot's name under plots/ only: a PNG of the plots' canvas size, a PDF / SVG
    by matplotlib); None: never."""
    path = pathlib.Path(path)
    if kind is None:
        return False
    if kind == "plot":      # a report plot's name under plots/, and what jaxstaple's plots are made of
        return _looks_like_a_plot(path)
    if kind == "report-json":
        return _json_with(path, "trackers", "dataset")
    if kind == "sweep-json":
        return _json_with(path, "tracker", "settings")
    if kind == "config-json":
        return _json_with(path, "tracker", "config", "color_names")
    if kind == "damaged-json":
        return _json_with(path, "sequence", "frames")
    if kind == "live-jsonl":
        return _live_lines(path)
    text = _text(path)
    if text is None:
        return False
    lines = text.splitlines()
    first = lines[0] if lines else ""
    if kind == "table":
        return bool(text.strip()) and not _ANNOTATION.fullmatch(path.name) and _table(lines, _TABLE_LINE)
    if kind == "diagnostics":
        return bool(_DIAG_HEADER.fullmatch(first.strip())) and _table(lines[1:], _DIAG_LINE)
    if kind == "report-md":
        return first == "# Tracking report (OPE)"
    if kind == "report-csv":
        return first.startswith("tracker,sequence,")
    if kind == "report-tex":       # report.tex's first three lines, not any table that begins a tabular
        return (bool(re.fullmatch(r"\\begin\{tabular\}\{l[lrc]*\}", first)) and lines[1:2] == ["\\toprule"]
                and len(lines) > 2 and lines[2].startswith("Tracker & "))
    return False


def check_replaceable(path: StrPath, what: str = "output", *, kind: str | None = "auto", elsewhere: str | None = None
                      ) -> pathlib.Path:
    """`path` when writing it replaces nothing of the user's: it is not a symbolic link (`refuse_symlink`: a
    staged file renamed over a link would replace the link, a file opened through it the link's target), and
    it does not exist, or jaxstaple wrote it (`is_ours`), or it reads as a `kind` file jaxstaple writes
    (`adoptable`; "auto": `kind_for(path)`). Otherwise UserError (one line) naming the file and how to
    proceed (`elsewhere`: 'another --out', ...)."""
    path = pathlib.Path(path)
    if path.exists():
        if path.is_dir():       # what os.replace would say, naming the file
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
        if not stat.S_ISREG(os.stat(path).st_mode):     # /dev/stdout, a fifo: reading it could block forever
            raise UserError(f"{what} {path} is not a regular file (a device, pipe or socket): jaxstaple writes its "
                            f"outputs as files (staged, then renamed into place); name a file")
    refuse_symlink(path, what, elsewhere)
    refuse_leaving_root(path, None, what)
    if not path.exists():
        return path
    kind = None if _record_only.get() else kind_for(path) if kind == "auto" else kind
    digests = _recorded_digests(path)
    if digests:     # written by jaxstaple: replaceable only as written (an edit of the user's is theirs to keep)
        if _sha256_file(pathlib.Path(os.path.realpath(path))) in digests:
            return path
        other = f" or {elsewhere}" if elsewhere else ""
        raise UserError(f"{what} {path} was changed since jaxstaple wrote it (its {MANIFEST} records other bytes): "
                        f"move or delete it{other}")
    if adoptable(path, kind):   # a tree written before the record existed, or copied without it
        return path
    other = f" or {elsewhere}" if elsewhere else ""
    raise UserError(f"{what} {path} exists and was not written by jaxstaple (no record of it in {MANIFEST}"
                    f"{'' if kind is None else ', and it does not read as one of its ' + kind + ' files'}): "
                    f"move or delete it{other}")


def remove(path: StrPath, what: str = "output", *, kind: str | None = "auto") -> None:
    """Delete `path` (nothing when it does not exist) under `check_replaceable`'s rule."""
    path = check_replaceable(path, what, kind=kind)
    try:
        path.unlink()
    except FileNotFoundError:
        pass


# ----------------------------------------------------------------------------- checks of what was written

def check_video(path: StrPath, frames: int, shown: object = None) -> None:
    """UserError unless the video at `path` opens with cv2.VideoCapture and holds `frames` frames (counted
    by reading them: a container's own count can be missing or wrong). `shown` names it in the message."""
    import cv2
    shown = path if shown is None else shown
    cap = cv2.VideoCapture(str(path))
    try:
        count = 0
        if cap.isOpened():
            while cap.grab():
                count += 1
    finally:
        cap.release()
    if count != frames:
        raise UserError(f"{shown}: the video could not be written whole ({count} of {frames} frames read back; "
                        f"a full disk?); an existing file there is left as it was")


def check_image(path: StrPath, shape: Sequence[int] | None = None, shown: object = None) -> None:
    """UserError unless the picture at `path` decodes (to `shape` (h, w) when given)."""
    import cv2
    shown = path if shown is None else shown
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None or (shape is not None and tuple(image.shape[:2]) != tuple(shape[:2])):
        raise UserError(f"{shown}: the picture could not be written whole (it does not decode back; a full "
                        f"disk?); an existing file there is left as it was")


def _fsync_folder(folder: pathlib.Path) -> None:
    try:  # make the rename itself durable; not every platform can open a folder
        dir_fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dir_fd)
    except OSError:
        pass
    finally:
        os.close(dir_fd)


# ----------------------------------------------------------------------------- writers

def check_write(path: StrPath, what: str = "output", *, root: StrPath | None = None, kind: str | None = "auto",
                elsewhere: str | None = None) -> pathlib.Path:
    """What `write_bytes` refuses before it writes, with nothing written and no folder made: a path that leaves
    its root through a link, a file it may not replace (`check_replaceable`), a record that is a link or a hard
    link (`check_record`). For writers that check every file of a set before writing the first (`export`)."""
    path = pathlib.Path(path)
    refuse_leaving_root(path, root, what)
    check_replaceable(path, what, kind=kind, elsewhere=elsewhere)
    check_record(_root_for(path, root), what, path)
    return path


def write_bytes(path: StrPath, data: bytes, what: str = "output", *, root: StrPath | None = None, kind: str | None = "auto",
                elsewhere: str | None = None) -> pathlib.Path:
    """Write `data` to `path` under the guard: `check_replaceable`, a staging file in the same folder,
    fsync, read back and compared, recorded in the root's MANIFEST, renamed over `path`. An OSError
    (a full disk) names `path`; the old file is left as it was."""
    path = pathlib.Path(path)
    refuse_leaving_root(path, root, what)       # before any folder is made where the link leads
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _named(exc, path) from None
    check_replaceable(path, what, kind=kind, elsewhere=elsewhere)
    fd, temp = _mkstemp(path, what)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if temp.read_bytes() != data:
            raise OSError(5, "the file read back differs from what was written")
        _record(path, hashlib.sha256(data).hexdigest(), root, what)
        os.replace(temp, path)
    except BaseException as exc:
        try:
            os.unlink(temp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):      # e.g. a full disk: name the target, not the staging file
            raise _named(exc, path) from None
        raise
    _fsync_folder(path.parent)
    return path


def write_text(path: StrPath, text: str, what: str = "output", **kwargs: Any) -> pathlib.Path:
    """`write_bytes` of UTF-8 `text`."""
    return write_bytes(path, text.encode("utf-8"), what, **kwargs)


class _NamedErrors:
    """A file handle whose write / flush errors are OSErrors naming `path` (`_named`)."""

    def __init__(self, handle: IO[str], path: pathlib.Path):
        self._handle, self._path = handle, path

    def write(self, text: str) -> int:
        try:
            return self._handle.write(text)
        except OSError as exc:
            raise _named(exc, self._path) from None

    def flush(self) -> None:
        try:
            self._handle.flush()
        except OSError as exc:
            raise _named(exc, self._path) from None

    def __getattr__(self, name: str) -> Any:        # fileno, close, ...
        return getattr(self._handle, name)


class StagedFile:
    """A file written under a short staging name next to `path` and renamed into place by commit().

    Made only when `path` may be written (`check_output_file`, `check_replaceable`). `.temp` is the
    staging path (for writers that need a path, e.g. cv2.VideoWriter); `open()` gives a text handle on
    it. `commit(check)` flushes, runs `check(temp)` (e.g. `check_video`), records and renames; `discard()`
    removes the staging file. Both are idempotent."""

    def __init__(self, path: StrPath, what: str = "output", *, root: StrPath | None = None, kind: str | None = "auto",
                 elsewhere: str | None = None):
        self.path = check_output_file(path, what)
        check_replaceable(self.path, what, kind=kind, elsewhere=elsewhere)
        self.what, self.root = what, root
        fd, self.temp = _mkstemp(self.path, what)
        os.close(fd)
        self._handle: _NamedErrors | None = None
        self.done = False

    def open(self) -> _NamedErrors:
        """A text handle writing the staging file (line buffered); its write errors name `path` (a full disk
        says ENOSPC without a name, and the staging name is no name to show)."""
        if self._handle is None:
            self._handle = _NamedErrors(open(self.temp, "w", buffering=1), self.path)
        return self._handle

    def _close(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def commit(self, check: Callable[[pathlib.Path], object] | None = None) -> pathlib.Path:
        """Flush, fsync, `check(temp)` when given, record and rename the staging file over `path`."""
        if self.done:
            return self.path
        try:
            if self._handle is not None:
                self._handle.flush()
                os.fsync(self._handle.fileno())
            self._close()
            if check is not None:
                check(self.temp)
            _record(self.path, _sha256_file(self.temp) or "", self.root, self.what)
            os.replace(self.temp, self.path)
        except OSError as exc:      # a full disk says ENOSPC without a name: give the target's
            raise _named(exc, self.path) from None
        self.done = True
        _fsync_folder(_folder(self.path))
        return self.path

    def discard(self) -> None:
        """Remove the staging file; `path` is left as it was."""
        if self.done:
            return
        try:
            self._close()
        except OSError:             # closing flushes: on a full disk that fails again, and it no longer matters
            self._handle = None
        finally:
            self.done = True
            try:
                os.unlink(self.temp)
            except FileNotFoundError:
                pass


# the sha256 a LiveFile records for its path when it opens it (a file being written: no bytes to hash yet)
LIVE_MARK = "live"


def refuse_symlink(path: StrPath, what: str = "output", elsewhere: str | None = None) -> None:
    """UserError when `path` is a symbolic link (dangling or not): writing through it would replace a file
    in another folder (and put a record there), writing over it would replace the user's link. Every write
    checks it (`check_replaceable`)."""
    path = pathlib.Path(path)
    if path.is_symlink():
        other = f", or {elsewhere}" if elsewhere else ""
        raise UserError(f"{what} {path} is a symbolic link (to {os.readlink(path)}): jaxstaple does not write "
                        f"through links; name the file itself{other}")


def _killed_live_file(path: pathlib.Path) -> bool:
    """Whether `path` is the file of a LiveFile whose run was killed before `close`: the record names it with
    LIVE_MARK and every line is one of `track --jsonl`'s (the last may be cut short)."""
    if not path.is_file():
        return False
    return LIVE_MARK in _recorded_digests(path) and _live_lines(path)


class LiveFile:
    """A text file written in place, one line at a time and flushed per line, for a reader that follows it while it
    is written (`track --jsonl`): the one output that is not staged. When made it is checked as a StagedFile is
    (`check_output_file`, `check_replaceable` with no kind: never adopted by what it holds, since a user's copy of
    a jsonl jaxstaple wrote reads exactly like one), and a symbolic link is refused (`refuse_symlink`). It is
    created by its first line (an earlier file at `path` unlinked first, so a hard link to it keeps its lines; a
    stream cannot be renamed into place at the end), so a run that fails before it leaves that file as it was;
    just before, the record gets a line naming the path with the sha256 LIVE_MARK ('live': bytes still being
    written), so the file of a run killed before `close` is named by the record, and is replaced when every line
    it holds is one of `track --jsonl`'s (`_killed_live_file`). The record names its bytes when it is closed
    (`close`, whether the run succeeded, failed or was interrupted: its reader has seen the lines). Write errors
    name `path`."""

    def __init__(self, path: StrPath, what: str = "output", *, root: StrPath | None = None,
                 elsewhere: str | None = None):
        self.path = check_output_file(path, what)
        refuse_symlink(self.path, what, elsewhere)
        if not _killed_live_file(self.path):
            # never by what it holds alone: a user's copy of a jaxstaple jsonl reads exactly like one
            check_replaceable(self.path, what, kind=None, elsewhere=elsewhere)
        self.what, self.root = what, root
        self._handle: _NamedErrors | None = None
        self.lines = 0
        self.closed = False

    def _open(self) -> _NamedErrors:
        # named by the record before its first byte: a run killed while writing leaves a file the record names
        _record(self.path, LIVE_MARK, self.root, self.what)
        try:
            # a new file, not the old one emptied: a hard link to the earlier file (a backup) keeps its lines
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.path)
            handle = open(self.path, "x", buffering=1, encoding="utf-8")
            os.chmod(self.path, file_mode())
        except OSError as exc:
            raise UserError(f"{self.what} {self.path}: cannot write there ({exc.strerror or exc})") from None
        return _NamedErrors(handle, self.path)

    def write_line(self, line: str) -> None:
        """Append `line` and a newline, flushed (a reader sees it now)."""
        if self.closed:
            raise ValueError(f"{self.what} {self.path} is closed")
        if self._handle is None:
            self._handle = self._open()
        self._handle.write(line + "\n")
        self._handle.flush()
        self.lines += 1

    def close(self) -> pathlib.Path:
        """Flush, fsync, close and record the file's bytes in its root's MANIFEST (idempotent; nothing when no
        line was written)."""
        if self.closed:
            return self.path
        self.closed = True
        handle, self._handle = self._handle, None
        if handle is None:
            return self.path
        try:
            handle.flush()
            os.fsync(handle.fileno())
            handle.close()
        except OSError as exc:
            raise _named(exc, self.path) from None
        _record(self.path, _sha256_file(self.path) or "", self.root, self.what)
        return self.path


# ----------------------------------------------------------------------------- outputs against inputs

def _identity(path: StrPath) -> tuple[str, tuple[int, int] | None]:
    """(resolved path, (device, inode) or None): two paths name one file when either part is equal
    (symlinks, '..' and './' spellings resolve to one path; a hard link shares the inode)."""
    inode: tuple[int, int] | None
    try:
        st = os.stat(path)
        inode = (st.st_dev, st.st_ino)
    except OSError:          # not there yet: only its resolved path can match
        inode = None
    return os.path.realpath(path), inode


def _same(a: tuple[str, tuple[int, int] | None], b: tuple[str, tuple[int, int] | None]) -> bool:
    return a[0] == b[0] or (a[1] is not None and a[1] == b[1])


def _inside(path: str, folder: str) -> bool:
    return path == folder or path.startswith(folder.rstrip(os.sep) + os.sep)


def lexically_inside(path: StrPath, folder: StrPath) -> bool:
    """Whether `path`, spelled out ('..' folded, links not followed), is `folder` or lies inside it."""
    return _inside(os.path.abspath(path), os.path.abspath(folder))


def check_root_outside(root: tuple[str, StrPath], folders: Iterable[tuple[StrPath, str]], fix: str) -> None:
    """UserError before anything is written when a dataset root ((what, folder)) is, or lies inside, one of the
    folders a command writes its files into ((folder, what it writes there)): they would land among the
    dataset's files (`eval p/opencv_mil --out p`; a root at OUT/plots; a root inside an export's DEST).
    `fix` ends the message ('choose another --out'). Compared resolved (links followed)."""
    what, folder = root
    linked = dataset_folders(folder)
    for written, purpose in folders:
        target = os.path.realpath(written)
        for real, link in linked:
            if _inside(real, target):
                part = "" if link is None else f" (its folder {link}, a link to {real})"
                raise UserError(f"{what} {folder}{part} is inside {written}, {purpose}: {fix}")


def dataset_folders(root: StrPath) -> list[tuple[str, str | None]]:
    """The resolved folders a dataset root's files live in, each with the link that leads there (None for the
    root itself): the root, and every folder a symbolic link one or two levels down leads to (ROOT/<seq> ->
    elsewhere, ROOT/<seq>/img -> elsewhere: a benchmark assembled from links), so an output under any of them
    is an output inside the dataset."""
    real = os.path.realpath(root)
    found: list[tuple[str, str | None]] = [(real, None)]
    seen, level = {real}, [(real, str(root))]
    for _ in range(2):
        below = []
        for folder, spelled in level:
            try:
                entries = list(os.scandir(folder))
            except OSError:
                continue
            for entry in entries:
                try:
                    if not entry.is_dir():          # follows links: a linked folder is a folder
                        continue
                except OSError:
                    continue
                target, name = os.path.realpath(entry.path), os.path.join(spelled, entry.name)
                if entry.is_symlink() and target not in seen:      # linear in the links (thousands of sequences)
                    seen.add(target)
                    found.append((target, name))
                below.append((target, name))
        level = below
    return found


def check_sequences_clear(sequences: Iterable, outputs: Iterable[tuple[str, StrPath]] = (),
                          folders: Iterable[tuple[StrPath, str]] = (), fix: str = "choose a place outside it") -> None:
    """After a dataset is loaded, before anything is written: UserError when an output ((flag, path)) lies in the
    folder a loaded sequence reads its frames from, or such a folder lies inside a folder the command writes into
    ((folder, what it writes there)). Exact for any depth of links (LaSOT's ROOT/<class>/<seq>/img, TrackingNet's,
    UAV123's), where `dataset_folders` looks two levels down only."""
    frames: dict[str, str] = {}
    for seq in sequences:
        for path in seq.frame_paths:
            frames.setdefault(os.path.realpath(os.path.dirname(path)), seq.name)
    for flag, path in outputs:
        real = os.path.realpath(path)
        for folder, name in frames.items():
            if _inside(real, folder):
                raise UserError(f"{flag} {path} is inside the frame folder of sequence {name} ({folder}): jaxstaple "
                                f"does not write into a dataset; choose a place outside it")
    for written, purpose in folders:
        target = os.path.realpath(written)
        for folder, name in frames.items():
            if _inside(folder, target):
                raise UserError(f"the frames of sequence {name} ({folder}) lie inside {written}, {purpose}: {fix}")


def check_outputs(outputs: Iterable[tuple[str, StrPath]], inputs: Iterable[tuple[str, StrPath]] = (),
                  roots: Iterable[tuple[str, StrPath]] = (), frame_folders: Iterable[tuple[str, StrPath]] = ()) -> None:
    """UserError before anything is written when two outputs ((flag, path) pairs) name one file, an
    output names one of the inputs ((what, path)), an output lies inside a dataset root ((what, folder):
    the dataset would change under its next reader), or a picture output lies in a folder of frames being
    read ((what, folder): it would become a frame)."""
    from .listing import IMAGE_SUFFIXES  # what a folder of frames is read as
    outs = [(flag, path, _identity(path)) for flag, path in outputs]
    for i, (flag, path, ident) in enumerate(outs):
        for other_flag, other, other_ident in outs[:i]:
            if _same(ident, other_ident):
                same = f"{path!r}" if path == other else f"{path!r} and {other!r}"
                raise UserError(f"{other_flag} and {flag} name the same file {same}: give each output its own file")
    for what, source in inputs:
        source_ident = _identity(source)
        for flag, path, ident in outs:
            if _same(ident, source_ident):
                raise UserError(f"{flag} {path} is {what} ({source}): writing it would overwrite an input")
    for what, folder in roots:
        linked = dataset_folders(folder)
        for flag, path, ident in outs:
            # resolved (a link to the root, '..'), by its spelling (an output under ROOT/<seq>, a link that leads out
            # of the root), and under a linked sequence or frame folder
            hit = next((link for real, link in linked if _inside(ident[0], real)), False)
            if hit is not False or lexically_inside(path, folder):
                part = f" (under its folder {hit}, a link)" if hit else ""
                raise UserError(f"{flag} {path} is inside {what} {folder}{part}: jaxstaple does not write into a "
                                f"dataset; choose a place outside it")
    for what, folder in frame_folders:
        real = os.path.realpath(folder)
        for flag, path, ident in outs:
            if pathlib.Path(path).suffix.lower() in IMAGE_SUFFIXES and os.path.dirname(ident[0]) == real:
                raise UserError(f"{flag} {path} is a picture in {what} {folder}: it would be read as a frame; "
                                f"write it elsewhere")
