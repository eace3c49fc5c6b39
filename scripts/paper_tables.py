#!/usr/bin/python3
"""The paper tables' summary (issue 7) from the reports `tumbler report` wrote.

usage: paper_tables.py DIR
Reads DIR/<table>/evaluations.csv (and curves.csv) for every table of studies/paper/ and
writes:
  DIR/tables.md              per table and point: seeds evaluated, how they ended, mean and
                             standard deviation over the seeds of t90 (fitted, raw) and
                             of the convective share of the axial exchange
  DIR/tables.csv             the same numbers, one row per point
  DIR/mixing_time.png        t90_fit against L_b/L, W_b/R and N_b (error bars: +-1 sd)
  DIR/arrangements.png       Lacey curves (mean over the seeds) of none / traditional /
                             alternate, and their mixing times
  DIR/systems.png            none against alternate over fill, speed, diameter, drum size
  (table 7 in tables.md)     per optimisation (optimum_first_pass, optimum) and N_b: the
                             designs evaluated, the best found and its t90_fit; the best
                             overall; with DIR/<study>_confirm_<level>/confirm.csv present
                             (tumbler confirm --out, scripts/device_run.sh CONFIRM), the
                             confirmation of the best designs at that level; with
                             DIR/<study>_best/ (optimum_first_pass_best.json, optimum_best.json), each
                             count's best design over more seeds
A point whose seeds did not all finish is marked; censored runs (M < 0.9 at t_max) carry
the fitted extrapolation, flagged with "c".
"""
import csv
import glob
import math
import os
import statistics
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

# The report tables' readers, shared with the per-study plots (this script's folder is on
# sys.path when it runs).
from plot_study import number, parameters, read_csv  # noqa: E402

TABLES = [
    ("arrangements", "1. Arrangements (N_b = 4, W_b/R = 5/6)"),
    ("baffle_length", "2. Baffle length (W_b/R = 5/6, N_b = 4)"),
    ("baffle_width", "3. Baffle width (L_b/L = 0.75, N_b = 4)"),
    ("baffle_count", "4. Baffle count (L_b/L = 0.75, W_b/R = 5/6)"),
    ("fill", "5a. Fill, none against alternate"),
    ("speed", "5b. Speed, none against alternate"),
    ("diameter", "5c. Particle diameter, none against alternate"),
    ("drum_size", "6. Drum size (L/R = 2), none against alternate"),
]


def short(name):
    # A JSON pointer ("/baffles/arrangement") by its last field; a named parameter
    # ("L_b/L", "W_b/R") as it is.
    return name.rsplit("/", 1)[-1] if name.startswith("/") else name


def fmt(v):
    # Values come from the CSV as text: a number is shown to 4 digits (1/6 as 0.1667), a
    # label (an arrangement's name) as it is.
    try:
        return f"{float(v):.4g}"
    except ValueError:
        return v


def mean_sd(values):
    values = [v for v in values if not math.isnan(v)]
    if not values:
        return math.nan, math.nan
    if len(values) == 1:
        return values[0], math.nan
    return statistics.mean(values), statistics.stdev(values)


def summarise(rows):
    """One entry per point (parameter values), in table order."""
    params = parameters(rows)
    points = {}
    for r in rows:
        key = tuple(r[p] for p in params)
        points.setdefault(key, []).append(r)
    out = []
    for key, runs in points.items():
        done = [r for r in runs if r["status"] in ("ok", "censored")]
        status = {}
        for r in runs:
            status[r["status"] or "missing"] = status.get(r["status"] or "missing", 0) + 1
        fit = mean_sd([number(r["t90_fit_s"]) for r in done])
        raw = mean_sd([number(r["t90_raw_s"]) for r in done])
        share = mean_sd([number(r.get("convective_share")) for r in done])
        out.append({
            "values": dict(zip(params, key)),
            "seeds": len(runs),
            "finished": len(done),
            "censored": sum(1 for r in done if r["status"] == "censored"),
            "status": status,
            "t90_fit": fit,
            "t90_raw": raw,
            "share": share,
            "wall_s": sum(number(r["total_wall_s"]) for r in done if not math.isnan(number(r["total_wall_s"]))),
            "device": next((r["device"] for r in done if r.get("device")), ""),
            "cell_sizes": sorted({number(r.get("cell_size_m")) for r in runs
                                  if not math.isnan(number(r.get("cell_size_m")))}),
        })
    return params, out


