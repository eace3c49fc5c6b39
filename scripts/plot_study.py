#!/usr/bin/python3
"""Plots of a study from the tables `tumbler report` writes (Debian's python3-matplotlib).

usage: plot_study.py DIR STUDY_NAME
Reads DIR/evaluations.csv and DIR/curves.csv and writes into DIR:
  mixing_curves.png         Lacey index against time for every evaluation
  objective_vs_<param>.png  the objective against each parameter (failed points marked,
                            runs whose settling was cut off at max_time hollow)
  history.png               objective in evaluation order, best so far (optimise)
  contour_N_b_<n>.png       objective over (L_b/L, W_b/R) per baffle count, where the
                            points span an area (at least 4 points, not on one line)
  stability_map.png         where the time step varies: each run at (dt/dt_H, Y), marked
                            by how it ended (survived, or the instability that stopped it)
"""
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.tri as mtri  # noqa: E402

# Columns that are not design parameters (everything from "seed" on, plus the first two).
FIXED = {"index", "search"}


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def number(s):
    try:
        return float(s)
    except (TypeError, ValueError):  # TypeError: a column the row lacks (None)
        return math.nan


def parameters(rows):
    if not rows:
        return []
    names = list(rows[0].keys())
    return [n for n in names[: names.index("seed")] if n not in FIXED]


def safe(name):
    return "".join(c if c.isalnum() else "_" for c in name)


def main(out_dir, study):
    rows = read_csv(os.path.join(out_dir, "evaluations.csv"))
    curves = read_csv(os.path.join(out_dir, "curves.csv"))
    params = parameters(rows)
    objective = rows[0]["objective_name"] if rows else "objective"
    written = []

    fig, ax = plt.subplots(figsize=(7, 4.5))
    by_index = {}
    for c in curves:
        by_index.setdefault(int(c["index"]), ([], []))
        by_index[int(c["index"])][0].append(number(c["time_s"]))
        by_index[int(c["index"])][1].append(number(c["lacey"]))
    for i, (t, m) in sorted(by_index.items()):
        ax.plot(t, m, lw=1, alpha=0.8, label=f"#{i}" if len(by_index) <= 12 else None)
    ax.axhline(0.9, color="k", ls="--", lw=0.8)
    ax.set_xlabel("time since rotation started [s]")
    ax.set_ylabel("Lacey index M")
    ax.set_title(f"{study}: mixing curves")
    if len(by_index) <= 12 and by_index:
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    written.append(os.path.join(out_dir, "mixing_curves.png"))
    fig.savefig(written[-1], dpi=120)
    plt.close(fig)

    y = [number(r["objective"]) for r in rows]
    ok = [r["status"] in ("ok", "censored") and math.isfinite(v) for r, v in zip(rows, y)]
    # Settling cut off at settling.max_time before the bed came to rest (settled_at_rest 0;
    # empty for records older than schema 3, not known): such a run's mixing started from a
    # bed still moving, so its point is drawn hollow.
    cut = [number(r.get("settled_at_rest")) == 0.0 for r in rows]
    for p in params:
        x = [number(r[p]) for r in rows]
        fig, ax = plt.subplots(figsize=(6, 4))
        rest = [g and not c for g, c in zip(ok, cut)]
        ax.scatter([a for a, g in zip(x, rest) if g], [b for b, g in zip(y, rest) if g], label="evaluated")
        moving = [g and c for g, c in zip(ok, cut)]
        if any(moving):
            ax.scatter([a for a, g in zip(x, moving) if g], [b for b, g in zip(y, moving) if g],
                       facecolors="none", edgecolors="C0", label="evaluated, settling cut off at max_time")
        bad = [a for a, g in zip(x, ok) if not g]
        if bad:
            top = max([b for b, g in zip(y, ok) if g] or [1.0])
            ax.scatter(bad, [top] * len(bad), marker="x", color="r", label="failed / unstable")
        ax.set_xlabel(p)
        ax.set_ylabel(f"{objective} [s]")
        ax.set_title(f"{study}: {objective} against {p}")
        ax.legend(fontsize=8)
        fig.tight_layout()
        written.append(os.path.join(out_dir, f"objective_vs_{safe(p)}.png"))
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    best, best_so_far = math.inf, []
    for v, g in zip(y, ok):
        if g:
            best = min(best, v)
        best_so_far.append(best if math.isfinite(best) else math.nan)
    ax.plot(range(len(y)), [v if g else math.nan for v, g in zip(y, ok)], "o", label="evaluation")
    ax.plot(range(len(y)), best_so_far, "-", label="best so far")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(f"{objective} [s]")
    ax.set_title(f"{study}: history")
    ax.legend(fontsize=8)
    fig.tight_layout()
    written.append(os.path.join(out_dir, "history.png"))
    fig.savefig(written[-1], dpi=120)
    plt.close(fig)

    if "L_b/L" in params and "W_b/R" in params:
        levels = sorted({number(r["N_b"]) for r in rows}) if "N_b" in params else [math.nan]
        for n in levels:
            sel = [
                (number(r["L_b/L"]), number(r["W_b/R"]), v)
                for r, v, g in zip(rows, y, ok)
                if g and ("N_b" not in params or number(r["N_b"]) == n)
            ]
            if len(sel) < 4:
                continue
            xs, ys, zs = zip(*sel)
            try:
                tri = mtri.Triangulation(xs, ys)
            except (RuntimeError, ValueError):
                continue  # the points lie on a line
            fig, ax = plt.subplots(figsize=(6, 5))
            cs = ax.tricontourf(tri, zs, levels=12, cmap="viridis")
            ax.plot(xs, ys, "k.", ms=4)
            fig.colorbar(cs, label=f"{objective} [s]")
            ax.set_xlabel("L_b/L")
            ax.set_ylabel("W_b/R")
            ax.set_title(f"{study}: N_b = {n:.0f}" if math.isfinite(n) else study)
            fig.tight_layout()
            written.append(os.path.join(out_dir, f"contour_N_b_{n:.0f}.png"))
            fig.savefig(written[-1], dpi=120)
            plt.close(fig)
    if "/time/dt" in params:
        fig, ax = plt.subplots(figsize=(6.5, 4.5))
        groups = {}
        for r in rows:
            key = r["instability_cause"] or r["status"]
            groups.setdefault(key, ([], []))
            groups[key][0].append(number(r["dt_over_dt_hertz"]))
            groups[key][1].append(number(r["youngs_modulus_pa"]))
        markers = {"ok": "o", "censored": "o", "overlap": "^", "NaN": "x", "energy growth": "s", "escape": "v"}
        for key, (xs, ys) in sorted(groups.items()):
            ax.scatter(xs, ys, marker=markers.get(key, "D"), s=60, label=key)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.axvline(1.0, color="k", ls="--", lw=0.8)
        ax.set_xlabel("dt / dt_Hertz")
        ax.set_ylabel("Young's modulus Y [Pa]")
        ax.set_title(f"{study}: how each run ended")
        ax.legend(fontsize=8)
        fig.tight_layout()
        written.append(os.path.join(out_dir, "stability_map.png"))
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)
    for w in written:
        print("wrote", w, file=sys.stderr)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
