#!/usr/bin/env python3
"""The stripe harmonics a capture of a plane records, free of the renderer's noise.

For each pixel of a central window, the DFT of its stripe profile over the P phases,
rotated by the pixel's own projector phase (from the manifest's pinholes and the plane
z = 0 the cases put through the look-at point), then averaged over the window: noise
averages out instead of lifting the magnitudes, so a path tracer's capture at a few
hundred samples per pixel gives |H_k| / H_0 to about 0.5 %. Compare two captures of the
same rig (Mitsuba's and `dipolar simulate`'s of a scene with the same pinholes): the
difference is the model's, not the fit's.

Usage:
    harmonics.py CAPTURE [CAPTURE ...] [--window W H] [--harmonics N]

Frames must be EXR (`frame_encoding` "exr"), one exposure; the plane must be z = 0
(the `plane0-*` cases).
"""

import argparse
import json
import os

import numpy as np


def pinhole(record):
    axes = np.array(record["world_from_view"]).T  # columns: right, down, forward
    return axes, np.array(record["position_mm"]), record["focal_px"], np.array(record["centre_px"])


def aligned(capture, window, harmonics):
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    with open(os.path.join(capture, "capture.json")) as f:
        m = json.load(f)
    pats = m["patterns"]
    if pats["orientation"] != "vertical":
        raise SystemExit(f"{capture}: vertical stripes only")
    period = pats["stripe_width"] + pats["stripe_gap"]
    rc, oc, fc, cc = pinhole(m["camera"])
    rp, op, fp, cp = pinhole(m["projector"])
    w, h = m["camera"]["resolution"]
    xs = np.arange(w // 2 - window[0] // 2, w // 2 + window[0] // 2)
    ys = np.arange(h // 2 - window[1] // 2, h // 2 + window[1] // 2)
    x, y = np.meshgrid(xs + 0.5, ys + 0.5)
    rays = np.stack([(x - cc[0]) / fc, (y - cc[1]) / fc, np.ones_like(x)], -1) @ rc.T
    points = oc + (-oc[2] / rays[..., 2])[..., None] * rays  # on the plane z = 0
    view = (points - op) @ rp
    u = cp[0] + fp * view[..., 0] / view[..., 2]  # each pixel's projector column
    files = {f["pattern"]: f["file"] for f in m["frames"] if f["exposure_index"] == 0}
    digits = max(2, len(str(period - 1)))
    stack = []
    for k in range(period):
        image = np.array(mi.Bitmap(os.path.join(capture, files[f"stripe-{k:0{digits}d}"])))[:, :, :3]
        stack.append(image[ys[0] : ys[-1] + 1, xs[0] : xs[-1] + 1].astype(float))
    spectrum = np.fft.fft(np.array(stack), axis=0)  # reading k sees f(u - k)
    n = np.arange(period)[:, None, None, None]
    rotated = spectrum * np.exp(2j * np.pi * n * u[None, :, :, None] / period)
    mean = rotated.mean(axis=(1, 2))
    return np.abs(mean[1 : harmonics + 1] / mean[0:1]).T  # channels x harmonics


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("captures", nargs="+")
    ap.add_argument("--window", nargs=2, type=int, default=[24, 20], metavar=("W", "H"))
    ap.add_argument("--harmonics", type=int, default=6)
    args = ap.parse_args()
    print("capture | channel | |H_k| / H_0, k = 1 .. %d" % args.harmonics)
    for capture in args.captures:
        for name, row in zip("RGB", aligned(capture, args.window, args.harmonics)):
            print(f"{capture} | {name} | " + " ".join(f"{v:.4f}" for v in row))


if __name__ == "__main__":
    main()
