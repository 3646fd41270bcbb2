"""DexYCB's HPE evaluator run as written, for comparison with `cargo xtask score --protocol
dexycb`: the toolkit's own `HPEEvaluator(split).evaluate(results)` on a tree, its three rows
printed as JSON.

  python dexycb_hpe_official.py --toolkit DEX_YCB_TOOLKIT_CHECKOUT --tree DIR --split s0_test \
      --results FILE

The checkout needs its `freihand` submodule (github lmb-freiburg/freihand) and the evaluator's
imports: numpy, PyYAML, scipy, matplotlib, tabulate, scikit-image and open3d (FreiHAND's
eval.py imports them at the top; the HPE path uses only numpy and scipy). Nothing of either
repository is copied here. The evaluator caches its ground truth in <toolkit>/results/; this
script removes that cache first, so each run reads the tree. With numpy ≥ 2.4 it restores
`np.trapz` (removed; the evaluator's AUC calls it) as `np.trapezoid`, the same function, and
it skips FreiHAND's `createHTML` (Python 2 code that raises after the numbers are computed).
"""
import argparse
import json
import os
import sys


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--toolkit", required=True)
    ap.add_argument("--tree", required=True)
    ap.add_argument("--split", default="s0_test")
    ap.add_argument("--results", required=True)
    a = ap.parse_args()
    os.environ["DEX_YCB_DIR"] = os.path.abspath(a.tree)
    sys.path.insert(0, os.path.abspath(a.toolkit))
    cache = os.path.join(a.toolkit, "results", f"anno_hpe_{a.split}.pkl")
    if os.path.exists(cache):
        os.remove(cache)
    os.makedirs(os.path.join(a.toolkit, "results"), exist_ok=True)
    import numpy as np

    if not hasattr(np, "trapz"):
        # numpy 2.4 removed the name FreiHAND's EvalUtil calls; `trapezoid` is the same function.
        np.trapz = np.trapezoid
    from dex_ycb_toolkit import hpe_eval
    from dex_ycb_toolkit.hpe_eval import HPEEvaluator

    # FreiHAND's createHTML (the PCK-curve page, after the numbers) is Python 2 code
    # (`bytes.encode('base64')`) and raises on Python 3: skip the page, keep the numbers.
    hpe_eval.createHTML = lambda *args, **kwargs: None

    out = os.path.join(os.path.dirname(os.path.abspath(a.results)), "official")
    os.makedirs(out, exist_ok=True)
    results = HPEEvaluator(a.split).evaluate(a.results, out_dir=out)
    print(json.dumps({k: {m: float(v) for m, v in r.items()} for k, r in results.items()}))


if __name__ == "__main__":
    main()
