#!/usr/bin/python3
"""Plots of a study from the tables `tumbler report` writes (Debian's python3-matplotlib).

usage: plot_study.py [--quiet] DIR STUDY_NAME
Reads DIR/evaluations.csv and DIR/curves.csv and writes into DIR (--quiet: without
naming each file written):
  mixing_curves.png         Lacey index against time for every evaluation (labelled by
                            its parameters where there are at most 12)
  objective_vs_<param>.png  the objective against each parameter (failed points marked,
                            censored runs as triangles, runs whose settling was cut off at
                            max_time hollow)
  history.png               objective in evaluation order, best so far (optimise)
  contour_N_b_<n>.png       objective over (L_b/L, W_b/R) per baffle count (contour.png
                            where N_b is not a parameter), where the points span an area
                            (at least 4 points, not on one line)
  stability_map.png         where the time step varies: each run at (dt/dt_H, Y), marked
                            by how it ended (survived, or the instability that stopped it)
The objective is drawn as the commands print it: times in s, and for the objective k the
rate k itself in 1/s (the table's objective column holds -k, what the optimiser
minimises), best being the largest.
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
    """A parameter as part of a file name: '/drum/rpm' -> 'drum_rpm', 'L_b/L' -> 'L_b_L'."""
    return "_".join(w for w in "".join(c if c.isalnum() else "_" for c in name).split("_") if w)


def objective_axis(rows):
    """The objective as plotted, its axis label and whether larger is better.

    The table's objective column is what the optimiser minimises; for k (the fitted mixing
    rate, larger mixes faster) that is -k. The plots show k itself, as the commands print
    it."""
    name = rows[0]["objective_name"] if rows else "objective"
    if name == "k":
        # -objective, not k_per_s: a failed fit leaves the objective empty (NaN, drawn as
        # failed) while k_per_s still holds the fit's unusable k.
        return [-number(r["objective"]) for r in rows], "k [1/s]", True
    return [number(r["objective"]) for r in rows], f"{name} [s]", False


def best_so_far(values, usable, larger_is_better):
    """The best usable value up to each evaluation (nan before the first)."""
    best, out = math.nan, []
    for v, g in zip(values, usable):
        if g and (math.isnan(best) or (v > best if larger_is_better else v < best)):
            best = v
        out.append(best)
    return out


def curve_label(row, params):
    """'#3 L_b/L=0.75 W_b/R=0.5 seed 2': the evaluation's index, its parameter values to
    four significant digits (a label as the table holds them, such as an arrangement,
    as it is) and its seed."""
    def shown(text):
        v = number(text)
        return f"{v:.4g}" if math.isfinite(v) else text
    values = " ".join(f"{p}={shown(row[p])}" for p in params if row.get(p) not in (None, ""))
    seed = f" seed {row['seed']}" if row.get("seed") not in (None, "") else ""
    return f"#{row['index']} {values}{seed}".replace("  ", " ").strip()


def main(out_dir, study, quiet=False):
    rows = read_csv(os.path.join(out_dir, "evaluations.csv"))
    curves = read_csv(os.path.join(out_dir, "curves.csv"))
    params = parameters(rows)
    objective = rows[0]["objective_name"] if rows else "objective"
    y, label, larger_is_better = objective_axis(rows)
    row_of = {r["index"]: r for r in rows}
    written = []

    fig, ax = plt.subplots(figsize=(7, 4.5))
    by_index = {}
    for c in curves:
        by_index.setdefault(int(c["index"]), ([], []))
        by_index[int(c["index"])][0].append(number(c["time_s"]))
        by_index[int(c["index"])][1].append(number(c["lacey"]))
    for i, (t, m) in sorted(by_index.items()):
        row = row_of.get(str(i))
        name = curve_label(row, params) if row else f"#{i}"
        ax.plot(t, m, lw=1, alpha=0.8, label=name if len(by_index) <= 12 else None)
    ax.axhline(0.9, color="k", ls="--", lw=0.8)
    ax.set_xlabel("time since rotation started [s]")
    ax.set_ylabel("Lacey index M")
    ax.set_title(f"{study}: mixing curves")
    if len(by_index) <= 12 and by_index:
        # Beside the axes, so long labels are neither clipped nor over the curves.
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    written.append(os.path.join(out_dir, "mixing_curves.png"))
    fig.savefig(written[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)

    ok = [r["status"] in ("ok", "censored") and math.isfinite(v) for r, v in zip(rows, y)]
    # Censored: the run ended before M reached the target, so its objective is the fit's
    # extrapolation past t_max (SPEC §6), less certain the further it reaches.
    censored = [r["status"] == "censored" for r in rows]
    # Settling cut off at settling.max_time before the bed came to rest (settled_at_rest 0;
    # empty for records older than schema 3, not known): such a run's mixing started from a
    # bed still moving, so its point is drawn hollow.
    cut = [number(r.get("settled_at_rest")) == 0.0 for r in rows]
    for p in params:
        x = [number(r[p]) for r in rows]
        fig, ax = plt.subplots(figsize=(6, 4))
        for reached in (True, False):
            marker = "o" if reached else "^"
            what = "evaluated" if reached else "censored (fitted past t_max)"
            rest = [g and not c and cen != reached for g, c, cen in zip(ok, cut, censored)]
            if any(rest) or (reached and not any(censored)):
                ax.scatter([a for a, g in zip(x, rest) if g], [b for b, g in zip(y, rest) if g],
                           marker=marker, color="C0" if reached else "C1", label=what)
            moving = [g and c and cen != reached for g, c, cen in zip(ok, cut, censored)]
            if any(moving):
                ax.scatter([a for a, g in zip(x, moving) if g], [b for b, g in zip(y, moving) if g],
                           marker=marker, facecolors="none", edgecolors="C0" if reached else "C1",
                           label=f"{what}, settling cut off at max_time")
        bad = [a for a, g in zip(x, ok) if not g]
        if bad:
            top = (min if larger_is_better else max)([b for b, g in zip(y, ok) if g] or [1.0])
            ax.scatter(bad, [top] * len(bad), marker="x", color="r", label="failed / unstable")
        ax.set_xlabel(p)
        ax.set_ylabel(label)
        ax.set_title(f"{study}: {objective} against {p}")
        ax.legend(fontsize=8)
        fig.tight_layout()
        written.append(os.path.join(out_dir, f"objective_vs_{safe(p)}.png"))
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(range(len(y)), [v if g and not c else math.nan for v, g, c in zip(y, ok, censored)], "o",
            color="C0", label="evaluation")
    if any(g and c for g, c in zip(ok, censored)):
        ax.plot(range(len(y)), [v if g and c else math.nan for v, g, c in zip(y, ok, censored)], "^",
                color="C1", label="censored (fitted past t_max)")
    ax.plot(range(len(y)), best_so_far(y, ok, larger_is_better), "-", color="C2", label="best so far")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(label)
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
                (number(r["L_b/L"]), number(r["W_b/R"]), v, c)
                for r, v, g, c in zip(rows, y, ok, censored)
                if g and ("N_b" not in params or number(r["N_b"]) == n)
            ]
            if len(sel) < 4:
                continue
            xs, ys, zs, cs_ = zip(*sel)
            try:
                tri = mtri.Triangulation(xs, ys)
            except (RuntimeError, ValueError):
                continue  # the points lie on a line
            fig, ax = plt.subplots(figsize=(6, 5))
            cs = ax.tricontourf(tri, zs, levels=12, cmap="viridis")
            ax.plot([a for a, c in zip(xs, cs_) if not c], [b for b, c in zip(ys, cs_) if not c], "k.", ms=4)
            if any(cs_):
                ax.plot([a for a, c in zip(xs, cs_) if c], [b for b, c in zip(ys, cs_) if c], "k^", ms=5,
                        mfc="none", label="censored (fitted past t_max)")
                ax.legend(fontsize=7, loc="lower right")
            fig.colorbar(cs, label=label)
            ax.set_xlabel("L_b/L")
            ax.set_ylabel("W_b/R")
            ax.set_title(f"{study}: N_b = {n:.0f}" if math.isfinite(n) else study)
            fig.tight_layout()
            written.append(os.path.join(out_dir, f"contour_N_b_{n:.0f}.png" if math.isfinite(n) else "contour.png"))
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
    if not quiet:
        for w in written:
            print("wrote", w, file=sys.stderr)


if __name__ == "__main__":
    args = sys.argv[1:]
    quiet = bool(args) and args[0] == "--quiet"
    if quiet:
        args = args[1:]
    if len(args) != 2:
        sys.exit(__doc__)
    main(args[0], args[1], quiet)
