#!/usr/bin/python3
"""Species-coloured picture of the bed from the particle snapshots of `tumbler run`.

usage: plot_bed.py OUT.png RUN_DIR [RUN_DIR ...] [--frame N] [--label TEXT] ...  (one --label per RUN_DIR)

Each RUN_DIR holds snapshots.h5 (written with --snapshot-interval; layout in
study/snapshot_writer.hpp: /frames/NNNNNN/{position N x 3, radius, species}, attribute
time). One row per run, e.g. the none / traditional / alternate baffle runs side by side:
  end view  (x-y, seen from the z = 0 cap: the particles nearest that cap drawn on top)
  top view  (x-z, seen from above: the highest particles drawn on top)
Species A is blue, B orange. --frame picks a frame index (default: the last; negative
counts from the end). Where RUN_DIR also holds result.h5, the drum outline (radius,
length from its scene) is drawn. Needs Debian's python3-matplotlib and python3-h5py.
"""
import argparse
import json
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

COLOURS = np.array([[0.12, 0.47, 0.71], [1.0, 0.5, 0.05]])  # A, B


def fail(msg):
    print("plot_bed.py: " + msg, file=sys.stderr)
    sys.exit(2)


def read_frame(run_dir, frame):
    path = os.path.join(run_dir, "snapshots.h5")
    if not os.path.isfile(path):
        fail(path + ": no such file (run with --snapshot-interval S)")
    with h5py.File(path, "r") as f:
        if "frames" not in f or len(f["frames"]) == 0:
            fail(path + ": no frames")
        names = sorted(f["frames"].keys())
        if not -len(names) <= frame < len(names):
            fail("%s: frame %d out of range (%d frames)" % (path, frame, len(names)))
        g = f["frames"][names[frame]]
        return (names[frame], float(g.attrs["time"]), np.asarray(g["position"]),
                np.asarray(g["radius"]), np.asarray(g["species"]))


def read_drum(run_dir):
    """(radius, length) from result.h5's scene, or None."""
    path = os.path.join(run_dir, "result.h5")
    if not os.path.isfile(path):
        return None
    try:
        with h5py.File(path, "r") as f:
            text = f.attrs["scene_json"]
            scene = json.loads(text.decode() if isinstance(text, bytes) else text)
        return float(scene["drum"]["radius"]), float(scene["drum"]["length"])
    except (KeyError, ValueError, OSError):
        return None


def scatter(ax, x, y, radius, species, depth):
    """Discs of about the particles' size (tight_layout moves the box a little), back to front."""
    order = np.argsort(depth)
    ax.set_aspect("equal")
    ax.figure.canvas.draw()  # fixes the axes box, so data units convert to points
    width_pts = ax.get_window_extent().width * 72.0 / ax.figure.dpi
    pts_per_m = width_pts / (ax.get_xlim()[1] - ax.get_xlim()[0])
    ax.scatter(x[order], y[order], s=(2.0 * radius[order] * pts_per_m) ** 2,
               c=COLOURS[np.clip(species[order], 0, 1)], edgecolors="none")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out")
    p.add_argument("runs", nargs="+")
    p.add_argument("--frame", type=int, default=-1)
    p.add_argument("--label", action="append", default=[])
    a = p.parse_args()
    if a.label and len(a.label) != len(a.runs):
        fail("give one --label per RUN_DIR (%d runs, %d labels)" % (len(a.runs), len(a.label)))

    fig, axes = plt.subplots(len(a.runs), 2, figsize=(10, 4.2 * len(a.runs)), squeeze=False)
    for row, run in enumerate(a.runs):
        name, time, pos, radius, species = read_frame(run, a.frame)
        label = a.label[row] if a.label else os.path.basename(os.path.normpath(run))
        drum = read_drum(run)
        r_max = float(np.max(np.hypot(pos[:, 0], pos[:, 1]) + radius))
        R, L = drum if drum else (r_max, float(np.max(pos[:, 2] + radius)))
        end, top = axes[row]
        m = 1.05 * max(R, r_max)
        end.set_xlim(-m, m)
        end.set_ylim(-m, m)
        # Seen from the z = 0 cap: the particles nearest it (smallest z) in front.
        scatter(end, pos[:, 0], pos[:, 1], radius, species, -pos[:, 2])
        end.add_patch(plt.Circle((0, 0), R, fill=False, color="k", lw=1))
        end.set_title("%s: end view (x-y), t = %.3g s" % (label, time))
        end.set_xlabel("x [m]")
        end.set_ylabel("y [m]")
        top.set_xlim(-0.02 * L, 1.02 * L)
        top.set_ylim(-m, m)
        # Seen from above: the highest particles (largest y) in front.
        scatter(top, pos[:, 2], pos[:, 0], radius, species, pos[:, 1])
        top.add_patch(plt.Rectangle((0, -R), L, 2 * R, fill=False, color="k", lw=1))
        top.axvline(0.5 * L, color="k", ls=":", lw=0.8)
        top.set_title("%s: top view (z-x), frame %s" % (label, name))
        top.set_xlabel("z [m]")
        top.set_ylabel("x [m]")
    handles = [plt.Line2D([], [], marker="o", ls="", color=COLOURS[i], label=s)
               for i, s in enumerate(("A", "B"))]
    fig.legend(handles=handles, loc="lower center", ncol=2)
    fig.tight_layout(rect=(0, 0.05 / len(a.runs), 1, 1))
    fig.savefig(a.out, dpi=120)
    print(a.out)


if __name__ == "__main__":
    main()