def pm(ms, digits=3):
    m, s = ms
    if math.isnan(m):
        return ""
    if math.isnan(s):
        return f"{m:.{digits}g}"
    return f"{m:.{digits}g} ± {s:.2g}"


def point_table(params, points):
    """A markdown table of summarise()'s points: values, seeds, t90 and share, endings."""
    head = [short(p) for p in params] + ["seeds (finished)", "t90_fit [s]", "t90_raw [s]",
                                          "share", "how they ended"]
    md = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for pt in points:
        ended = ", ".join(f"{k} {v}" for k, v in sorted(pt["status"].items()))
        cens = f" ({pt['censored']} c)" if pt["censored"] else ""
        cells = [fmt(pt["values"][p]) for p in params] + [
            f"{pt['seeds']} ({pt['finished']})", pm(pt["t90_fit"]) + cens, pm(pt["t90_raw"]),
            pm(pt["share"], 2), ended]
        md.append("| " + " | ".join(cells) + " |")
    return md


def cell_size_note(points):
    """SPEC §6: Lacey values from different cell sizes are not comparable. A table whose
    points used different cells (the default cell is 5 d, so a diameter table's cell
    grows with the grains) says so under it: compare the arrangements at one point, not
    the mixing times across points."""
    sizes = sorted({c for pt in points for c in pt["cell_sizes"]})
    if len(sizes) < 2:
        return []
    listed = ", ".join(f"{1000 * c:.3g}" for c in sizes)
    return ["", f"Lacey cells differ between these points ({listed} mm): M, and so t90, from "
            "different cell sizes are not comparable (SPEC §6). Compare the arrangements at one "
            "point; the trend across points mixes the parameter with the cell size."]


