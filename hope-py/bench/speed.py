"""hope_rs against the Python it replaces, measured in one process (ratios only mean something
within one run on these noisy machines).

    python hope-py/bench/speed.py [--quick]

1. load_pickle on the 2,079-byte HO-3D meta (numpy arrays created, call overhead included)
   against CPython's pickle.loads of the same bytes.
2. metrics.score on N×21×3 (mpjpe, per-joint mean and median, the 100-threshold PCK curve and
   its AUC, PCP) against numpy doing the same two ways: as the official FreiHAND/HO-3D
   evaluators do (a numpy pass per keypoint and threshold), and vectorised (sorted errors +
   searchsorted).
"""
import argparse
import pathlib
import pickle
import time

import numpy as np

import hope_rs

ROOT = pathlib.Path(__file__).resolve().parents[2]
META = ROOT / "hope-data/tests/fixtures/pickle/ho3d_meta_np1_p2.pkl"


def best(f, reps, inner):
    """Best of `reps` timings of `inner` calls, seconds per call."""
    out = []
    for _ in range(reps):
        t = time.perf_counter()
        for _ in range(inner):
            f()
        out.append((time.perf_counter() - t) / inner)
    return min(out)


def numpy_score(pred, gt):
    e = np.linalg.norm(pred - gt, axis=-1)  # N×K, mm
    t = np.linspace(0.0, 50.0, 100)
    s = np.sort(e, axis=0)
    curves = np.stack([np.searchsorted(s[:, j], t, side="right") for j in range(e.shape[1])], 1) / e.shape[0]
    aucs = np.trapezoid(curves, t, axis=0) / 50.0
    pose = e.mean(axis=1)
    ps = np.sort(pose)
    pcp = np.searchsorted(ps, t, side="left") / len(pose)
    return {
        "mpjpe_mm": e.mean(axis=0).mean(),
        "median_mm": np.median(e, axis=0).mean(),
        "per_joint_mm": e.mean(axis=0),
        "pck": curves.mean(axis=1),
        "auc": aucs.mean(),
        "pcp": pcp,
        "pcp_auc": np.trapezoid(pcp, t) / 50.0,
    }


def evalutil_score(pred, gt):
    """The same metrics the way the official FreiHAND / HO-3D evaluators compute them
    (`EvalUtil.get_measures`): per keypoint, a numpy pass per threshold."""
    e = np.linalg.norm(pred - gt, axis=-1)
    t = np.linspace(0.0, 50.0, 100)
    curves, aucs, means, medians = [], [], [], []
    for j in range(e.shape[1]):
        ej = e[:, j]
        c = np.array([np.mean(ej <= th) for th in t])
        curves.append(c)
        aucs.append(np.trapezoid(c, t) / 50.0)
        means.append(ej.mean())
        medians.append(np.median(ej))
    pose = e.mean(axis=1)
    pcp = np.array([np.mean(pose < th) for th in t])
    return {"mpjpe_mm": np.mean(means), "auc": np.mean(aucs), "pcp": pcp}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="small sizes (CI: it runs, nothing asserted)")
    a = ap.parse_args()
    data = META.read_bytes()
    assert len(data) == 2079
    inner, reps = (200, 3) if a.quick else (5000, 7)
    t_py = best(lambda: pickle.loads(data, encoding="latin1"), reps, inner)
    t_rs = best(lambda: hope_rs.load_pickle(data), reps, inner)
    print(f"load_pickle, 2,079-byte HO-3D meta: hope_rs {t_rs * 1e6:.1f} µs, "
          f"pickle.loads {t_py * 1e6:.1f} µs  → {t_py / t_rs:.2f}× pickle.loads")

    n = 10_000 if a.quick else 100_000
    rng = np.random.default_rng(0)
    gt = rng.uniform(-150, 150, size=(n, 21, 3))
    pred = gt + rng.normal(scale=15.0, size=gt.shape)
    ours = hope_rs.metrics.score(pred, gt)
    ref = numpy_score(pred, gt)
    assert abs(ours["mpjpe_mm"] - ref["mpjpe_mm"]) < 1e-9 * ref["mpjpe_mm"]
    assert abs(ours["auc"] - ref["auc"]) < 1e-9
    reps = 2 if a.quick else 5
    ev = evalutil_score(pred, gt)
    assert abs(ours["auc"] - ev["auc"]) < 1e-9
    t_np = best(lambda: numpy_score(pred, gt), reps, 1)
    t_ev = best(lambda: evalutil_score(pred, gt), reps, 1)
    t_rs = best(lambda: hope_rs.metrics.score(pred, gt), reps, 1)
    print(f"metrics.score, {n:,}×21×3: hope_rs {t_rs * 1e3:.1f} ms; numpy as the official "
          f"evaluators (EvalUtil) {t_ev * 1e3:.1f} ms → {t_ev / t_rs:.2f}×; vectorised numpy "
          f"(sort + searchsorted) {t_np * 1e3:.1f} ms → {t_np / t_rs:.2f}×")


if __name__ == "__main__":
    main()
