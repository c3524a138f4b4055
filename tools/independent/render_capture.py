#!/usr/bin/env python3
"""Render a Dipolar capture with Mitsuba 3, a renderer no one on this project wrote.

A volumetric path tracer (Mitsuba's `volpath`, isotropic phase, index-matched `null`
boundary: eta 1.0) lights a homogeneous medium through a `projector` emitter showing
the pattern sequence of docs/pattern-sequence.md, and a pinhole camera records it. The
frames, the reflectance standard and the ground truth (the medium's coefficients where
the camera sees it) are written as a `dipolar-capture/3` directory
(docs/capture-format.md) for `dipolar fit --eta 1.0` to recover. Nothing here comes
from Dipolar's code: the sequence, the pinholes, the manifest and the truth are made
from the documents alone, so the capture checks the fit and the format's contract.

Usage:
    render_capture.py CASE --out DIR [--spp N] [--threads T]
    render_capture.py --list

Conventions that matter (docs/capture-format.md):
- A projector pixel's light is the same in every direction it covers (Dipolar's
  projector: a white pixel gives E = cos(theta) (d0/d)^2). Mitsuba's projector gives
  the same irradiance on its image plane instead (intensity ~ 1/cos^3 off the axis),
  so each texel is scaled by cos^3 of its direction, and the whole by d0^2 / pi
  (Mitsuba's irradiance is pi times the texture), so a surface facing the projector
  at its look-at point receives 1.
- Camera pixel (u, v) covers [u, u+1) x [v, v+1) (a box filter); frames are linear
  readings, here radiance times a fixed gain (the standard calibrates it).
"""

import argparse
import hashlib
import json
import math
import os
import sys
import time

import numpy as np

# The rig (mm): the projector on the axis, the camera beside it, both aimed at the origin.
PROJECTOR = dict(resolution=(1024, 768), fov_x_deg=20.0, position=(0.0, 0.0, 600.0))
CAMERA_POSITION = (80.0, 0.0, 600.0)
# The camera's focal length: 320 pixels over 20 degrees (0.66 mm per pixel at 600 mm).
CAMERA_FOCAL_PX = 160.0 / math.tan(math.radians(10.0))
# Stripes (docs/pattern-sequence.md's default: 8 lit projector columns in 40); Gray codes on columns.
STRIPE_WIDTH, STRIPE_GAP = 8, 32
GAIN = 1.5
REFLECTANCE_STANDARD = 0.99

# Media, (sigma_a, sigma_s') per mm, R G B (Jensen et al. 2001, as docs/reference-values.md).
MEDIA = {
    "skin1": ((0.032, 0.17, 0.48), (0.74, 0.88, 1.01)),
    "skin2": ((0.013, 0.070, 0.145), (1.09, 1.59, 1.79)),
}

# Cases: a surface, a medium and the camera's size in pixels.
CASES = {
    "plane0-skin1": dict(shape="plane", tilt_deg=0.0, medium="skin1", camera=(40, 30)),
    "plane30-skin1": dict(shape="plane", tilt_deg=30.0, medium="skin1", camera=(40, 30)),
    "plane45-skin2": dict(shape="plane", tilt_deg=45.0, medium="skin2", camera=(40, 30)),
    "plane0-skin2": dict(shape="plane", tilt_deg=0.0, medium="skin2", camera=(40, 30)),
    "sphere80-skin1": dict(shape="sphere", radius_mm=80.0, medium="skin1", camera=(48, 36)),
    "sphere40-skin2": dict(shape="sphere", radius_mm=40.0, medium="skin2", camera=(48, 36)),
}


def look_at(position, target, up=(0.0, 1.0, 0.0)):
    """Dipolar's view axes (right, down, forward) of a pinhole at `position` aimed at `target`."""
    p, t, u = (np.array(v, dtype=float) for v in (position, target, up))
    forward = (t - p) / np.linalg.norm(t - p)
    right = np.cross(forward, u)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return right, down, forward


def pinhole_record(resolution, focal_px, position, axes):
    w, h = resolution
    return {
        "resolution": [w, h],
        "focal_px": focal_px,
        "centre_px": [w / 2.0, h / 2.0],
        "world_from_view": [list(map(float, a)) for a in axes],
        "position_mm": list(map(float, position)),
    }


