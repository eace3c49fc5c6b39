#!/usr/bin/env python3
"""How much of a warp's work its particles' uneven contact counts waste, from a bed.

Reads frame F (default 0) of a `tumbler run` snapshot file (snapshots.h5) of a drum
without baffles in the plates' sense (plates are not counted: the long drums of `bench
--sizes` have none; in the base case they add few contacts), puts the particles in the
CUDA backend's order after a sort by cell (cell index x fastest, then y, then z, on the
grid of engine/cuda/cuda_simulation.cu: cells of d_max + skin over the drum's box plus
one cell; ties by id), and counts per particle:
- candidates: partners closer than r_i + r_j + skin (the Verlet row after a rebuild);
- tasks: touching partners plus touching walls (drum shell, two caps): the contacts
  the step kernel's phase 2 evaluates.
Then, for warps of 32 consecutive threads, the rounds each phase runs (a loop runs to the
warp's longest bound, step_kernels.cuh):
- L threads per particle: phase 1 ceil(longest row / L) rounds of the touching test (the
  kernel issues them in batches of 16 slots at 4 lanes and more, 4 L below; the tests are
  counted one round per L slots, the walls' ceil((3 + plates) / L) rounds left out),
  phase 2 ceil(most tasks / L) calls of the contact law;
- pooled (--pooled): phase 2 ceil(sum of the warp's tasks / 32).
The figure to read is the ratio of the per-particle rounds to the pooled ones: the most a
pooled evaluation can save in phase 2's contact law (each round is one call of the law,
whatever the lanes holding a contact). A model of issue counts, not a timing.

    /usr/bin/python3 scripts/warp_work.py results/<scene>/snapshots.h5 [--frame F]
        [--radius R --length L --skin S]
"""
import argparse

import h5py
import numpy as np

from particle_order import close_pairs  # scripts/: the same chunked pair search


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("snapshots")
    ap.add_argument("--frame", type=int, default=0)
    ap.add_argument("--radius", type=float, default=0.05, help="drum radius [m] (base case)")
    ap.add_argument("--length", type=float, default=0.10, help="drum length [m] (base case)")
    ap.add_argument("--skin", type=float, default=0.0006, help="Verlet skin [m] (default 0.2 d)")
    a = ap.parse_args()
    with h5py.File(a.snapshots, "r") as f:
        g = f["frames"][sorted(f["frames"].keys())[a.frame]]
        pos = np.asarray(g["position"], dtype=float)
        rad = np.asarray(g["radius"], dtype=float) if "radius" in g else None
        ids = np.asarray(g["id"]) if "id" in g else np.arange(len(pos))
    if rad is None:
        raise SystemExit("no radius dataset in the frame")
    n = len(pos)
    rmax = rad.max()
    pairs = close_pairs(pos, 2 * rmax + a.skin)
    d = np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
    sumr = rad[pairs[:, 0]] + rad[pairs[:, 1]]
    cand_mask = d < sumr + a.skin
    touch_mask = d < sumr
    cand = np.bincount(pairs[cand_mask].ravel(), minlength=n)
    touch = np.bincount(pairs[touch_mask].ravel(), minlength=n)
    rho = np.hypot(pos[:, 0], pos[:, 1])
    walls = (rho + rad > a.radius).astype(int) + (pos[:, 2] - rad < 0) + (pos[:, 2] + rad > a.length)
    tasks = touch + walls

    # The device's order after a sort by cell. Cells of d_max + skin, d_max here the
    # frame's largest grain (the device takes diameter (1 + spread): the same for a
    # monodisperse bed, a little larger for a polydisperse one).
    cell = 2 * rmax + a.skin
    lo = np.array([-a.radius - cell, -a.radius - cell, -cell])
    ext = np.array([2 * a.radius + 2 * cell, 2 * a.radius + 2 * cell, a.length + 2 * cell])
    while np.prod(np.floor(ext / cell) + 1) > max(4.0 * n, 64.0):
        cell *= 1.25
    dims = (np.floor(ext / cell) + 1).astype(np.int64)
    c = np.floor((pos - lo) / cell).astype(np.int64)
    key = c[:, 0] + dims[0] * (c[:, 1] + dims[1] * c[:, 2])
    order = np.lexsort((ids, key))

    print(f"{n} particles; per particle: candidates mean {cand.mean():.2f} max {cand.max()}, "
          f"touching pairs mean {touch.mean():.2f}, walls mean {walls.mean():.2f}, "
          f"tasks mean {tasks.mean():.2f} max {tasks.max()}")
    hist = np.bincount(tasks)
    print("tasks histogram: " + ", ".join(f"{k}: {v / n:.3f}" for k, v in enumerate(hist)))
    for lanes in (1, 2, 4):
        per_warp = 32 // lanes
        m = (n + per_warp - 1) // per_warp
        pad = m * per_warp - n
        t = np.concatenate([tasks[order], np.zeros(pad, dtype=int)]).reshape(m, per_warp)
        k = np.concatenate([cand[order], np.zeros(pad, dtype=int)]).reshape(m, per_warp)
        p2 = np.ceil(t.max(axis=1) / lanes)
        pooled = np.ceil(t.sum(axis=1) / 32)
        p1 = np.ceil(k.max(axis=1) / lanes)
        print(f"{lanes} lane(s): {m} warps; rounds per warp: phase 1 {p1.mean():.2f} "
              f"(ideal {np.ceil(k.mean() / lanes):.0f}), phase 2 {p2.mean():.2f}, pooled phase 2 "
              f"{pooled.mean():.2f} ({p2.mean() / pooled.mean():.2f}x fewer); law calls per warp "
              f"if packed: {t.sum(axis=1).mean() / 32:.2f}")


if __name__ == "__main__":
    main()
