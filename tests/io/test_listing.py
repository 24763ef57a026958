"""io/listing.py, the one frame lister: folders and globs as one sequence, frame numbers
(gaps, a frame twice, stray images, strides), folders with a frame's name; and that every path that
lists frames (track's folders and globs, the loaders) goes through it."""
from __future__ import annotations

import pathlib

import pytest

from jaxstaple.datasets import _io
from jaxstaple.io import listing
from jaxstaple.io.errors import DatasetError, UserError


def touch(folder: pathlib.Path, names) -> pathlib.Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(b"x")
    return folder


def names_of(paths, base: pathlib.Path) -> list[str]:
    return [str(pathlib.Path(p).relative_to(base)) for p in paths]


# ----------------------------------------------------------------------------- frame numbers

@pytest.mark.parametrize(("name", "number"), [("0005.jpg", 5), ("img000303.jpg", 303), ("frame_2_0010.png", 10),
                                              ("cover.jpg", None), ("0.jpg", 0)])
def test_frame_number_is_the_last_integer_of_the_stem(name, number):
    assert listing.frame_number(pathlib.Path(name)) == number


@pytest.mark.parametrize("names", [["0001.jpg", "0002.jpg", "0003.jpg"], ["0001.jpg", "0003.jpg", "0005.jpg"],
                                   ["a.jpg", "c.jpg", "b.jpg"], ["0.jpg", "1.jpg"], ["0007.jpg"], []])
def test_one_series_passes(names):
    listing.check_frame_numbers([pathlib.Path(n) for n in names], "src")


@pytest.mark.parametrize(("names", "says"), [
    (["0001.jpg", "0002.jpg", "0004.jpg"], r"frame 0003\.jpg is missing \(numbers jump from 0002\.jpg to 0004\.jpg\)"),
    (["0001.jpg", "0003.jpg", "0004.jpg"], r"frame 0002\.jpg is missing"),     # stride 1 from the smallest step
    (["0003.jpg", "0003.png"], r"two files for frame 3 \(0003\.jpg, 0003\.png\)"),
    (["0002.jpg", "0001.jpg"], r"frame numbers go back from 0002\.jpg to 0001\.jpg"),
    (["0001.jpg", "0002.jpg", "cover.jpg"], r"cover\.jpg has no frame number among numbered frames"),
])
def test_numbering_defects_are_refused_naming_the_frame(names, says):
    with pytest.raises(DatasetError, match=says):
        listing.check_frame_numbers([pathlib.Path(n) for n in names], "src")


def test_the_loaders_use_the_same_check():
    """datasets/_io re-exports io/listing's functions: one check, not two copies."""
    assert _io.check_frame_numbers is listing.check_frame_numbers
    assert _io.select_frames is listing.select_frames
    assert _io.frame_number is listing.frame_number


def test_select_frames_by_number_and_missing_first():
    frames = [pathlib.Path(n) for n in ("0001.jpg", "0002.jpg", "0003.jpg", "0004.jpg")]
    assert [p.name for p in listing.select_frames(frames, 2, 2, "src")] == ["0002.jpg", "0003.jpg"]
    with pytest.raises(DatasetError, match=r"frame 0005\.jpg \(the sequence's first, frame 5\) is missing"):
        listing.select_frames(frames + [pathlib.Path("0006.jpg")], 5, 1, "src")


# ----------------------------------------------------------------------------- folders

def test_list_frames_natural_order_hidden_left_out(tmp_path):
    touch(tmp_path, ["1.jpg", "2.jpg", "10.jpg", ".3.jpg", "notes.txt", "4.PNG"])
    assert [p.name for p in listing.list_frames(tmp_path)] == ["1.jpg", "2.jpg", "4.PNG", "10.jpg"]


def test_a_folder_with_a_frame_name_is_refused(tmp_path):
    # before (e4c19d0): skipped without a word (a hole where frame 5 is)
    touch(tmp_path, ["0004.jpg", "0006.jpg"])
    (tmp_path / "0005.jpg").mkdir()
    with pytest.raises(DatasetError, match=r"0005\.jpg is a folder, not a frame file"):
        listing.list_frames(tmp_path)


def test_a_fifo_with_a_frame_name_is_refused(tmp_path):
    # before (abf1351, the hostile round's F-444): `track` over 0001-0003.jpg and a fifo named 0004.jpg
    # wrote 3 boxes, exit 0: the fifo was left out without a word (a folder of that name was refused)
    import os
    touch(tmp_path, ["0001.jpg", "0002.jpg", "0003.jpg"])
    os.mkfifo(tmp_path / "0004.jpg")
    with pytest.raises(DatasetError, match=r"0004\.jpg is not a regular file \(a fifo"):
        listing.list_frames(tmp_path)
    with pytest.raises(DatasetError, match=r"0004\.jpg is not a regular file"):
        listing.list_glob_frames(str(tmp_path / "*.jpg"))