def mitsuba_to_world(mi, position, axes):
    """Mitsuba's camera looks along local +z with +x to the image's left and +y up."""
    right, down, forward = axes
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = -right, -down, forward, position
    return mi.ScalarTransform4f(m.tolist())


def sequence(width, height):
    """The pattern sequence of docs/pattern-sequence.md: (name, lit columns mask (W,))."""
    period = STRIPE_WIDTH + STRIPE_GAP
    c = np.arange(width)
    images = [("black", np.zeros(width, bool)), ("full", np.ones(width, bool))]
    digits = max(2, len(str(period - 1)))
    for k in range(period):
        images.append((f"stripe-{k:0{digits}d}", (c - k) % period < STRIPE_WIDTH))
    bits = max(1, math.ceil(math.log2(width)))
    gray = c ^ (c >> 1)
    for b in range(bits):
        lit = (gray >> (bits - 1 - b)) & 1 == 1
        images.append((f"gray-col-{b:02d}", lit))
        images.append((f"gray-col-{b:02d}-inv", ~lit))
    return images


def projector_texture(lit_columns, height, focal_px):
    """Texels of a pattern, each scaled by cos^3 of its direction (see the module doc)."""
    width = lit_columns.size
    x = np.arange(width) + 0.5 - width / 2.0
    y = np.arange(height) + 0.5 - height / 2.0
    cos = focal_px / np.sqrt(focal_px**2 + x[None, :] ** 2 + y[:, None] ** 2)
    tex = (lit_columns[None, :] * cos**3).astype(np.float32)
    return np.repeat(tex[:, :, None], 3, axis=2)


def surface(case, mi, medium):
    """The medium's shape: a slab (a large box) whose top face passes through the origin,
    or a sphere touching the origin from behind. Returns the Mitsuba shape and a ray test
    (origins, directions) -> hit mask, for the truth's mask."""
    if case["shape"] == "plane":
        a = math.radians(case["tilt_deg"])
        # Tilted about the vertical axis, so the stripes' pitch changes across it.
        normal = np.array([math.sin(a), 0.0, math.cos(a)])
        to_world = (
            mi.ScalarTransform4f().rotate([0, 1, 0], case["tilt_deg"])
            @ mi.ScalarTransform4f().translate([0, 0, -150.0])
            @ mi.ScalarTransform4f().scale([400.0, 400.0, 150.0])
        )
        shape = {"type": "cube", "to_world": to_world}

        def hits(o, d):
            t = -(o @ normal) / (d @ normal)
            return t > 0

    else:
        r = case["radius_mm"]
        centre = np.array([0.0, 0.0, -r])
        shape = {"type": "sphere", "center": centre.tolist(), "radius": r}

        def hits(o, d):
            oc = o - centre
            b = np.sum(oc * d, axis=-1)
            c = np.sum(oc * oc, axis=-1) - r * r
            return b * b - c > 0

    shape["bsdf"] = {"type": "null"}
    shape["interior"] = medium
    return shape, hits


def medium_dict(sigma_a, sigma_s_prime):
    sigma_t = np.array(sigma_a) + np.array(sigma_s_prime)
    albedo = np.array(sigma_s_prime) / sigma_t
    peak = float(sigma_t.max())
    return {
        "type": "homogeneous",
        "sigma_t": {"type": "rgb", "value": (sigma_t / peak).tolist()},
        "scale": peak,
        "albedo": {"type": "rgb", "value": albedo.tolist()},
        "phase": {"type": "isotropic"},
    }