def write_tables(out_dir, summaries):
    md = ["# The paper tables (generated by scripts/paper_tables.py)", "",
          "t90 in seconds of simulated mixing, mean ± sd over the seeds that finished; "
          "\"c\": censored runs (M < 0.9 at t_max: t90_fit is the fit's extrapolation); "
          "share = convective share of the axial exchange up to t90.", ""]
    rows_csv = []
    for table, title in TABLES:
        if table not in summaries:
            md += [f"## {title}", "", "(not evaluated yet)", ""]
            continue
        params, points = summaries[table]
        md += [f"## {title}", ""] + point_table(params, points)
        md += cell_size_note(points)
        for pt in points:
            rows_csv.append({"table": table, **{short(p): pt["values"][p] for p in params},
                             "seeds": pt["seeds"], "finished": pt["finished"],
                             "censored": pt["censored"], "t90_fit_mean": pt["t90_fit"][0],
                             "t90_fit_sd": pt["t90_fit"][1], "t90_raw_mean": pt["t90_raw"][0],
                             "t90_raw_sd": pt["t90_raw"][1], "share_mean": pt["share"][0],
                             "wall_s": pt["wall_s"]})
        md.append("")
    md += optimum_lines(out_dir)
    with open(os.path.join(out_dir, "tables.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    keys = []
    for r in rows_csv:
        keys += [k for k in r if k not in keys]
    with open(os.path.join(out_dir, "tables.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows_csv)


# The optimisations (table 7): `tumbler report` of an optimise study replays each N_b
# search from the cache, so its evaluations.csv lists the evaluated points in search order
# and then points the replay asked for that are not cached, as "not_evaluated" (which
# points depends on how the replay goes on without their values; they are not counted).
OPTIMA = [("optimum_first_pass", "first pass: N_b = 3, 4, 6, at most 12 evaluations each"),
          ("optimum", "full search: N_b = 2..8, at most 20 evaluations each")]
EVALUATED = ("ok", "censored")


def optimum_lines(out_dir):
    if not any(os.path.isdir(os.path.join(out_dir, study)) for study, _ in OPTIMA):
        return []  # a report without optimisations (the half-scale drum's)
    md = ["## 7. The optimum (LN_BOBYQA over L_b/L, W_b/R per N_b, from the base case; objective t90_fit)", ""]
    found = False
    for study, title in OPTIMA:
        path = os.path.join(out_dir, study, "evaluations.csv")
        rows = read_csv(path) if os.path.exists(path) else []
        done = [r for r in rows if r["status"] in EVALUATED and not math.isnan(number(r["objective"]))]
        if not done:
            md += [f"{study} ({title}): not evaluated yet.", ""]
            continue
        found = True
        md += [f"### {study} ({title})", "",
               "| N_b | designs evaluated | unstable / failed | best L_b/L | best W_b/R | best t90_fit [s] | best run ended | share at best | worst t90_fit [s] |",
               "|---|---|---|---|---|---|---|---|---|"]
        searches = {}
        for r in rows:
            searches.setdefault(r["N_b"], []).append(r)
        for nb, runs in sorted(searches.items(), key=lambda kv: number(kv[0])):
            ok = [r for r in runs if r["status"] in EVALUATED and not math.isnan(number(r["objective"]))]
            bad = sum(1 for r in runs if r["status"] in ("unstable", "failed"))
            if not ok:
                md.append(f"| {fmt(nb)} | 0 | {bad} | | | | | | |")
                continue
            best = min(ok, key=lambda r: number(r["objective"]))
            worst = max(number(r["objective"]) for r in ok)
            # A replayed search may list a cached design twice (it asks for the start
            # again once it knows nothing more); count designs, not rows.
            designs = len({(r["L_b/L"], r["W_b/R"]) for r in ok})
            md.append(f"| {fmt(nb)} | {designs} | {bad} | {fmt(best['L_b/L'])} | {fmt(best['W_b/R'])} | "
                      f"{number(best['objective']):.3g} | {best['status']} | "
                      f"{pm((number(best.get('convective_share')), math.nan), 2)} | {worst:.3g} |")
        best = min(done, key=lambda r: number(r["objective"]))
        md += ["", f"Best overall: N_b = {fmt(best['N_b'])}, L_b/L = {fmt(best['L_b/L'])}, "
                   f"W_b/R = {fmt(best['W_b/R'])}: t90_fit {number(best['objective']):.3g} s "
                   f"({best['status']}, seed {best['seed']}, one seed per evaluation).", ""]
        # DIR/<study>_best/: each count's best design again with more seeds at the same
        # level (studies/paper/optimum_first_pass_best.json), the seed spread there.
        seeds_path = os.path.join(out_dir, study + "_best", "evaluations.csv")
        seed_rows = read_csv(seeds_path) if os.path.exists(seeds_path) else []
        if seed_rows:
            md += [f"Each count's best design with more seeds, same level ({study}_best/):", ""]
            md += point_table(*summarise(seed_rows)) + [""]
        # The confirmations: of the search's own study (optimum_first_pass_confirm_*) or of
        # its best designs' seeds study (optimum_best_confirm_*, `tumbler confirm
        # studies/paper/optimum_best.json`), whichever ran.
        confirms = [c for pattern in (study + "_confirm_*", study + "_best_confirm_*")
                    for c in sorted(glob.glob(os.path.join(out_dir, pattern, "confirm.csv")))]
        for confirm in confirms:
            crows = read_csv(confirm)
            if crows:
                head = list(crows[0].keys())
                md += [f"Confirmation ({os.path.relpath(confirm, out_dir)}):", "",
                       "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                md += ["| " + " | ".join(fmt(r[k]) for k in head) + " |" for r in crows]
                md.append("")
    if not found:
        md.append("")
    return md


def errorbar(ax, xs, ms, label=None, **kw):
    pts = [(x, m, s) for x, (m, s) in zip(xs, ms) if not math.isnan(m)]
    if not pts:
        return
    x, m, s = zip(*pts)
    ax.errorbar(x, m, yerr=[0 if math.isnan(v) else v for v in s], marker="o", capsize=3,
                label=label, **kw)


def mark_censored(ax, xs, points, color, label=None):
    """Hollow markers where every seed was censored (M < 0.9 at t_max), so t90 is the
    fit's extrapolation, not a measured crossing. Returns whether any point was."""
    cx = [(x, pt["t90_fit"][0]) for x, pt in zip(xs, points)
          if pt["finished"] and pt["censored"] == pt["finished"]]
    if cx:
        ax.plot(*zip(*cx), "o", color=color, markerfacecolor="white", zorder=3, label=label)
    return bool(cx)


def plot_design(out_dir, summaries):
    panels = [("baffle_length", ("L_b/L", "/baffles/length_ratio")),
              ("baffle_width", ("W_b/R", "/baffles/width_ratio")),
              ("baffle_count", ("N_b", "/baffles/count"))]
    have = [p for p in panels if p[0] in summaries]
    if not have:
        return
    fig, axes = plt.subplots(1, len(have), figsize=(4.2 * len(have), 3.6), squeeze=False)
    for ax, (table, names) in zip(axes[0], have):
        params, points = summaries[table]
        path = next(n for n in names if n in params)  # a named parameter or its pointer
        label = names[0]
        xs = [number(pt["values"][path]) for pt in points]
        errorbar(ax, xs, [pt["t90_fit"] for pt in points])
        if mark_censored(ax, xs, points, "C0", "censored (extrapolated)"):
            ax.legend(fontsize=8)
        ax.set_xlabel(label)
        ax.set_ylabel("t90 (fit) [s]")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "mixing_time.png"), dpi=120)
    plt.close(fig)


def plot_arrangements(out_dir, summaries):
    if "arrangements" not in summaries:
        return
    curves = read_csv(os.path.join(out_dir, "arrangements", "curves.csv"))
    rows = read_csv(os.path.join(out_dir, "arrangements", "evaluations.csv"))
    by_index = {r["index"]: r["/baffles/arrangement"] for r in rows}
    series = {}
    for c in curves:
        name = by_index.get(c["index"])
        if name is None:
            continue
        series.setdefault(name, {}).setdefault(c["seed"], []).append(
            (number(c["time_s"]), number(c["lacey"])))
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.6))
    for name, seeds in series.items():
        for k, (seed, pts) in enumerate(sorted(seeds.items())):
            t, m = zip(*pts)
            a.plot(t, m, lw=1, alpha=0.8, color={"none": "C0", "traditional": "C1",
                                                   "alternate": "C2"}.get(name, "C3"),
                   label=name if k == 0 else None)
    a.axhline(0.9, color="k", lw=0.6, ls="--")
    a.set_xlabel("t [s]")
    a.set_ylabel("Lacey index M")
    if series:
        a.legend()
    a.grid(alpha=0.3)
    _, points = summaries["arrangements"]
    names = [pt["values"]["/baffles/arrangement"] for pt in points]
    ms = [pt["t90_fit"] for pt in points]
    b.bar(names, [0 if math.isnan(m) else m for m, _ in ms],
          yerr=[0 if math.isnan(s) else s for _, s in ms], capsize=4)
    b.set_ylabel("t90 (fit) [s]")
    b.set_yscale("log")
    b.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "arrangements.png"), dpi=120)
    plt.close(fig)


