#!/usr/bin/env python3
"""How far apart in memory a run's touching neighbours are, frame by frame.

Reads a `tumbler run` snapshot file (snapshots.h5) and prints, for every frame, the
pairs of particles closer than 1.1 diameters and how far apart their ids are: the
median |id_i - id_j|, its mean over the particle count, and the share of pairs less
than 32 and 256 ids apart; then the same for frame 0 with the ids in a random order.
The CUDA backend never reorders its particles, so there the id is the array index: pairs
close in id share cache lines, and a mixing run's drift towards the random figures is
the locality that `tumbler bench --shuffled` emulates (bench/RESULTS.md, session 20). (The
CPU backend sorts its arrays by cell every neighbours.reorder_every rebuilds, the ids
travelling with them; the snapshot's id is the persistent one either way.)

    /usr/bin/python3 scripts/particle_order.py results/<scene>/snapshots.h5
"""
import sys

import h5py
import numpy as np


def close_pairs(pos, reach):
    """Index pairs (i < j) closer than reach, by chunked brute force (numpy only)."""
    out = []
    for a in range(0, len(pos), 512):
        d2 = ((pos[a:a + 512, None, :] - pos[None, :, :]) ** 2).sum(axis=2)
        i, j = np.nonzero(d2 < reach * reach)
        keep = a + i < j
        out.append(np.stack([a + i[keep], j[keep]], axis=1))
    return np.concatenate(out) if out else np.zeros((0, 2), dtype=np.int64)


def describe(pos, ids, diameter):
    pairs = close_pairs(pos, 1.1 * diameter)
    gap = np.abs(ids[pairs[:, 0]].astype(np.int64) - ids[pairs[:, 1]].astype(np.int64))
    return (f"pairs {len(pairs):6d}  median |d id| {np.median(gap):7.0f}  mean/n {gap.mean() / len(ids):.3f}"
            f"  < 32: {(gap < 32).mean():.2f}  < 256: {(gap < 256).mean():.2f}")


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    with h5py.File(sys.argv[1], "r") as f:
        frames = sorted(f["frames"].keys())
        for k in frames:
            g = f["frames"][k]
            print(f"frame {k}  t = {g.attrs['time']:7.3f} s  " +
                  describe(g["position"][:], g["id"][:], 2.0 * g["radius"][:].max()))
        g = f["frames"][frames[0]]
        shuffled = np.random.default_rng(1).permutation(g["id"][:])
        print("frame " + frames[0] + " in a random order:  " +
              describe(g["position"][:], shuffled, 2.0 * g["radius"][:].max()))


if __name__ == "__main__":
    main()