def sha256(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def write_exr(mi, path, pixels):
    """`pixels` (H, W, 3) as channels R, G, B, or (H, W) as Y; 32-bit float, written
    under a temporary name and renamed."""
    pixels = np.ascontiguousarray(pixels if pixels.ndim == 3 else pixels[:, :, None], dtype=np.float32)
    format = mi.Bitmap.PixelFormat.RGB if pixels.shape[2] == 3 else mi.Bitmap.PixelFormat.Y
    tmp = os.path.join(os.path.dirname(path), "." + os.path.basename(path) + ".tmp.exr")
    mi.Bitmap(pixels, format).write(tmp)
    os.replace(tmp, path)


def camera_rays(resolution, focal_px, position, axes, sub=4):
    """Rays through `sub` x `sub` points of every pixel: (H, W, sub*sub, 3) directions."""
    w, h = resolution
    right, down, forward = axes
    s = (np.arange(sub) + 0.5) / sub
    u = (np.arange(w)[:, None] + s[None, :]).reshape(-1)
    v = (np.arange(h)[:, None] + s[None, :]).reshape(-1)
    x = (u - w / 2.0) / focal_px
    y = (v - h / 2.0) / focal_px
    d = (
        x[None, :, None] * right
        + y[:, None, None] * down
        + forward[None, None, :]
    )
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    d = d.reshape(h, sub, w, sub, 3).transpose(0, 2, 1, 3, 4).reshape(h, w, sub * sub, 3)
    return np.broadcast_to(np.array(position, float), d.shape), d


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case", nargs="?", choices=sorted(CASES))
    ap.add_argument("--out", help="capture directory to write (must not exist)")
    ap.add_argument("--spp", type=int, default=256, help="samples per pixel of the stripe and fully lit frames")
    ap.add_argument("--gray-spp", type=int, default=16, help="samples per pixel of the Gray code frames")
    ap.add_argument("--threads", type=int, default=0, help="render threads (0: all cores)")
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    args = ap.parse_args()
    if args.list or args.case is None:
        for name, case in sorted(CASES.items()):
            print(name, json.dumps(case))
        return 0 if args.list else 2
    if not args.out:
        ap.error("--out DIR is required")
    if os.path.exists(args.out):
        ap.error(f"{args.out} exists: give a new directory")
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    if args.threads:
        mi.set_thread_count(args.threads)

    case = CASES[args.case]
    sigma_a, sigma_s_prime = MEDIA[case["medium"]]
    pw, ph = PROJECTOR["resolution"]
    p_focal = (pw / 2.0) / math.tan(math.radians(PROJECTOR["fov_x_deg"] / 2.0))
    p_pos = np.array(PROJECTOR["position"])
    p_axes = look_at(p_pos, (0.0, 0.0, 0.0))
    cw, ch = case["camera"]
    c_axes = look_at(CAMERA_POSITION, (0.0, 0.0, 0.0))
    d0 = float(np.linalg.norm(p_pos))
    fov_c = math.degrees(2.0 * math.atan((cw / 2.0) / CAMERA_FOCAL_PX))

    def scene(shape, texture, spp, seed):
        return mi.load_dict(
            {
                "type": "scene",
                "integrator": {"type": "volpath", "max_depth": -1},
                "sensor": {
                    "type": "perspective",
                    "fov": fov_c,
                    "fov_axis": "x",
                    "to_world": mitsuba_to_world(mi, CAMERA_POSITION, c_axes),
                    "film": {
                        "type": "hdrfilm",
                        "width": cw,
                        "height": ch,
                        "rfilter": {"type": "box"},
                        "pixel_format": "rgb",
                    },
                    "sampler": {"type": "independent", "sample_count": spp, "seed": seed},
                },
                "projector": {
                    "type": "projector",
                    "fov": PROJECTOR["fov_x_deg"],
                    "fov_axis": "x",
                    "scale": d0 * d0 / math.pi,
                    "to_world": mitsuba_to_world(mi, p_pos, p_axes),
                    "irradiance": {
                        "type": "bitmap",
                        "bitmap": mi.Bitmap(texture, mi.Bitmap.PixelFormat.RGB),
                        "filter_type": "nearest",
                        "raw": True,
                    },
                },
                "shape": shape,
            }
        )

    out = args.out
    tmp_root = out + ".partial"
    os.makedirs(os.path.join(tmp_root, "frames"), exist_ok=True)
    os.makedirs(os.path.join(tmp_root, "truth"), exist_ok=True)
    shape, hits = surface(case, mi, medium_dict(sigma_a, sigma_s_prime))
    images = sequence(pw, ph)
    frames = []
    started = time.time()
    for i, (name, lit) in enumerate(images):
        spp = args.gray_spp if name.startswith("gray") else (1 if name == "black" else args.spp)
        tex = projector_texture(lit, ph, p_focal)
        t = time.time()
        img = np.array(mi.render(scene(shape, tex, spp, seed=1000 + i)))[:, :, :3] * GAIN
        file = f"frames/{name}-e0.exr"
        write_exr(mi, os.path.join(tmp_root, file), img)
        frames.append({"pattern": name, "exposure_index": 0, "file": file, "sha256": sha256(os.path.join(tmp_root, file))})
        print(f"[{i + 1}/{len(images) + 1}] {name}: {spp} spp, {time.time() - t:.1f} s", file=sys.stderr, flush=True)

    # The reflectance standard: a white diffuser through the look-at point, facing the projector.
    normal = -p_axes[2]
    to_world = mitsuba_to_world(mi, (0.0, 0.0, 0.0), look_at((0, 0, 0), normal))
    standard = {
        "type": "rectangle",
        "to_world": to_world @ mi.ScalarTransform4f().scale([400.0, 400.0, 1.0]),
        "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [REFLECTANCE_STANDARD] * 3}},
    }
    img = np.array(mi.render(scene(standard, projector_texture(np.ones(pw, bool), ph, p_focal), 64, seed=7))) * GAIN
    file = "frames/standard-e0.exr"
    write_exr(mi, os.path.join(tmp_root, file), img[:, :, :3])
    standard_frames = [{"pattern": "standard", "exposure_index": 0, "file": file, "sha256": sha256(os.path.join(tmp_root, file))}]
    print(f"[{len(images) + 1}/{len(images) + 1}] standard", file=sys.stderr, flush=True)

    # Ground truth: the coefficients wherever every sub-sample of a pixel meets the medium.
    o, d = camera_rays((cw, ch), CAMERA_FOCAL_PX, CAMERA_POSITION, c_axes)
    mask = np.all(hits(o, d), axis=-1).astype(np.float32)
    sa, ss = np.array(sigma_a), np.array(sigma_s_prime)
    ld = 1.0 / np.sqrt(3.0 * sa * (sa + ss))  # docs/method.md: ld = 1 / sigma_tr
    truth = {}
    for name, value in [("sigma_a", sa), ("sigma_s_prime", ss), ("ld", ld)]:
        file = f"truth/{name}.exr"
        write_exr(mi, os.path.join(tmp_root, file), mask[:, :, None] * value[None, None, :])
        truth[name] = {"file": file, "sha256": sha256(os.path.join(tmp_root, file))}
    write_exr(mi, os.path.join(tmp_root, "truth/mask.exr"), mask)
    truth["mask"] = {"file": "truth/mask.exr", "sha256": sha256(os.path.join(tmp_root, "truth/mask.exr"))}

    manifest = {
        "format": "dipolar-capture/3",
        "software": f"tools/independent/render_capture.py (Mitsuba {mi.__version__}, volpath)",
        "source": {"kind": "simulated", "effects": ["subsurface"], "scene": f"mitsuba:{args.case}"},
        "camera": dict(
            pinhole_record((cw, ch), CAMERA_FOCAL_PX, CAMERA_POSITION, c_axes),
            bit_depth=16,
            black_level=0.0,
            channels=["R", "G", "B"],
        ),
        "projector": dict(pinhole_record((pw, ph), p_focal, p_pos, p_axes), black_level=0.0),
        "patterns": {
            "stripe_width": STRIPE_WIDTH,
            "stripe_gap": STRIPE_GAP,
            "orientation": "vertical",
            "gray_columns": True,
            "gray_rows": False,
        },
        "exposures": [1.0],
        "reflectance_standard": REFLECTANCE_STANDARD,
        "reflectance_standard_plane": {"point_mm": [0.0, 0.0, 0.0], "normal": list(map(float, normal))},
        "frame_encoding": "exr",
        "frames": frames,
        "standard_frames": standard_frames,
        "truth": truth,
        "timings_s": [{"stage": "mitsuba render", "seconds": time.time() - started}],
    }
    with open(os.path.join(tmp_root, ".capture.json.tmp"), "w") as f:
        json.dump(manifest, f, indent=1)
    os.replace(os.path.join(tmp_root, ".capture.json.tmp"), os.path.join(tmp_root, "capture.json"))
    os.replace(tmp_root, out)
    print(f"wrote {out} in {time.time() - started:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
