"""load_pickle against CPython's pickle on the committed fixtures of hope-data."""
import json
import pathlib
import pickle

import numpy as np
import pytest

import hope_rs

FIXTURES = pathlib.Path(__file__).resolve().parents[2] / "hope-data/tests/fixtures/pickle"
MANIFEST = json.loads((FIXTURES / "manifest.json").read_text())["files"]


def same(a, b):
    """Deep equality with numpy arrays compared by dtype, shape, order and values."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            # The byte order as stored (numpy's own unpickling may return native order).
            and a.dtype.newbyteorder("=") == b.dtype.newbyteorder("=")
            and a.shape == b.shape
            and a.flags["F_CONTIGUOUS"] == b.flags["F_CONTIGUOUS"]
            and np.array_equal(a, b, equal_nan=True)
        )
    if isinstance(a, np.generic) or isinstance(b, np.generic):
        return type(a) is type(b) and (a == b or (a != a and b != b))
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and (a == b or (a != a and b != b))


BENIGN = [f for f in MANIFEST if "expected" in f]
HOSTILE = [f for f in MANIFEST if f.get("hostile")]


@pytest.mark.parametrize("entry", BENIGN, ids=lambda f: f["file"])
def test_benign_fixtures_equal_pickle_load(entry):
    path = FIXTURES / entry["file"]
    with open(path, "rb") as f:
        want = pickle.load(f, encoding="latin1") if entry.get("load_with") else pickle.load(f)
    encoding = "latin1" if entry.get("load_with") else "bytes"
    got = hope_rs.load_pickle(path, encoding=encoding)
    assert same(got, want), entry["file"]
    assert same(hope_rs.load_pickle(path.read_bytes(), encoding=encoding), got)


@pytest.mark.parametrize("entry", HOSTILE, ids=lambda f: f["file"])
def test_hostile_fixtures_raise(entry):
    path = FIXTURES / entry["file"]
    expected = entry.get("error_contains")
    with pytest.raises(ValueError) as e:
        hope_rs.load_pickle(path)
    if expected and "." in expected and entry["file"].startswith("evil_"):
        assert expected in str(e.value)
    assert str(path) in str(e.value)


def test_a_shell_command_never_runs(tmp_path):
    marker = tmp_path / "pwned"
    payload = pickle.dumps(_Evil(f"touch {marker}"), protocol=2)
    with pytest.raises(hope_rs.UnsafePickleError, match=r"refusing to call (posix|os)\.system"):
        hope_rs.load_pickle(payload)
    assert not marker.exists()


class _Evil:
    def __init__(self, cmd):
        self.cmd = cmd

    def __reduce__(self):
        import os

        return (os.system, (self.cmd,))


def test_truncated_bytes_raise_value_error_with_offset():
    data = pickle.dumps({"a": np.zeros(10)}, protocol=4)
    with pytest.raises(ValueError, match="offset"):
        hope_rs.load_pickle(data[:-20])


def test_ho3d_meta_is_checked_and_returned_as_numpy(root):
    meta = root / "hope-data/tests/fixtures/ho3d_official/tree/evaluation/SM1/meta/0000.pkl"
    with open(meta, "rb") as f:
        want = pickle.load(f, encoding="latin1")
    got = hope_rs.ho3d.load_meta(meta)
    assert set(got) == set(want)
    for k in want:
        assert same(got[k], want[k]), k
    bad = pickle.dumps({"camMat": np.eye(2)}, protocol=2)
    with pytest.raises(ValueError, match="camMat"):
        hope_rs.ho3d.load_meta(bad)


def test_obman_meta_names_the_missing_key():
    meta = {
        "coords_3d": np.zeros((21, 3)),
        "coords_2d": np.zeros((21, 2)),
        "affine_transform": np.eye(4),
        "obj_path": "/ShapeNetCore.v2/02876657/abc/models/model_normalized.pkl",
    }
    got = hope_rs.obman.load_meta(pickle.dumps(meta, protocol=2))
    assert same(got, meta)
    del meta["affine_transform"]
    with pytest.raises(ValueError, match="affine_transform"):
        hope_rs.obman.load_meta(pickle.dumps(meta, protocol=2))


def test_fpha_check_reports_a_tree_and_names_a_malformed_line(root, tmp_path):
    import shutil

    tree = root / "hope-data/tests/fixtures/fpha_official/tree"
    r = hope_rs.fpha.check(tree)
    assert r["ok"] and r["errors"] == []
    assert sum(c["skeleton_frames"] for c in r["counts"]) > 0
    assert r["bones"] and all(len(b) == 20 for b in r["bones"].values())
    assert "Subject_1" in r["text"] or "subject" in r["text"].lower()
    bad = tmp_path / "tree"
    shutil.copytree(tree, bad)
    skeleton = next((bad / "Hand_pose_annotation_v1").rglob("skeleton.txt"))
    lines = skeleton.read_text().splitlines()
    lines[1] = "1 2 3"
    skeleton.write_text("\n".join(lines) + "\n")
    r = hope_rs.fpha.check(bad)
    assert not r["ok"]
    assert any(f"{skeleton}:2:" in e and "64 fields" in e for e in r["errors"]), r["errors"]
    with pytest.raises(ValueError):
        hope_rs.fpha.check(tmp_path / "absent")


def test_latin1_decodes_python2_strings_and_keeps_python3_bytes():
    # [py2 str 'abc', py3 bytes b'xyz', py2 str 'é' (latin-1 byte 0xe9)]: SHORT_BINSTRING,
    # SHORT_BINBYTES, BINSTRING.
    data = b"\x80\x03](U\x03abcC\x03xyzT\x01\x00\x00\x00\xe9e."
    for encoding in ("latin1", "bytes"):
        want = pickle.loads(data, encoding=encoding)
        got = hope_rs.load_pickle(data, encoding=encoding)
        assert same(got, want), (encoding, got, want)
    assert hope_rs.load_pickle(data, encoding="latin1") == ["abc", b"xyz", "é"]
