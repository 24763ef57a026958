"""experiments/selection.py's fold logic and experiments/devset.py's grouping, on synthetic scores:
no tracking, no data. The folds keep a source video's clips together, are fixed by the seed, and a fold's
own scores never enter the choice that scores it."""
import importlib.util
import pathlib
import sys

import pytest

EXPERIMENTS = pathlib.Path(__file__).resolve().parents[2] / "experiments"


def _load(name):
    # by path, under a private name: experiments/ is not a package
    spec = importlib.util.spec_from_file_location(f"_experiments_{name}", EXPERIMENTS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod        # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def sel():
    return _load("selection")


@pytest.fixture(scope="module")
def devset():
    return _load("devset")


def _groups():
    """20 sequences in 13 videos: two videos of 3 clips, three of 2, eight alone."""
    g = {}
    for v, n in [("a", 3), ("b", 3), ("c", 2), ("d", 2), ("e", 2)] + [(f"s{i}", 1) for i in range(8)]:
        for j in range(n):
            g[f"{v}_{j}"] = v
    return g


def test_folds_keep_each_video_on_one_side_and_cover_every_fold(sel):
    groups = _groups()
    for seed in range(5):
        folds = sel.make_folds(groups, 4, seed)
        assert set(folds) == set(groups)
        for video in set(groups.values()):
            assert len({folds[n] for n in groups if groups[n] == video}) == 1, video
        sizes = [sum(f == i for f in folds.values()) for i in range(4)]
        # largest-first dealing to the smallest fold: sizes differ by at most the largest group (3)
        assert min(sizes) >= 1 and max(sizes) - min(sizes) <= 3, sizes


def test_folds_are_fixed_by_the_seed(sel):
    groups = _groups()
    assert sel.make_folds(groups, 4, 7) == sel.make_folds(dict(reversed(list(groups.items()))), 4, 7)
    # the seed matters: over a few seeds the assignment is not always the same
    assert len({tuple(sorted(sel.make_folds(groups, 4, s).items())) for s in range(6)}) > 1


def test_folds_spread_each_dataset_row(sel):
    groups = {f"q{i}": f"q{i}" for i in range(12)}
    strata = {f"q{i}": ("uav" if i < 8 else "otb") for i in range(12)}
    folds = sel.make_folds(groups, 4, 3, strata=strata)
    for f in range(4):
        assert sum(folds[n] == f and strata[n] == "uav" for n in folds) == 2
        assert sum(folds[n] == f and strata[n] == "otb" for n in folds) == 1


def test_too_few_videos_for_k_folds_is_refused(sel):
    with pytest.raises(ValueError, match="3 source videos cannot fill 4 folds"):
        sel.make_folds({"x": "a", "y": "b", "z": "c", "w": "c"}, 4, 0)


def test_out_of_fold_choice_never_sees_its_fold(sel):
    groups = _groups()
    folds = sel.make_folds(groups, 4, 0)
    scores = {"base": {n: (0.5, 0.4) for n in folds}, "other": {n: (0.4, 0.3) for n in folds}}
    seen = []

    def spy(candidates, sc, train, criterion):
        seen.append(set(train))
        return sel.choose(candidates, sc, train, criterion)

    result = sel.out_of_fold(["base", "other"], scores, folds, chooser=spy)
    assert len(seen) == 4
    for f, train in enumerate(seen):
        held = {n for n in folds if folds[n] == f}
        assert not train & held and train | held == set(folds)
    assert result.chosen == {f: "base" for f in range(4)}


def test_a_candidate_good_only_on_the_held_fold_is_not_chosen_for_it(sel):
    # "leak" is perfect on fold 0 and poor elsewhere: over all 20 sequences it beats "base" (a choice that
    # saw fold 0 would take it there), but chosen without fold 0 it loses, and fold 0 is scored by "base"
    folds = sel.make_folds(_groups(), 4, 0)
    f0 = {n for n in folds if folds[n] == 0}
    scores = {"base": {n: (0.3, 0.2) for n in folds},
              "leak": {n: ((1.0, 0.8) if n in f0 else (0.0, 0.0)) for n in folds}}
    mean = lambda label, names: sum(scores[label][n][0] for n in names) / len(names)
    assert sel.choose(["base", "leak"], scores, sorted(folds)) == ("leak" if mean("leak", folds) > 0.3 else "base")
    result = sel.out_of_fold(["base", "leak"], scores, folds)
    assert result.chosen[0] == "base"
    assert all(result.scores[n] == (0.3, 0.2) and result.source[n] == "base" for n in f0)
    # the other folds' choice saw fold 0's perfect scores: leak wins there iff its training mean beats 0.3
    for f in (1, 2, 3):
        train = [n for n in folds if folds[n] != f]
        assert result.chosen[f] == ("leak" if mean("leak", train) > 0.3 else "base")


def test_ties_go_to_auc_then_to_the_first_listed(sel):
    names = ["x", "y"]
    scores = {"a": {"x": (0.5, 0.3), "y": (0.5, 0.3)}, "b": {"x": (0.5, 0.4), "y": (0.5, 0.3)},
              "c": {"x": (0.5, 0.4), "y": (0.5, 0.3)}}
    assert sel.choose(["a", "b", "c"], scores, names) == "b"
    assert sel.choose(["c", "b", "a"], scores, names) == "c"
    assert sel.choose(["a", "b"], {"a": {"x": (0.9, 0.1), "y": (0.9, 0.1)}, "b": scores["b"]}, names, "auc") == "b"


def test_a_candidate_without_every_result_is_refused(sel):
    folds = {"x": 0, "y": 1}
    with pytest.raises(ValueError, match="late has no result for y"):
        sel.out_of_fold(["base", "late"], {"base": {"x": (1, 1), "y": (1, 1)}, "late": {"x": (1, 1)}}, folds)
    with pytest.raises(ValueError, match="criterion"):
        sel.out_of_fold(["base"], {"base": {"x": (1, 1), "y": (1, 1)}}, folds, criterion="speed")


def test_source_video_from_both_sets_meta_layouts(devset):
    # ../shared/data/sequences writes img_dir_in_repo, the extra set image_dir (as in their meta.json files)
    metas = {
        "Jogging-1": {"image_dir": "trackers/MUSTer/Jogging/img", "dataset": "OTB100"},
        "Jogging-2": {"image_dir": "trackers/MUSTer/Jogging/img", "dataset": "OTB100"},
        "group2_1": {"image_dir": "UAV123_10fps/data_seq/group2", "dataset": "UAV123_10fps"},
        "group2_2": {"img_dir_in_repo": "UAV123_10fps/data_seq/group2", "dataset": "UAV123_10fps"},
        "Dog1": {"image_dir": "x/sequences/dog1/imgs", "dataset": "OTB100"},
        "yamaha": {"image_dir": "demo_sequences/yamaha/color", "dataset": "VOT-LT"},
        "aftertree": {"image_dir": "seq/aftertree/visible", "dataset": "RGBT234 (visible)"},
        "S1606": {"image_dir": "IBRI_v2/seq/S1606", "dataset": "UAVDT"},
        "Gull2": {"img_dir_in_repo": "DTB70/Gull2/img", "dataset": "DTB70"},
        "bag": {"img_dir_in_repo": "code/bag", "dataset": "VOT (bag; GT likely VOT2016+ re-annotation)"},
    }
    video = {n: devset.source_video(m, n) for n, m in metas.items()}
    assert video["Jogging-1"] == video["Jogging-2"] == "jogging"
    assert video["group2_1"] == video["group2_2"] == "group2"
    assert (video["Dog1"], video["yamaha"], video["aftertree"]) == ("dog1", "yamaha", "aftertree")
    assert len(set(video.values())) == len(metas) - 2
    assert devset.source_video({}, "Alone") == "alone"
    rows = {n: devset.dataset_row(m) for n, m in metas.items()}
    assert rows == {"Jogging-1": "OTB", "Jogging-2": "OTB", "group2_1": "UAV123_10fps", "group2_2": "UAV123_10fps",
                    "Dog1": "OTB", "yamaha": "other", "aftertree": "other", "S1606": "UAVDT", "Gull2": "DTB70",
                    "bag": "other"}


def test_link_root_joins_the_roots_first_wins_and_is_resumable(tmp_path, monkeypatch):
    """accuracy.link_root (selection.py --eval-out): one folder of links to every sequence folder of both
    roots, the first root winning a name that both hold; a second call changes nothing."""
    monkeypatch.syspath_prepend(str(EXPERIMENTS))
    acc = _load("accuracy")
    a, b = tmp_path / "a", tmp_path / "b"
    for root, names in ((a, ["x", "y"]), (b, ["y", "z"])):
        for n in names:
            (root / n / "img").mkdir(parents=True)
            (root / n / "meta.json").write_text(f'{{"root": "{root.name}"}}')
    (b / "notes.txt").write_text("not a sequence")
    out = acc.link_root([str(a), str(b), str(tmp_path / "missing")], tmp_path / "joined")
    assert sorted(p.name for p in out.iterdir()) == ["x", "y", "z"]
    assert all(p.is_symlink() for p in out.iterdir())
    assert (out / "y").resolve() == (a / "y").resolve()
    acc.link_root([str(a), str(b)], tmp_path / "joined")
    assert sorted(p.name for p in out.iterdir()) == ["x", "y", "z"]
