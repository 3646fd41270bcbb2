"""DexYCB to HOPE arrays in Python, on the official toolkit's reading path, for
`cargo xtask bench dexycb` (the baseline it times) and as the independent check of
`prepare dexycb` (`--compare`).

For each part of a setup it builds the toolkit's own `DexYCBDataset(setup, part)` (its YAML
metas, intrinsics and MANO calibrations, its frame order), then for every index `np.load`s the
label archive, skips frames whose `joint_3d` is all -1 (as the HPE evaluator does), and stacks
the 21 joints with the grasped object's 8 box corners (the model's axis-aligned box, or
trimesh's `bounding_box_oriented` with --obb min-volume, in hope-rs' corner order: corner i has
signs (bit 2, bit 1, bit 0) of i on the box axes), moved by `pose_y` and projected with the
camera's colour intrinsics.

  python dexycb_loop.py --toolkit DEX_YCB_TOOLKIT_CHECKOUT --tree DIR --setup s0 --out DIR \
      [--obb aabb|min-volume] [--compare PREPARED_DIR]

Needs numpy and PyYAML (trimesh for min-volume). The toolkit is read from its checkout
(github NVlabs/dex-ycb-toolkit); nothing of it is copied here.
"""
import argparse
import os
import sys
import time

import numpy as np

PARTS = ["train", "val", "test"]


def obj_mesh(path):
    """Vertices and triangles of an OBJ file (`f a/t b/t c/t`), without its materials."""
    v, f = [], []
    with open(path) as fh:
        for line in fh:
            if line.startswith("v "):
                v.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                f.append([int(w.split("/")[0]) - 1 for w in line.split()[1:4]])
    return np.array(v, np.float64), np.array(f, np.int64)


def binary_signs():
    return np.array([[(i >> 2) & 1, (i >> 1) & 1, i & 1] for i in range(8)], np.float64) * 2 - 1


def rest_corners(path, obb):
    v, f = obj_mesh(path)
    if obb == "aabb":
        lo, hi = v.min(0), v.max(0)
        return (lo + hi) / 2 + binary_signs() * (hi - lo) / 2
    import trimesh
    return np.asarray(trimesh.Trimesh(vertices=v, faces=f).bounding_box_oriented.vertices)


def run(ds_class, setup, obb):
    out = {}
    boxes = {}
    for part in PARTS:
        ds = ds_class(setup, part)
        images, p2, p3, index = [], [], [], []
        for idx in range(len(ds)):
            s = ds[idx]
            label = np.load(s["label_file"])
            joint_3d = label["joint_3d"][0]
            if np.all(joint_3d == -1):
                continue
            joint_2d = label["joint_2d"][0]
            pose = label["pose_y"][s["ycb_grasp_ind"]].astype(np.float64)
            oid = s["ycb_ids"][s["ycb_grasp_ind"]]
            if oid not in boxes:
                boxes[oid] = rest_corners(ds.obj_file[oid], obb)
            c3 = boxes[oid] @ pose[:, :3].T + pose[:, 3]
            k = s["intrinsics"]
            c2 = np.stack([k["fx"] * c3[:, 0] / c3[:, 2] + k["ppx"],
                           k["fy"] * c3[:, 1] / c3[:, 2] + k["ppy"]], 1)
            images.append(s["color_file"])
            p3.append(np.concatenate([joint_3d.astype(np.float64), c3]))
            p2.append(np.concatenate([joint_2d.astype(np.float64), c2]))
            index.append(idx)
        out[part] = (images, np.array(p2).reshape(-1, 29, 2), np.array(p3).reshape(-1, 29, 3),
                     np.array(index, np.int64))
    return out


def compare(out, prepared):
    worst = 0.0
    for part, (images, p2, p3, index) in out.items():
        ours = {k: np.load(os.path.join(prepared, f"{k}-{part}.npy"))
                for k in ["images", "points2d", "points3d", "dataset_index"]}
        if len(images) != len(ours["images"]):
            sys.exit(f"{part}: {len(images)} frames from the toolkit, {len(ours['images'])} prepared")
        same = [os.path.realpath(a) == os.path.realpath(b) for a, b in zip(images, ours["images"])]
        if not all(same):
            i = same.index(False)
            sys.exit(f"{part}: frame {i} is {images[i]} by the toolkit, {ours['images'][i]} prepared")
        if not np.array_equal(index, ours["dataset_index"]):
            sys.exit(f"{part}: dataset indices differ")
        if len(images) == 0:
            print(f"{part}: 0 frames")
            continue
        joints = np.array_equal(p3[:, :21], ours["points3d"][:, :21]) and \
            np.array_equal(p2[:, :21], ours["points2d"][:, :21])
        d3 = np.abs(p3[:, 21:] - ours["points3d"][:, 21:]).max()
        d2 = np.abs(p2[:, 21:] - ours["points2d"][:, 21:]).max()
        print(f"{part}: {len(images)} frames, same order and paths; joints equal: {joints}; "
              f"corners max |diff| {d3:.2e} m, {d2:.2e} px")
        if not joints:
            sys.exit(f"{part}: joints differ")
        worst = max(worst, d3)
    return worst


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--toolkit", required=True)
    ap.add_argument("--tree", required=True)
    ap.add_argument("--setup", default="s0")
    ap.add_argument("--out", required=True)
    ap.add_argument("--obb", default="aabb", choices=["aabb", "min-volume"])
    ap.add_argument("--compare")
    a = ap.parse_args()
    os.environ["DEX_YCB_DIR"] = os.path.abspath(a.tree)
    # As a package: the toolkit's own logging.py must not shadow the standard library's.
    sys.path.insert(0, a.toolkit)
    from dex_ycb_toolkit.dex_ycb import DexYCBDataset

    start = time.perf_counter()
    out = run(DexYCBDataset, a.setup, a.obb)
    os.makedirs(a.out, exist_ok=True)
    for part, (images, p2, p3, index) in out.items():
        np.save(os.path.join(a.out, f"images-{part}.npy"), np.array(images))
        np.save(os.path.join(a.out, f"points2d-{part}.npy"), p2)
        np.save(os.path.join(a.out, f"points3d-{part}.npy"), p3)
    elapsed = time.perf_counter() - start
    frames = sum(len(v[0]) for v in out.values())
    print(f"python loop: {frames} frames in {elapsed:.3f} s")
    if a.compare:
        compare(out, a.compare)


if __name__ == "__main__":
    main()
