"""Output files that never damage what the user already has: the names of 0.x, served from
`jaxstaple.io.outputs` (the one write guard), which now holds them.

A `StagedFile` is written under a short staging name in the target's own folder and renamed over the
target only by `commit()` (os.replace: atomic on one file system), so a run that fails half way
leaves an existing file exactly as it was; it is made only when the target is not a file of the user's
(`outputs.check_replaceable`). `writable_folder` checks a folder before any work starts and says in one
line why it cannot be used. New files get the mode `open()` would give them (0o666 less the umask).
"""
from __future__ import annotations

from .outputs import StagedFile, check_output_file, dangling_link, file_mode, writable_folder

__all__ = ["StagedFile", "writable_folder", "check_output_file", "file_mode", "dangling_link"]
