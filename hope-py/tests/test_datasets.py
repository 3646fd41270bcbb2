"""prepare and check from Python write and say what `cargo xtask prepare|check` do, and the
FPHA export equals the official make_data.py on the committed fixture tree.

The comparisons with the command need the xtask binary: $HOPE_XTASK, else target/debug/xtask
(which `cargo xtask …` builds), else it is built here with `cargo build -p xtask`."""
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import hope_rs

ROOT = pathlib.Path(__file__).resolve().parents[2]
FPHA_OFFICIAL = ROOT / "hope-data/tests/fixtures/fpha_official"
NPY_STEMS = ("images", "points2d", "points3d")
PARTS = ("train", "val", "test")


@pytest.fixture(scope="module")
def xtask():
    env = os.environ.get("HOPE_XTASK")
    if env:
        return pathlib.Path(env)
    binary = ROOT / "target/debug/xtask"
    if not binary.is_file():
        subprocess.run(["cargo", "build", "-q", "-p", "xtask"], cwd=ROOT, check=True)
    return binary


def run(xtask, *args, check=True):
    return subprocess.run([str(xtask), *map(str, args)], capture_output=True, text=True, check=check).stdout


def same_files(a, b):
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir())
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    return names


def test_fpha_prepare_equals_the_official_script(tmp_path):
    tree = FPHA_OFFICIAL / "tree"
    summary = hope_rs.fpha.prepare(tree, tmp_path, obb="min-volume")
    assert summary["frames"] == {"train": 16, "val": 16, "test": 16}
    assert summary["skipped"] == [] and summary["refused_parts"] == []
    assert summary["obb"] == "min-volume"
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    for part in PARTS:
        images = [p.removeprefix(f"{tree}/") for p in np.load(tmp_path / f"images-{part}.npy")]
        assert images == list(np.load(FPHA_OFFICIAL / f"expected/images-{part}.npy"))
        for stem in ("points2d", "points3d"):
            ours = np.load(tmp_path / f"{stem}-{part}.npy")
            want = np.load(FPHA_OFFICIAL / f"expected/{stem}-{part}.npy")
            np.testing.assert_allclose(ours, want, rtol=0, atol=1e-6)


def test_fpha_prepare_writes_what_the_command_writes(tmp_path, xtask):
    tree = tmp_path / "fpha"
    run(xtask, "synth", "fpha", "--out", tree, "--quirks")
    py, cli = tmp_path / "py", tmp_path / "cli"
    summary = hope_rs.fpha.prepare(tree, py, obb="aabb", split="cross-subject")
    run(xtask, "prepare", "fpha", "--root", tree, "--out", cli, "--obb", "aabb", "--split", "cross-subject")
    names = same_files(py, cli)
    assert names == sorted([f"{s}-{p}.npy" for s in NPY_STEMS for p in PARTS] + ["summary.json"])
    # The quirky tree has frames without a pose line: reported, with the file named.
    assert summary["skipped_frames"] == len(summary["skipped"]) > 0
    assert all("object_pose.txt" in s["reason"] or "skeleton" in s["reason"] for s in summary["skipped"])
    with pytest.raises(ValueError, match="--strict"):
        hope_rs.fpha.prepare(tree, tmp_path / "strict", strict=True)
    with pytest.raises(ValueError, match="obb"):
        hope_rs.fpha.prepare(tree, py, obb="sphere")


def test_ho3d_prepare_and_check_match_the_command(tmp_path, xtask):
    tree = tmp_path / "ho3d"
    run(xtask, "synth", "ho3d", "--out", tree, "--quirks")
    py, cli = tmp_path / "py", tmp_path / "cli"
    summary = hope_rs.ho3d.prepare(tree, py)
    run(xtask, "prepare", "ho3d", "--root", tree, "--out", cli)
    names = same_files(py, cli)
    assert "wrist_only-test.npy" in names
    assert summary["frames"]["test"] > 0 and summary["skipped_frames"] > 0
    assert summary["dtype_points3d"]["train"] in ("float32", "float64")
    report = hope_rs.ho3d.check(tree, models=tree / "models")
    assert report["ok"] and report["errors"] == []
    assert report["corner_check_max_m"] < 1e-6
    assert report["text"] in run(xtask, "check", "ho3d", "--root", tree, "--models", tree / "models")
    (tree / "train/MC6/meta/0001.pkl").write_bytes(b"\x80\x04not a pickle")
    broken = hope_rs.ho3d.check(tree)
    assert not broken["ok"] and "0001.pkl" in broken["errors"][0]


