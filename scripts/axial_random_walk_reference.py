#!/usr/bin/python3
"""The convective share a pure random walk gives for a run's species counts, L, sample
interval, period and D (the early fit D_A, and D from a line through the whole
displacement-variance curve), 5 replicates each, next to the run's own share.

usage: axial_random_walk_reference.py RUN_DIR [RUN_DIR ...]   (each with result.h5)
A reference, not a test: a drum bed is no Gaussian walk, so a share above it is a hint of
bulk transport, not a measure of it. Needs python3-h5py and python3-numpy.
"""
import sys, h5py, numpy as np
for d in sys.argv[1:]:
    f = h5py.File(d + '/result.h5', 'r'); a = f['axial']; L = a.attrs['drum_length']
    t = a['time'][:]; dt = t[1] - t[0]; n = len(t) - 1
    until = a.attrs['convective_share_until']
    steps = int(np.sum(t[1:] <= until + 1e-9))
    # D from a least-squares line through the whole displacement-variance curve (both species)
    dv = 0.5 * (a['disp_var_A'][:] + a['disp_var_B'][:])
    D_long = np.polyfit(t, dv, 1)[0] / 2
    rng = np.random.default_rng(1)
    shares = []
    for D in (a.attrs['D_A'], D_long):
        s = []
        for rep in range(5):
            zA = rng.uniform(0, L / 2, a.attrs['count_A']); zB = rng.uniform(L / 2, L, a.attrs['count_B'])
            z = np.concatenate([zA, zB]); sp = np.r_[np.zeros(len(zA)), np.ones(len(zB))]
            up = np.zeros(2); dn = np.zeros(2)
            for k in range(steps):
                old = z >= L / 2
                z = z + rng.normal(0, np.sqrt(2 * D * dt), z.size)
                z = np.where(z < 0, -z, z); z = np.where(z > L, 2 * L - z, z)
                new = z >= L / 2
                for q in (0, 1):
                    m = sp == q
                    up[q] += np.sum(~old[m] & new[m]); dn[q] += np.sum(old[m] & ~new[m])
            s.append(np.sum(np.abs(up - dn)) / np.sum(up + dn))
        shares.append((np.mean(s), np.std(s)))
    meanA = a['mean_z_A'][:]; meanB = a['mean_z_B'][:]
    print("%s: share %.3f until %.2f s | D_A %.2e D_B %.2e (early fit), D %.2e (whole run) | random-walk share with early D %.3f+-%.3f, with whole-run D %.3f+-%.3f | mean_z A %.4f->%.4f B %.4f->%.4f m"
          % (d, a.attrs['convective_share'], until, a.attrs['D_A'], a.attrs['D_B'], D_long,
             shares[0][0], shares[0][1], shares[1][0], shares[1][1], meanA[0], meanA[steps], meanB[0], meanB[steps]))
