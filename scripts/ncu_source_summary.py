#!/usr/bin/env python3
"""Where a kernel's warps wait, from `ncu --page source --print-source sass --csv`.

Usage: ncu_source_summary.py SOURCE.csv [TOP]

Prints the total stall samples, the share per SASS opcode (the first word of the
instruction, predicates dropped), and the TOP instructions (default 40) with the most
samples. Column names differ between ncu versions, so they are found by substring.
"""
import csv
import re
import sys
from collections import defaultdict


def find(header, *needles):
    for i, h in enumerate(header):
        if all(n.lower() in h.lower() for n in needles):
            return i
    return None


def main():
    path = sys.argv[1]
    top = int(sys.argv[2]) if len(sys.argv) > 2 else 40
    rows = list(csv.reader(open(path, newline="", errors="replace")))
    start = next(i for i, r in enumerate(rows) if find(r, "Source") is not None)
    header, body = rows[start], rows[start + 1:]
    src = find(header, "Source")
    addr = find(header, "Address")
    samples = find(header, "Warp Stall Sampling", "All")
    if samples is None:
        samples = find(header, "Sampling")
    executed = find(header, "Instructions Executed")
    print("columns:", " | ".join(header))
    if samples is None:
        sys.exit("no stall sampling column")

    def num(r, i):
        try:
            return float(r[i].replace(",", "")) if i is not None and i < len(r) and r[i] else 0.0
        except ValueError:
            return 0.0

    body = [r for r in body if len(r) > src]
    total = sum(num(r, samples) for r in body)
    print(f"{len(body)} instructions, {total:.0f} stall samples")
    by_op = defaultdict(float)
    for r in body:
        text = re.sub(r"^@!?U?P\w+\s+", "", r[src].strip())
        by_op[text.split(" ")[0].split(".")[0] if text else "?"] += num(r, samples)
    print("\nsamples by opcode:")
    for op, s in sorted(by_op.items(), key=lambda kv: -kv[1])[:25]:
        print(f"  {op:12s} {s:9.0f} {100 * s / max(total, 1):5.1f} %")
    print(f"\ntop {top} instructions:")
    ranked = sorted(body, key=lambda r: -num(r, samples))[:top]
    for r in ranked:
        a = r[addr] if addr is not None else ""
        print(f"  {a:>8s} {num(r, samples):7.0f} {100 * num(r, samples) / max(total, 1):5.1f} %"
              f"  exec {num(r, executed):9.0f}  {r[src].strip()[:90]}")


if __name__ == "__main__":
    main()