def plot_systems(out_dir, summaries):
    # (table, parameter, axis label, scale of the axis from the parameter's SI value)
    panels = [("fill", "/particles/fill", "fill", 1.0), ("speed", "/drum/rpm", "rpm", 1.0),
              ("diameter", "/particles/diameter", "d [mm]", 1e3),
              ("drum_size", "/drum/radius", "R [mm]", 1e3)]
    have = [p for p in panels if p[0] in summaries]
    if not have:
        return
    fig, axes = plt.subplots(1, len(have), figsize=(3.6 * len(have), 3.4), squeeze=False)
    for ax, (table, path, label, scale) in zip(axes[0], have):
        _, points = summaries[table]
        censored = False
        for arrangement, color in (("none", "C0"), ("alternate", "C2")):
            sel = [pt for pt in points if pt["values"].get("/baffles/arrangement") == arrangement]
            xs = [scale * number(pt["values"][path]) for pt in sel]
            errorbar(ax, xs, [pt["t90_fit"] for pt in sel], label=arrangement, color=color)
            censored |= mark_censored(ax, xs, sel, color)
        if censored:
            ax.plot([], [], "o", color="grey", markerfacecolor="white",
                    label="censored (extrapolated)")
        ax.set_xlabel(label)
        ax.set_ylabel("t90 (fit) [s]")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "systems.png"), dpi=120)
    plt.close(fig)


def main(out_dir):
    summaries = {}
    for table, _ in TABLES:
        path = os.path.join(out_dir, table, "evaluations.csv")
        if os.path.exists(path):
            rows = read_csv(path)
            if rows:
                summaries[table] = summarise(rows)
    write_tables(out_dir, summaries)
    plot_design(out_dir, summaries)
    plot_arrangements(out_dir, summaries)
    plot_systems(out_dir, summaries)
    print(f"{out_dir}/tables.md, tables.csv and charts from {len(summaries)} tables")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