def test_obman_prepare_and_check_match_the_command(tmp_path, xtask):
    tree, shapenet = tmp_path / "obman", tmp_path / "ShapeNetCore.v2"
    run(xtask, "synth", "obman", "--out", tree, "--shapenet", shapenet, "--quirks")
    py, cli = tmp_path / "py", tmp_path / "cli"
    summary = hope_rs.obman.prepare(tree, shapenet, py)
    run(xtask, "prepare", "obman", "--root", tree, "--shapenet", shapenet, "--out", cli)
    same_files(py, cli)
    assert summary["skipped_frames"] == 1 and "not found" in summary["skipped"][0]["reason"]
    assert summary["models"] == 1
    report = hope_rs.obman.check(tree, shapenet=shapenet)
    assert report["ok"] and report["frames_without_model"] == 1
    assert report["text"] in run(xtask, "check", "obman", "--root", tree, "--shapenet", shapenet)


def test_a_split_whose_every_frame_is_refused_raises_after_writing_the_summary(tmp_path, xtask):
    tree, shapenet = tmp_path / "obman", tmp_path / "ShapeNetCore.v2"
    run(xtask, "synth", "obman", "--out", tree, "--shapenet", shapenet)
    for model in shapenet.rglob("*.obj"):
        model.unlink()
    with pytest.raises(ValueError, match="every frame of the train split was refused"):
        hope_rs.obman.prepare(tree, shapenet, tmp_path / "out")
    summary = json.loads((tmp_path / "out/summary.json").read_text())
    assert summary["refused_parts"] == ["train", "val", "test"]
    assert all("not found" in s["reason"] for s in summary["skipped"])


def test_a_missing_root_names_it(tmp_path):
    with pytest.raises(ValueError, match="absent-root"):
        hope_rs.ho3d.prepare(tmp_path / "absent-root", tmp_path / "out")
    with pytest.raises(ValueError, match="absent-root"):
        hope_rs.obman.check(tmp_path / "absent-root")


def test_dexycb_prepare_and_check_match_the_command(tmp_path, xtask):
    tree = tmp_path / "dexycb"
    # Subject 7 is s1's validation split.
    run(xtask, "synth", "dexycb", "--out", tree, "--subjects", "7", "--quirks")
    py, cli = tmp_path / "py", tmp_path / "cli"
    summary = hope_rs.dexycb.prepare(tree, py, split="s1", parts=["val"], mirror_left=True)
    run(xtask, "prepare", "dexycb", "--root", tree, "--out", cli, "--split", "s1", "--parts", "val",
        "--mirror-left")
    names = same_files(py, cli)
    assert names == sorted(f"{s}-val.npy" for s in [*NPY_STEMS, "hands", "dataset_index"]) + ["summary.json"]
    assert summary["split_frames"]["val"] == 800 and summary["unlabelled_frames"]["val"] == 8
    assert summary["frames"]["val"] == 800 - 8 - summary["skipped_frames"]
    hands = np.load(py / "hands-val.npy")
    assert (hands == "left").sum() == summary["left_frames"]["val"] == 15 * 8
    index = np.load(py / "dataset_index-val.npy")
    assert index.dtype == np.int64 and np.all(np.diff(index) > 0)
    report = hope_rs.dexycb.check(tree, split="s1")
    # The truncated archive is named; s1's train and test subjects are missing.
    assert not report["ok"] and any("labels_" in e for e in report["errors"])
    assert report["parts"]["val"]["unlabelled"] == 8 and len(report["subjects_missing"]) == 9
    assert report["text"] in run(xtask, "check", "dexycb", "--root", tree, "--split", "s1", check=False)
    with pytest.raises(ValueError, match="split"):
        hope_rs.dexycb.prepare(tree, py, split="s9")


def test_h2o_prepare_and_check_match_the_command(tmp_path, xtask):
    tree = tmp_path / "h2o"
    run(xtask, "synth", "h2o", "--out", tree, "--quirks")
    py, cli = tmp_path / "py", tmp_path / "cli"
    summary = hope_rs.h2o.prepare(tree, py, hand="both")
    run(xtask, "prepare", "h2o", "--root", tree, "--out", cli, "--hand", "both")
    names = same_files(py, cli)
    assert "points3d-both-train.npy" in names and "images-both-test.npy" in names
    assert np.load(py / "points3d-both-val.npy").shape[1:] == (50, 3)
    assert np.load(py / "points3d-val.npy").shape[1:] == (29, 3)
    assert summary["right_unannotated"]["train"] == 1 and summary["no_object"]["train"] == 1
    assert summary["skipped_frames"] == 3
    report = hope_rs.h2o.check(tree)
    assert not report["ok"] and "127 numbers, expected 128" in report["errors"][0]
    assert report["text"] in run(xtask, "check", "h2o", "--root", tree, check=False)
    with pytest.raises(ValueError, match="hand"):
        hope_rs.h2o.prepare(tree, py, hand="third")
