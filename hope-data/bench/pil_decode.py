"""Pillow's side of `cargo bench -p hope-data --bench decode`: the official loader's steps on
the bench's frame (`PIL.Image.open(..).convert("RGB")`, then `Resize((224, 224))` as torchvision
runs it on a PIL image, i.e. Pillow's bilinear resize, then `ToTensor()` as its numpy
equivalent), best of 20, one thread. Usage: `python pil_decode.py FRAME.jpg` (the bench writes
its frame to the system's temporary folder: `hope-bench-decode/frame.jpg`).
"""
import sys, time
import numpy as np
from PIL import Image
path = sys.argv[1]
def best(fn, n=20):
    fn(); t = min((lambda s: (fn(), time.perf_counter() - s)[1])(time.perf_counter()) for _ in range(n)); return t
def decode():
    with Image.open(path) as im: im.convert("RGB").load()
def pipeline():
    with Image.open(path) as im:
        x = im.convert("RGB").resize((224, 224), Image.BILINEAR)
        a = np.asarray(x, dtype=np.uint8).transpose(2, 0, 1).astype(np.float32) / 255.0
def pipeline_draft():
    with Image.open(path) as im:
        im.draft("RGB", (224, 224))
        x = im.convert("RGB").resize((224, 224), Image.BILINEAR)
        a = np.asarray(x, dtype=np.uint8).transpose(2, 0, 1).astype(np.float32) / 255.0
for name, fn in [("decode", decode), ("decode+resize+totensor", pipeline), ("draft+resize+totensor", pipeline_draft)]:
    t = best(fn); print(f"PIL {name}: {t*1e3:.1f} ms = {1/t:.1f} frames/s")