def test_a_folder_without_a_frame_name_is_ignored(tmp_path):
    touch(tmp_path, ["0001.jpg", "0002.jpg"])
    (tmp_path / "thumbs").mkdir()
    assert len(listing.list_sequence_frames(tmp_path)) == 2


def test_list_sequence_frames_checks_the_whole_folder(tmp_path):
    # before (e4c19d0): `track` listed the folder without the loaders' check: 0005.jpg missing, exit 0
    touch(tmp_path, [f"{i:04d}.jpg" for i in (1, 2, 3, 4, 6, 7)])
    with pytest.raises(DatasetError, match=r"frame folder .*: frame 0005\.jpg is missing .*wrong box lines"):
        listing.list_sequence_frames(tmp_path)


def test_list_sequence_frames_takes_a_valid_folder_as_list_frames_does(tmp_path):
    touch(tmp_path, [f"{i}.jpg" for i in range(12)])
    assert listing.list_sequence_frames(tmp_path) == listing.list_frames(tmp_path)


def test_errors_are_user_errors(tmp_path):
    """The CLI turns a UserError into one line and exit 2 (DatasetError is one)."""
    assert issubclass(DatasetError, UserError)


# ----------------------------------------------------------------------------- globs

def test_glob_in_one_folder_orders_as_the_folder(tmp_path):
    touch(tmp_path, ["1.jpg", "2.jpg", "10.jpg", "3.jpg", "4.jpg", "5.jpg", "6.jpg", "7.jpg", "8.jpg", "9.jpg"])
    globbed = listing.list_glob_frames(str(tmp_path / "*.jpg"))
    assert globbed == listing.list_frames(tmp_path)


def test_glob_over_folders_is_natural_order_of_the_whole_path(tmp_path):
    """part1, part2, part10 (natural order of the whole path; plain sorting would put part10 second and
    then be refused: its numbers 5, 6 come before part2's 3, 4)."""
    touch(tmp_path, [f"part{p}/{n:04d}.jpg" for p, ns in ((1, (1, 2)), (2, (3, 4)), (10, (5, 6))) for n in ns])
    got = names_of(listing.list_glob_frames(str(tmp_path / "part*" / "*.jpg")), tmp_path)
    assert got == ["part1/0001.jpg", "part1/0002.jpg", "part2/0003.jpg", "part2/0004.jpg", "part10/0005.jpg",
                   "part10/0006.jpg"]


def test_glob_same_frame_number_in_two_folders_is_ambiguous(tmp_path):
    # before (e4c19d0): sorted by file name only: partA/0001, partB/0001, partA/0002, ...
    touch(tmp_path, [f"part{p}/{n:04d}.jpg" for p in "AB" for n in (1, 2, 3)])
    with pytest.raises(DatasetError, match=r"matches frame 1 in two folders \(.*partA/0001\.jpg, .*partB/0001\.jpg\)"):
        listing.list_glob_frames(str(tmp_path / "*" / "*.jpg"))


def test_glob_unnumbered_files_over_folders_go_by_path(tmp_path):
    """No numbers in the file names: the folders' names carry the order ('0001/frame.jpg')."""
    touch(tmp_path, [f"{k}/frame.jpg" for k in (1, 2, 10)])
    got = names_of(listing.list_glob_frames(str(tmp_path / "*" / "frame.jpg")), tmp_path)
    assert got == ["1/frame.jpg", "2/frame.jpg", "10/frame.jpg"]


def test_glob_of_a_bracket_folder_is_taken_literally(tmp_path):
    touch(tmp_path / "seq[1]", ["0001.jpg", "0002.jpg"])
    assert len(listing.list_glob_frames(str(tmp_path / "seq[1]" / "*.jpg"))) == 2


def test_glob_matching_nothing_is_empty(tmp_path):
    assert listing.list_glob_frames(str(tmp_path / "*.jpg")) == []


def test_glob_broken_symlink_is_named(tmp_path):
    touch(tmp_path, ["0001.jpg"])
    (tmp_path / "0002.jpg").symlink_to(tmp_path / "nowhere")
    with pytest.raises(DatasetError, match=r"0002\.jpg is a broken symbolic link"):
        listing.list_glob_frames(str(tmp_path / "*.jpg"))


# ----------------------------------------------------------------------------- every path goes through it

def test_track_sources_use_the_one_lister(tmp_path, monkeypatch):
    """open_source's folder and glob paths call io.listing (a spy counts the calls)."""
    from jaxstaple.io import frames
    calls = []
    real_seq, real_glob = listing.list_sequence_frames, listing.list_glob_frames
    monkeypatch.setattr(frames, "list_sequence_frames", lambda f: calls.append("folder") or real_seq(f))
    monkeypatch.setattr(frames, "list_glob_frames", lambda p: calls.append("glob") or real_glob(p))
    touch(tmp_path, ["0001.jpg", "0002.jpg"])
    frames.open_source(str(tmp_path))
    frames.open_source(str(tmp_path / "*.jpg"))
    assert calls == ["folder", "glob"]
