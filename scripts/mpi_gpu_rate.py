#!/usr/bin/env python3
"""One line of issue 8's multi-GPU record: how many points a run cached, in how long, and
how busy each GPU was.

Usage: mpi_gpu_rate.py K CACHE_DIR T0 T1 DMON_LOG

K: the number of GPU workers; CACHE_DIR: the run's own cache (its *.h5 entries are the
points it finished; checkpoints/ is not counted); T0, T1: the run's start and end
(seconds since the epoch); DMON_LOG: `nvidia-smi dmon -s u` output taken during the run.
Prints "K=..: N points in S s = P points/hour; mean SM utilisation per GPU (samples):
gpu0 ..% (n), ...". The dmon columns are found by name from its header ("# gpu sm mem ..."),
since drivers differ in which columns they print.
"""
import glob
import os
import sys


def sm_utilisation(path):
    """GPU index -> list of SM utilisation samples (%); empty when the log has none."""
    samples, columns = {}, None
    try:
        lines = open(path).read().splitlines()
    except OSError:
        return samples
    for line in lines:
        fields = line.split()
        if not fields:
            continue
        if fields[0] == "#":
            if len(fields) > 2 and fields[1] == "gpu" and "sm" in fields:
                columns = fields[1:]
            continue
        if columns is None or len(fields) != len(columns):
            continue
        try:
            gpu = int(fields[columns.index("gpu")])
            sm = float(fields[columns.index("sm")])
        except ValueError:  # "-" where a value is not available
            continue
        samples.setdefault(gpu, []).append(sm)
    return samples


def main(argv):
    if len(argv) != 6:
        print(__doc__, file=sys.stderr)
        return 2
    k, cache, t0, t1, dmon = argv[1], argv[2], float(argv[3]), float(argv[4]), argv[5]
    points = len(glob.glob(os.path.join(cache, "*.h5")))
    seconds = t1 - t0
    rate = points / seconds * 3600.0 if seconds > 0 else float("nan")
    util = sm_utilisation(dmon)
    per_gpu = ", ".join(f"gpu{g} {sum(v) / len(v):.0f}% ({len(v)})" for g, v in sorted(util.items()))
    print(f"K={k}: {points} points in {seconds:.0f} s = {rate:.0f} points/hour; "
          f"mean SM utilisation per GPU (samples): {per_gpu or 'no samples'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
