#!/usr/bin/env python3
"""PyTorch eager timings of the official HOPE-Net on the shapes of hope-model's benches.

The model is the official one, imported from a HOPE checkout given with --hope (none of its code
is copied here): `models.hopenet.HopeNet` with its ResNet50 encoder, and HOPE-Net-ResNet10 built
from the same modules (`models.resnet.resnet10(num_classes=58)` and `GraphNet(514, 2)`, what
the paper reports). One training step is what the official `HOPE.py` runs: forward, the three
MSE terms summed, backward, Adam (lr 1e-3, PyTorch's eps 1e-8).

    python3 pytorch_hopenet.py --hope /path/to/HOPE [--threads 2] [--quick] [--frames DIR]

With --frames, also the official input pipeline on the JPEGs in DIR: `PIL.Image.open(..)
.convert("RGB")`, torchvision's `Resize((224, 224))` and `ToTensor()` (what the official loader
runs per frame), in one process and in a pool of --threads processes (what a DataLoader with that
many workers does), in frames per second.

Prints one JSON object: medians in milliseconds per row id (the ids of benches/model.rs), and
frames per second for the pipeline rows.
"""
import argparse
import glob
import json
import multiprocessing
import os
import statistics
import sys
import time


def median_ms(fn, warmup, reps):
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)


def load_frame(path):
    """The official loader's transform of one frame."""
    from PIL import Image
    from torchvision import transforms

    image = Image.open(path).convert("RGB")
    return transforms.ToTensor()(transforms.Resize((224, 224))(image))


def pipeline_fps(paths, processes, reps):
    """Best frames/s over `reps` passes through all of `paths`."""
    best = 0.0
    pool = multiprocessing.Pool(processes) if processes > 1 else None
    try:
        for _ in range(reps + 1):  # the first pass warms the page cache and the imports
            t = time.perf_counter()
            if pool is None:
                for p in paths:
                    load_frame(p)
            else:
                pool.map(load_frame, paths, chunksize=1)
            best = max(best, len(paths) / (time.perf_counter() - t))
    finally:
        if pool is not None:
            pool.close()
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hope", required=True, help="a checkout of github.com/bardiadoosti/HOPE")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--frames", help="a folder of JPEGs for the input-pipeline rows")
    ap.add_argument("--skip-model", action="store_true", help="only the input-pipeline rows")
    args = ap.parse_args()
    sys.path.insert(0, args.hope)
    import torch
    from models.graphunet import GraphNet
    from models.hopenet import HopeNet
    from models.resnet import resnet10

    # The official modules put their adjacency matrices on the GPU (`.cuda()`): keep them on the CPU.
    torch.Tensor.cuda = lambda self, *a, **k: self
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    reps = 3 if args.quick else 10

    def hopenet10():
        m = HopeNet()
        m.resnet = resnet10(pretrained=False, num_classes=29 * 2)
        m.graphnet = GraphNet(in_features=514, out_features=2)
        return m

    out = {"torch": torch.__version__, "threads": torch.get_num_threads()}
    if args.frames:
        import torchvision

        out["torchvision"] = torchvision.__version__
        paths = sorted(glob.glob(os.path.join(args.frames, "*.jpg")))
        if not paths:
            sys.exit("--frames %s: no .jpg files" % args.frames)
        # One torch thread per worker, as in a DataLoader's workers.
        torch.set_num_threads(1)
        out["pipeline/jpeg1080_to_224_fps_1thread"] = pipeline_fps(paths, 1, reps)
        out["pipeline/jpeg1080_to_224_fps_%dthreads" % args.threads] = pipeline_fps(
            paths, args.threads, reps
        )
        torch.set_num_threads(args.threads)
    if args.skip_model:
        json.dump(out, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return
    m10 = hopenet10().eval()
    with torch.no_grad():
        for b in (1, 16):
            x = torch.randn(b, 3, 224, 224)
            out["hopenet_resnet10/forward_b%d" % b] = median_ms(lambda: m10(x), 2, reps)
        m50 = HopeNet().eval()
        x = torch.randn(1, 3, 224, 224)
        out["hopenet_resnet50/forward_b1"] = median_ms(lambda: m50(x), 2, reps)

    m = hopenet10().train()
    opt = torch.optim.Adam(m.parameters(), lr=1e-3)
    mse = torch.nn.MSELoss()
    x = torch.randn(8, 3, 224, 224)
    y2 = torch.randn(8, 29, 2)
    y3 = torch.randn(8, 29, 3)

    def step():
        opt.zero_grad()
        p2i, p2, p3 = m(x)
        loss = mse(p2i, y2) + mse(p2, y2) + mse(p3, y3)
        loss.backward()
        opt.step()

    out["hopenet_resnet10/train_step_b8"] = median_ms(step, 2, reps)
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
