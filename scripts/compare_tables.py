#!/usr/bin/env python3
"""Two study tables (evaluations.csv) of the same points, compared column by column.

Usage: compare_tables.py A.csv B.csv

Used by scripts/device_run.sh (issue 8) to check that a study spread over MPI ranks or
GPUs gives the table of the serial run with the same seeds: every column must be equal
as text except those that say where and how fast a point ran (wall times, rates, host,
device, when it finished, whether it came from the cache). Prints the row count and the
first differing cells; exit 0 when the tables agree, 1 when not, 2 when a file is
missing or unreadable.
"""
import csv
import sys

# Where and how fast a point ran, not what it computed.
NOT_COMPARED = {"settle_wall_s", "mixing_wall_s", "total_wall_s", "particle_steps_per_s",
                "cache_hit", "host", "device", "finished_utc"}


def read(path):
    try:
        with open(path, newline="") as f:
            return list(csv.DictReader(f))
    except OSError as e:
        print(f"compare_tables: {path}: {e.strerror}", file=sys.stderr)
        sys.exit(2)


def main(argv):
    if len(argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    a, b = read(argv[1]), read(argv[2])
    bad = [(i, k, x[k], y.get(k)) for i, (x, y) in enumerate(zip(a, b))
           for k in x if k not in NOT_COMPARED and x[k] != y.get(k)]
    same_rows = len(a) == len(b)
    print(f"{len(a)} and {len(b)} rows; {len(bad)} cells differ" + (
        "" if not bad else ": " + "; ".join(f"row {i} {k}: {u!r} vs {v!r}" for i, k, u, v in bad[:5])))
    return 0 if same_rows and not bad and a else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
