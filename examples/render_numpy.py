#!/usr/bin/env python3
"""Render a volume built with numpy, adaptively and with uniform steps at the same number of
samples, and show both beside the ground truth and their error images (matplotlib, into a PNG).

    PYTHONPATH=build/python python3 examples/render_numpy.py --out docs/images/python_example.png

The volume is the Marschner-Lobb test function (1994) sampled on n^3 voxels, the classic test of
volume reconstruction; --volume renders a file instead (with --tf, a preset or JSON file).
"""
import argparse
import sys

import numpy as np

import nyqvol


def marschner_lobb(n, f_m=6.0, alpha=0.25):
    """The Marschner-Lobb function on [-1, 1]^3 at n^3 voxels, indexed [z, y, x], range [0, 1]."""
    z, y, x = np.meshgrid(*(np.linspace(-1.0, 1.0, n),) * 3, indexing="ij")
    rho = np.cos(2 * np.pi * f_m * np.cos(np.pi * np.hypot(x, y) / 2))
    return ((1 - np.sin(np.pi * z / 2) + alpha * (1 + rho)) / (2 * (1 + alpha))).astype(np.float32)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="render_numpy.png", help="the figure (PNG)")
    parser.add_argument("--size", type=int, default=160, help="image width and height in pixels")
    parser.add_argument("--n", type=int, default=41, help="Marschner-Lobb voxels per axis")
    parser.add_argument("--volume", help="a volume file instead of Marschner-Lobb")
    parser.add_argument("--tf", help="transfer function preset or JSON file (with --volume)")
    parser.add_argument("--oversample", type=float, default=2.0, help="adaptive oversampling q")
    args = parser.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if args.volume:
        volume = nyqvol.load(args.volume)
        tf = nyqvol.TransferFunction.load(args.tf or volume.name.split("_")[0])
    else:
        volume = nyqvol.Volume(marschner_lobb(args.n), name="marschner_lobb")
        tf = nyqvol.TransferFunction([(0.3, (0.1, 0.3, 1.0), 0.0), (0.5, (1.0, 0.55, 0.1), 1.5),
                                      (0.7, (0.2, 0.4, 1.0), 0.0)], domain=(0.0, 1.0), name="ml")
    size = (args.size, args.size)
    camera = nyqvol.Camera.orbit(volume, azimuth=30, elevation=20, size=size)
    renderer = nyqvol.Renderer(volume, tf)  # keeps the gradient, max filter and tables between renders

    truth, truth_stats = renderer.render(camera, size=size, sampling="uniform", step=1 / 32, precise=True)
    adaptive, a_stats = renderer.render(camera, size=size, sampling="adaptive", oversample=args.oversample)
    # The uniform step that takes about as many samples as the adaptive render did.
    _, unit = renderer.render(camera, size=size, sampling="uniform", step=1.0)
    step = unit["samples"] / max(a_stats["samples"], 1)
    uniform, u_stats = renderer.render(camera, size=size, sampling="uniform", step=step)

    runs = [("uniform, step %.3g" % step, uniform, u_stats), ("adaptive, q = %g" % args.oversample, adaptive, a_stats)]
    scale = max(np.abs(img - truth).max() for _, img, _ in runs) or 1.0
    fig, axes = plt.subplots(2, 3, figsize=(9.6, 6.6))
    for ax in axes.flat:
        ax.set_axis_off()
    show = lambda img: np.clip(img[..., :3] + (1 - img[..., 3:]) * 1.0, 0, 1) ** (1 / 2.2)  # over white
    axes[0, 0].imshow(show(truth))
    axes[0, 0].set_title("truth: uniform 1/32 voxel\n%.2g samples" % truth_stats["samples"], fontsize=9)
    axes[1, 0].text(0.0, 0.5, "%s\n%s\n%dx%d pixels\n\nerror images: |image - truth|,\nshared scale %.3g"
                    % (volume.name, tf.name, size[0], size[1], scale), fontsize=9, va="center")
    for col, (label, img, stats) in enumerate(runs, start=1):
        axes[0, col].imshow(show(img))
        axes[0, col].set_title("%s\n%.2g samples, SNR %.1f dB" % (label, stats["samples"], nyqvol.snr(truth, img)),
                               fontsize=9)
        axes[1, col].imshow(np.abs(img - truth)[..., :3].max(axis=2) / scale, cmap="magma", vmin=0, vmax=1)
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    for label, img, stats in runs:
        print("%-22s %10d samples  SNR %6.2f dB  %.3f s" % (label, stats["samples"], nyqvol.snr(truth, img),
                                                           stats["render_seconds"]))
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
